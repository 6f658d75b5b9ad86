"""`deixis evaluate accuracy|pick|place|pose`: parse the protocol's own arguments, then run it;
`--scenarios N` makes accuracy, pick and place a robustness sweep."""

from __future__ import annotations

import argparse
import sys

from settings import Settings


def run_evaluate(settings: Settings, args: argparse.Namespace) -> int:
    if args.evaluate == "pose":
        from lab.evaluate.pose_cmd import run_pose_eval

        return run_pose_eval(settings, args)
    if args.scenarios is not None:
        if args.evaluate == "accuracy":
            from lab.evaluate.sweep_cmd import run_sweep

            return run_sweep(settings, args)
        from lab.evaluate.selection_sweep_cmd import run_selection_sweep

        return run_selection_sweep(settings, args)
    if args.scenario_seed is not None:
        print(
            f"deixis evaluate {args.evaluate}: --scenario-seed: it chooses the drawn scenarios; "
            "give --scenarios N too",
            file=sys.stderr,
        )
        return 2
    if args.evaluate == "accuracy":
        from lab.evaluate.accuracy_cmd import run_accuracy

        return run_accuracy(settings, args)
    if args.evaluate == "pick":
        from lab.evaluate.pick_cmd import run_pick

        return run_pick(settings, args)
    from lab.evaluate.place_cmd import run_place

    return run_place(settings, args)
