"""The demo cell as shipped: the BlazePose model between the simulated camera and the pointer.

Every other pipeline test runs the `simulated` backend for speed (see tests.helpers.net); this one
runs the default cell's own backend, so the real-model path is exercised end to end in CI.
"""

from __future__ import annotations

import pytest

from settings import load_settings
from tests.helpers.net import Net
from tests.helpers.processes import last_json_line, run_deixis

pytestmark = pytest.mark.integration


def test_the_default_cell_runs_blazepose() -> None:
    assert load_settings(None, [], environ={}).pose.backend == "blazepose"


def test_demo_with_the_real_model_selects_both_picks(net: Net) -> None:
    result = run_deixis(
        "up",
        "--seconds",
        "35",  # two picks need ~20 s of the script; slack for a loaded CI box
        "--json",
        "--set",
        "pose.backend=blazepose",  # the env says simulated; --set wins, as the cell file would
        env=net.env,
        timeout=150,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    summary = last_json_line(result.stdout)
    assert all(s["exit_code"] == 0 for s in summary["services"].values()), summary["services"]
    pose = summary["pose"]
    assert pose["backend"] == "blazepose", pose
    assert pose["frames"] >= 100, pose
    assert pose["persons_median"] == 1.0, pose
    assert pose["inference_ms"]["median"] > 0, pose
    stats = summary["pointer"]["right"]
    assert stats["evaluated"] >= 20, stats
    assert 0.0 < stats["mean_error_m"] < 0.10, stats
    tasks = summary["tasks"]
    assert tasks, "no task reached the orchestrator"
    picks = [t for t in tasks if t["task"] == "pick"][:2]
    assert len(picks) == 2 and all(t["correct"] for t in picks), tasks
