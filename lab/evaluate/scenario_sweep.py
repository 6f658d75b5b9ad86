"""What every robustness sweep shares (`deixis evaluate accuracy|pick|place --scenarios N
[--scenario-seed S]`): its own argument checks, the warning for the user's `--set`s that every
scenario sets again, and the loop that runs a protocol once per drawn scenario (`scenarios.py`),
saying how each went; a scenario that failed is reported and the sweep goes on.

The protocols differ in what one scenario runs and reports; each passes that in as `one`.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

from lab.evaluate.errors import ProtocolError
from lab.evaluate.scenarios import REPORTING_SEED, Scenario

#: One scenario's JSON; `failed` is its reason when it did not run, else None.
Entry = dict[str, Any]
#: Runs one scenario: (its entry, whether the user interrupted it).
RunOne = Callable[[Scenario], tuple[Entry, bool]]


@dataclasses.dataclass(frozen=True)
class SweepOptions:
    scenarios: int
    seed: int


def sweep_counts(args: argparse.Namespace) -> SweepOptions:
    """`--scenarios N` and `--scenario-seed S` (default the reporting seed), checked; raises
    ProtocolError saying what to fix."""
    n = int(args.scenarios)
    if n < 1:
        raise ProtocolError(f"--scenarios {args.scenarios}: draw at least 1 scenario")
    seed = REPORTING_SEED if args.scenario_seed is None else int(args.scenario_seed)
    if seed < 0:
        raise ProtocolError(f"--scenario-seed {args.scenario_seed}: give a seed >= 0")
    return SweepOptions(n, seed)


def overridden(user: Sequence[str], scenario: Scenario) -> list[str]:
    """The user's --set keys that every scenario sets again (the scenario's value wins)."""
    mine = {o.partition("=")[0] for o in scenario.overrides()}
    return sorted({o.partition("=")[0].strip() for o in user} & mine)


def run_scenarios(
    drawn: Sequence[Scenario],
    user_overrides: Sequence[str],
    one: RunOne,
    brief: Callable[[Entry], str],
    say: Callable[[str], None],
) -> list[Entry] | None:
    """Every scenario in turn, a progress line before and after each (`brief` of a scenario
    that ran); None when the user interrupted one."""
    clash = overridden(user_overrides, drawn[0])
    if clash:
        say(f"--set {', '.join(clash)}: each scenario sets its own, which wins")
    started = time.monotonic()
    entries: list[Entry] = []
    for sc in drawn:
        at = f"scenario {sc.index + 1}/{len(drawn)}"
        say(f"{at}: {sc.label()}")
        entry, interrupted = one(sc)
        if interrupted:
            say("interrupted")
            return None
        entries.append(entry)
        took = time.monotonic() - started
        if entry["failed"]:
            say(f"{at} failed: {entry['failed']}")
        else:
            say(f"{at} done ({took:.0f} s in): {brief(entry)}")
    return entries
