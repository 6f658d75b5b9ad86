"""`deixis evaluate pick --scenarios N` as a user runs it: two drawn scenarios, each a real cell
of service processes over real Zenoh, one side, one selection per bolt."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lab.evaluate.scenarios import REPORTING_SEED, draw_scenarios
from tests.helpers.net import Net
from tests.helpers.processes import run_two_scenario_sweep

pytestmark = pytest.mark.integration

MODES = ("deixis", "reference")


def test_a_pick_sweep_of_two_scenarios_reports_each_and_their_spread(
    net: Net, tmp_path: Path
) -> None:
    out = tmp_path / "sweep"
    summary, took = run_two_scenario_sweep(
        "pick", str(out), "--sides", "10", "--selections", "1", env=net.env
    )
    assert summary["protocol"] == "pick" and summary["scenario_seed"] == REPORTING_SEED
    assert summary["sides_cm"] == [10.0] and summary["wall_time_s"] <= took
    drawn = draw_scenarios(2, REPORTING_SEED)
    scenarios = summary["scenarios"]
    assert [e["index"] for e in scenarios] == [0, 1]
    for entry, scenario in zip(scenarios, drawn, strict=True):
        assert entry["failed"] is None, entry["failed"]
        assert entry["parameters"] == json.loads(json.dumps(scenario.parameters()))
        run = entry["results"]
        # Each run's cell had its own scenario's --set (its seed), after the protocol's bolts.
        assert run["protocol"] == "pick" and run["seed"] == scenario.sim_seed
        assert set(run["bolts_workplane_m"]["10"]) == {"B1", "B2", "B3", "B4"}
        for mode in MODES:
            s = run[mode]
            assert s["selections"]["10"] == 4
            assert s["success_rate"]["10"] == pytest.approx(s["successes"]["10"] / 4)
            assert s["selection"]["gestures"] == 4
    sweep = summary["sweep"]
    assert sweep["scenarios"] == 2 and sweep["failed"] == [] and sweep["keys"] == ["10"]
    rates = {m: [e["results"][m]["success_rate"]["10"] for e in scenarios] for m in MODES}
    held = sum(o >= r for o, r in zip(rates["deixis"], rates["reference"], strict=True))
    assert sweep["at_least_share"]["10"] == pytest.approx(held / 2)
    for mode in MODES:
        assert sweep[f"{mode}_median_success_rate"]["10"] == pytest.approx(np.median(rates[mode]))
        assert sweep[f"{mode}_min_success_rate"]["10"] == min(rates[mode])
    written = json.loads((out / "results.json").read_text())
    assert written["sweep"] == sweep
    assert [len(e["gestures"]) for e in written["scenarios"]] == [8, 8]
    md = (out / "results.md").read_text()
    assert "## Over the scenarios" in md and "## Per scenario" in md
    png = (out / "pick_sweep.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
