"""`deixis evaluate accuracy --scenarios N` as a user runs it: two drawn scenarios, each a real
cell of service processes over real Zenoh, one target, a few points."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lab.evaluate.scenarios import REPORTING_SEED, draw_scenarios
from tests.helpers.net import Net
from tests.helpers.processes import run_two_scenario_sweep

pytestmark = pytest.mark.integration

ROLES = ("dominant", "non_dominant")


def test_a_sweep_of_two_scenarios_reports_each_and_their_distribution(
    net: Net, tmp_path: Path
) -> None:
    out = tmp_path / "sweep"
    summary, took = run_two_scenario_sweep(
        "accuracy", str(out), "--samples", "5", "--targets", "T5", env=net.env
    )
    assert summary["scenario_seed"] == REPORTING_SEED and summary["samples_per_target"] == 5
    assert summary["wall_time_s"] <= took
    drawn = draw_scenarios(2, REPORTING_SEED)
    # The reporting seed's first two operators are a left- and a right-handed one: each run's
    # hands follow its own scenario, so the overrides reached the services.
    assert [s.handedness for s in drawn] == ["left", "right"]
    scenarios = summary["scenarios"]
    assert [e["index"] for e in scenarios] == [0, 1]
    for entry, scenario in zip(scenarios, drawn, strict=True):
        assert entry["failed"] is None, entry["failed"]
        assert entry["parameters"] == json.loads(json.dumps(scenario.parameters()))
        other = "right" if scenario.handedness == "left" else "left"
        assert entry["hands"] == {"dominant": scenario.handedness, "non_dominant": other}
        for mode in ("reference", "deixis"):
            for role in ROLES:
                st = entry[mode][role]
                assert st["side"] == entry["hands"][role]
                assert 0 < st["samples"] <= 5 == st["expected_samples"], (mode, role, st)
                assert 0.0 <= st["mean_error_m"] < 0.25
        assert entry["services_clean"] is True
    sweep = summary["sweep"]
    assert sweep["scenarios"] == 2 and sweep["failed"] == []
    for role in ROLES:
        own = [e["deixis"][role]["mean_error_m"] for e in scenarios]
        ref = [e["reference"][role]["mean_error_m"] for e in scenarios]
        wins = sum(o < r for o, r in zip(own, ref, strict=True))
        assert sweep["beats_share"][role] == pytest.approx(wins / 2)
        assert sweep["deixis_median_mean_error_m"][role] == pytest.approx(np.median(own))
        assert sweep["reference_median_mean_error_m"][role] == pytest.approx(np.median(ref))
        assert sweep["deixis_p90_mean_error_m"][role] == pytest.approx(np.percentile(own, 90))
        assert sweep["worst"]["deixis"][role]["mean_error_m"] == pytest.approx(max(own))
    assert json.loads((out / "sweep.json").read_text())["sweep"] == sweep
    md = (out / "sweep.md").read_text()
    assert "## Over the scenarios" in md and "## Per scenario" in md
    png = (out / "sweep.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
