"""`deixis evaluate accuracy|pick|place|pose`: parse the protocol's own arguments, then run it."""

from __future__ import annotations

import argparse

from settings import Settings


def run_evaluate(settings: Settings, args: argparse.Namespace) -> int:
    if args.evaluate == "accuracy":
        if args.scenarios is not None:
            from lab.evaluate.sweep_cmd import run_sweep

            return run_sweep(settings, args)
        from lab.evaluate.accuracy_cmd import _say, run_accuracy

        if args.scenario_seed is not None:
            _say("--scenario-seed: it chooses the drawn scenarios; give --scenarios N too")
            return 2
        return run_accuracy(settings, args)
    if args.evaluate == "pick":
        from lab.evaluate.pick_cmd import run_pick

        return run_pick(settings, args)
    if args.evaluate == "pose":
        from lab.evaluate.pose_cmd import run_pose_eval

        return run_pose_eval(settings, args)
    from lab.evaluate.place_cmd import run_place

    return run_place(settings, args)
