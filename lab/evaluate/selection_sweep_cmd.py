"""`deixis evaluate pick|place --scenarios N [--scenario-seed S]`: the full pick (or place)
protocol once per drawn scenario (`scenarios.py`: the accuracy sweep's draws for the same
seed), every round in a fresh simulated cell, one scenario after the other.

Each scenario builds and plays its run with the single run's code (`pick_plan` / `place_plan`,
`play_plan`) from the settings with the scenario's `--set`s after the user's and `--decision`;
each round's own overrides (bolts or areas, gesture timing, script) still come last, and set
none of the scenario's keys, so the drawn operator and camera point at the protocol's bolts or
areas. A scenario that fails is reported with its reason and the sweep goes on. Exit 0 when at
least one scenario ran, 1 when every one failed, 2 on bad arguments, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lab.evaluate.errors import EvaluationError, ProtocolError
from lab.evaluate.report import dumps, write_json, write_markdown
from lab.evaluate.scenario_sweep import Entry, run_scenarios, sweep_counts
from lab.evaluate.scenarios import Scenario, draw_scenarios
from lab.evaluate.selection import SelectionPlan, play_plan, prepare, say
from lab.evaluate.selection_sweep import (
    UNITS,
    brief,
    markdown,
    scenario_entry,
    success_rate,
    summary_table,
    sweep_stats,
)
from settings import Settings, SettingsError, load_settings

Build = Callable[[Settings, argparse.Namespace], SelectionPlan[Any]]


def _builder(protocol: str) -> Build:
    if protocol == "pick":
        from lab.evaluate.pick_cmd import pick_plan

        return pick_plan
    from lab.evaluate.place_cmd import place_plan

    return place_plan


def _one(
    scenario: Scenario,
    build: Build,
    args: argparse.Namespace,
    overrides: list[str],
    gestures: dict[int, list[dict[str, Any]]],
) -> tuple[Entry, bool]:
    """(the scenario's entry, interrupted); its gestures go to `gestures` for results.json."""
    mine = [*overrides, *scenario.overrides()]
    try:
        settings = load_settings(args.cell, mine)
        plan = build(settings, args)
        results, rounds = play_plan(args.cell, mine, plan, args.log_level)
    except (SettingsError, ValueError) as exc:
        return scenario_entry(scenario, None, f"its settings: {exc}"), False
    except (EvaluationError, ConnectionError) as exc:
        return scenario_entry(scenario, None, str(exc)), False
    except KeyboardInterrupt:
        return scenario_entry(scenario, None, "interrupted"), True
    gestures[scenario.index] = [o.as_dict() for r in rounds for o in r.outcomes]
    return scenario_entry(scenario, results), False


def _write(out: Path, result: dict[str, Any], gestures: dict[int, list[dict[str, Any]]]) -> Path:
    """results.json (each scenario's gestures too), results.md and the success plot."""
    from lab.evaluate.cell import MODES
    from lab.evaluate.selection_plots import plot_success

    full = dict(result)
    full["scenarios"] = [
        e if e["results"] is None else {**e, "gestures": gestures.get(e["index"], [])}
        for e in result["scenarios"]
    ]
    write_json(out, full)
    write_markdown(out, markdown(result))
    sw, protocol = result["sweep"], result["protocol"]
    keys = sw["keys"]
    ran = [e for e in result["scenarios"] if e["results"] is not None]
    return plot_success(
        out / f"{protocol}_sweep.png",
        [float(k) for k in keys],
        {m: [sw[f"{m}_median_success_rate"][k] for k in keys] for m in MODES},
        scenarios={m: [[success_rate(e, m, k) for k in keys] for e in ran] for m in MODES},
        xlabel=UNITS[protocol][1],
        title=f"{protocol.capitalize()}: success rate per drawn scenario (thin) and the medians\n"
        f"{len(ran)} of {sw['scenarios']} scenarios ran, scenario seed {result['scenario_seed']}",
    )


def run_selection_sweep(settings: Settings, args: argparse.Namespace) -> int:
    protocol = str(args.evaluate)
    build = _builder(protocol)
    try:
        counts = sweep_counts(args)
        if settings.camera.source != "synthetic":
            raise ProtocolError(
                "--scenarios: the sweep draws simulated operators and cameras; run it in the "
                "simulated cell (camera.source = synthetic), or drop --scenarios"
            )
        plan, overrides, out = prepare(settings, args, build)
        drawn = draw_scenarios(counts.scenarios, counts.seed, base=settings.sim)
    except (ValueError, NotADirectoryError) as exc:  # ProtocolError, ScenarioError too
        say(protocol, str(exc))
        return 2
    started = time.monotonic()
    gestures: dict[int, list[dict[str, Any]]] = {}
    unit = UNITS[protocol][0]
    entries = run_scenarios(
        drawn,
        overrides,
        lambda sc: _one(sc, build, args, overrides, gestures),
        lambda e: brief(e, unit),
        lambda text: say(protocol, text),
    )
    if entries is None:
        return 130
    result: dict[str, Any] = {
        "protocol": protocol,
        "source": "sim",
        "scenario_seed": counts.seed,
        "selections_per_target": args.selections,
        f"{'sides' if protocol == 'pick' else 'sizes'}_cm": [float(k) for k in plan.keys],
        "scenarios": entries,
        "sweep": sweep_stats(entries, plan.keys),
        "wall_time_s": round(time.monotonic() - started, 1),
    }
    if protocol == "place":
        result["places"] = args.places
    if out is not None:
        say(protocol, f"wrote {_write(out, result, gestures)}")
    print(summary_table(result), file=sys.stderr)
    if args.json:
        print(dumps(result), flush=True)
    if all(e["failed"] for e in entries):
        say(protocol, "every scenario failed")
        return 1
    return 0
