"""`deixis evaluate accuracy` as a user runs it: real services, real Zenoh, tiny sample counts.

Sim mode scores against the simulated truth; live mode runs against the simulated camera with
its script set to the prompts' order (a scripted operator who obeys) and takes its ground
truth from the targets' ArUco markers, as on a real cell.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from services.pointer.correction import load_correction
from tests.helpers.net import Net
from tests.helpers.processes import last_json_line, run_deixis

pytestmark = pytest.mark.integration

PNG = b"\x89PNG\r\n\x1a\n"
STATS = ("mean_error_m", "median_error_m", "std_error_m", "p95_error_m")


def _check_hand(st: dict, expected: int) -> None:  # type: ignore[type-arg]
    # Under load the pipeline may drop frames: fewer than N is reported, never more.
    assert 0 < st["samples"] <= expected == st["expected_samples"], st
    for key in STATS:
        if key == "std_error_m" and st["samples"] < 2:
            continue
        assert isinstance(st[key], float) and 0.0 <= st[key] < 0.25, (key, st)
        assert isinstance(st[f"workplane_{key}"], float), (key, st)


def test_sim_mode_reports_both_modes_per_hand_and_writes_the_report(
    net: Net, tmp_path: Path
) -> None:
    out = tmp_path / "acc"
    result = run_deixis(
        "evaluate",
        "accuracy",
        "--samples",
        "8",
        "--targets",
        "T6,T1",
        "--json",
        "--out",
        str(out),
        "--fit-correction",
        str(tmp_path / "correction.json"),
        env=net.env,
        timeout=240,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    summary = last_json_line(result.stdout)
    assert summary["source"] == "sim" and summary["seed"] == 0
    fixed = summary["deixis_corrected"]
    assert fixed["scoring"] == "leave-one-target-out"
    for role in ("dominant", "non_dominant"):  # two targets: each fitted on the other alone
        assert 0 < fixed[role]["samples"] <= 16 and isinstance(fixed[role]["mean_error_m"], float)
    correction = load_correction(tmp_path / "correction.json")
    assert set(correction.hands) == {"left", "right"}
    assert correction.meta["targets"]["right"] == ["T1", "T6"]
    assert summary["samples_per_target"] == 8
    assert summary["targets_evaluated"] == ["T1", "T6"]
    assert summary["hands"] == {"dominant": "right", "non_dominant": "left"}
    for mode in ("reference", "deixis"):
        assert set(summary[mode]) == {"dominant", "non_dominant"}
        for role in ("dominant", "non_dominant"):
            _check_hand(summary[mode][role], 16)
            assert set(summary["targets"][mode][role]) == {"T1", "T6"}
            for st in summary["targets"][mode][role].values():
                assert st["expected_samples"] == 8 and st["samples"] <= 8
    for role in ("dominant", "non_dominant"):
        ratio = summary["deixis"][role]["mean_error_m"] / summary["reference"][role]["mean_error_m"]
        assert summary[f"ratio_{role}"] == pytest.approx(ratio)
    t1 = summary["targets"]["reference"]["dominant"]["T1"]["truth_workplane_m"]
    assert t1 == pytest.approx([0.12, 0.12, 0.0], abs=1e-6)  # the simulated truth: the target
    assert summary["settings"]["pointer"]["modes"] == ["deixis", "reference"]
    assert summary["services_clean"] is True

    on_disk = json.loads((out / "results.json").read_text())
    assert on_disk["reference"] == summary["reference"]
    md = (out / "results.md").read_text()
    assert "## Per hand" in md and "| T6 |" in md and "reference mean" in md
    rows = (out / "samples.csv").read_text().splitlines()
    n = sum(summary[m][r]["samples"] for m in ("reference", "deixis") for r in summary[m])
    assert len(rows) == 1 + n
    for name in ("heatmap", "scatter", "scatter_targets", "bars"):
        png = out / f"accuracy_{name}.png"
        assert png.read_bytes()[:8] == PNG, png
        assert png.stat().st_size > 10_000, png  # drawn, not an empty canvas


def test_live_mode_prompts_and_measures_the_targets_from_their_markers(
    net: Net, tmp_path: Path
) -> None:
    steps = ", ".join(
        f'{{target = "{t}", hand = "{h}", hold_s = 2.0}}'
        for h in ("dominant", "non_dominant")
        for t in ("T1", "T6")
    )
    result = run_deixis(
        "evaluate",
        "accuracy",
        "--source",
        "live",
        "--samples",
        "6",
        "--targets",
        "T1,T6",
        "--timeout",
        "40",
        "--json",
        "--set",
        f"sim.script.steps=[{steps}]",
        "--set",
        "sim.script.loop=false",
        "--set",
        "sim.operator.pause_s=3.0",
        env=net.env,
        timeout=240,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    err = result.stderr
    assert "point at T1 with your right (dominant) hand" in err
    assert "point at T6 with your left (non-dominant) hand" in err
    assert "lower your left arm" in err
    summary = last_json_line(result.stdout)
    assert summary["source"] == "live"
    truth = summary["truth"]
    assert set(truth) == {"T1", "T6"}
    for name, xy in (("T1", (0.12, 0.12)), ("T6", (0.40, 0.30))):
        assert truth[name]["detections"] >= 1
        assert truth[name]["workplane_m"][:2] == pytest.approx(xy, abs=0.01)
    for mode in ("reference", "deixis"):
        for role in ("dominant", "non_dominant"):
            _check_hand(summary[mode][role], 12)
            for name, st in summary["targets"][mode][role].items():
                # Each prompt got its own gesture: the points lie around the prompted target
                # (T1 and T6 are 36 cm apart).
                assert st["truth_workplane_m"] == pytest.approx(truth[name]["workplane_m"])
                mean = st["mean_point_workplane_m"]
                assert mean is not None, (mode, role, name)
                dist = (
                    (mean[0] - truth[name]["workplane_m"][0]) ** 2
                    + (mean[1] - truth[name]["workplane_m"][1]) ** 2
                ) ** 0.5
                assert dist < 0.18, (mode, role, name, dist)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--targets", "T1,T42"], "unknown T42"),
        (["--samples", "0"], "at least 1"),
        (["--hands", "thumb"], "unknown 'thumb'"),
        (["--dominant", "left"], "sim.operator.handedness=left"),
    ],
    ids=["unknown-target", "zero-samples", "unknown-hand", "dominant-in-sim"],
)
def test_bad_arguments_exit_2_saying_what_to_fix(net: Net, args: list[str], message: str) -> None:
    result = run_deixis("evaluate", "accuracy", *args, env=net.env, timeout=60)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr
    assert result.stdout.strip() == ""


def test_a_service_that_dies_ends_the_run_with_an_error(net: Net) -> None:
    result = run_deixis(
        "evaluate",
        "accuracy",
        "--samples",
        "4",
        "--targets",
        "T1",
        "--json",
        "--set",
        "pose.backend=movenet",
        "--set",
        "pose.model=/nonexistent/model.onnx",
        env=net.env,
        timeout=150,
    )
    assert result.returncode == 1, result.stderr[-3000:]
    assert "pose exited early" in result.stderr
    assert result.stdout.strip() == ""


def test_a_run_where_no_point_arrives_fails_instead_of_reporting_nothing(net: Net) -> None:
    """The operator stands out of the camera's view: the script plays, no point is valid."""
    result = run_deixis(
        "evaluate",
        "accuracy",
        "--samples",
        "1",
        "--targets",
        "T1",
        "--hands",
        "dominant",
        "--json",
        "--set",
        "sim.operator.standing_position=[4.0, 1.1]",
        env=net.env,
        timeout=150,
    )
    assert result.returncode == 1, result.stderr[-3000:]
    assert "no valid pointed point arrived" in result.stderr
    assert result.stdout.strip() == ""
