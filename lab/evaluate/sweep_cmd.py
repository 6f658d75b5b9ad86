"""`deixis evaluate accuracy --scenarios N [--scenario-seed S]`: the accuracy protocol once per
drawn scenario (`scenarios.py`), each in a fresh simulated cell, one after the other.

Each scenario runs exactly the single run's code (`accuracy_cmd._run`, `summary_of`) with the
scenario's `--set`s after the user's. A scenario that fails (a crashed service, no point) is
reported with its reason and the sweep goes on. Exit 0 when at least one scenario ran and the
services stopped cleanly, 1 when every scenario failed or a service did not stop cleanly,
2 on bad arguments, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import time
from typing import Any

from lab.evaluate.accuracy import relevant_settings
from lab.evaluate.accuracy_cmd import Options, _run, _say, options, summary_of
from lab.evaluate.errors import EvaluationError, ProtocolError
from lab.evaluate.report import dumps, write_json, write_markdown
from lab.evaluate.scenario_sweep import SweepOptions, run_scenarios, sweep_counts
from lab.evaluate.scenarios import Scenario, ScenarioError, draw_scenarios
from lab.evaluate.sweep import human, markdown, mean_error, scenario_entry, sweep_stats
from settings import Settings, SettingsError, load_settings


def sweep_options(args: argparse.Namespace) -> SweepOptions:
    """The sweep's own argument checks (raises ProtocolError saying what to fix)."""
    counts = sweep_counts(args)
    if args.source != "sim":
        raise ProtocolError(
            "--scenarios: the sweep draws simulated operators and cameras; it runs with "
            "--source sim only (a live cell is one scenario: run it without --scenarios)"
        )
    if args.dominant is not None:
        raise ProtocolError(
            "--dominant: each drawn scenario sets sim.operator.handedness; drop --dominant"
        )
    if args.fit_correction:
        raise ProtocolError(
            "--fit-correction: a correction belongs to one operator and camera; fit it on a "
            "single run (without --scenarios)"
        )
    return counts


def _brief(entry: dict[str, Any]) -> str:
    parts = []
    for role in entry["deixis"]:
        own, ref = mean_error(entry, "deixis", role), mean_error(entry, "reference", role)
        text = "-" if own is None else f"{own * 100:.2f}"
        text += " / " + ("-" if ref is None else f"{ref * 100:.2f}")
        parts.append(f"{role} deixis / reference {text} cm")
    return ", ".join(parts)


def _one(
    scenario: Scenario, base: Options, args: argparse.Namespace
) -> tuple[dict[str, Any], bool]:
    """(the scenario's entry, interrupted)."""
    overrides = [*args.overrides, *scenario.overrides()]
    started = time.monotonic()
    try:
        settings = load_settings(args.cell, overrides)
    except SettingsError as exc:
        return scenario_entry(scenario, None, f"its settings: {exc}"), False
    opts = dataclasses.replace(base, dominant=settings.sim.operator.handedness, out=None)
    run_args = argparse.Namespace(**{**vars(args), "overrides": overrides})
    try:
        outcome = asyncio.run(_run(opts, run_args, settings))
    except (EvaluationError, ConnectionError) as exc:
        return scenario_entry(scenario, None, str(exc)), False
    if outcome.interrupted:
        return scenario_entry(scenario, None, "interrupted"), True
    summary = summary_of(opts, outcome, time.monotonic() - started)
    return scenario_entry(scenario, summary), False


def run_sweep(settings: Settings, args: argparse.Namespace) -> int:
    try:
        sweep = sweep_options(args)
        base = options(settings, args)
        drawn = draw_scenarios(sweep.scenarios, sweep.seed, base=settings.sim)
    except (ProtocolError, ScenarioError) as exc:
        _say(str(exc))
        return 2
    started = time.monotonic()
    entries = run_scenarios(drawn, args.overrides, lambda sc: _one(sc, base, args), _brief, _say)
    if entries is None:
        return 130
    result: dict[str, Any] = {
        "scenarios": entries,
        "sweep": sweep_stats(entries, base.roles),
        "protocol": "accuracy",
        "source": "sim",
        "scenario_seed": sweep.seed,
        "samples_per_target": base.samples,
        "targets_evaluated": base.targets,
        "settings": relevant_settings(settings, "sim"),
        "wall_time_s": round(time.monotonic() - started, 1),
    }
    if base.out is not None:
        from lab.evaluate.sweep_plots import plot_sweep

        write_json(base.out, result, "sweep.json")
        write_markdown(base.out, markdown(result), "sweep.md")
        _say(f"wrote {plot_sweep(base.out / 'sweep.png', result)}")
    print(dumps(result) if args.json else human(result), flush=True)
    if all(e["failed"] for e in entries):
        _say("every scenario failed")
        return 1
    if any(e["services_clean"] is False for e in entries):
        _say("a service did not stop cleanly")
        return 1
    return 0
