"""`deixis calibrate aruco` against a running simulated camera, as a user runs it."""

from __future__ import annotations

import csv
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from services.calibrate.reference_csv import HEADER
from tests.helpers.net import Net
from tests.helpers.processes import last_json_line, run_deixis, start_deixis, stop_deixis

pytestmark = pytest.mark.integration

CAMERA_AND_POINTER = ["--set", 'services=["camera","pointer"]']
OTHER = ["--set", "sim.seed=3", "--set", "sim.camera.position=[0.3,-0.6,1.6]"]
#: Marker 100's lower edge falls just off the 640x480 image from here.
CUT_OFF = ["--set", "sim.seed=3", "--set", "sim.camera.position=[0.3,-0.55,1.5]"]


def _up(net: Net, *extra: str, seconds: float = 90) -> subprocess.Popen[str]:
    return start_deixis("up", "--seconds", str(seconds), "--json", "--quiet", *extra, env=net.env)


def _wait_for(net: Net, key: str) -> None:
    """Until one message arrives on `key` (services take seconds to start under load)."""
    echo = run_deixis("echo", key, "--count", "1", "--seconds", "40", env=net.env, timeout=60)
    assert echo.returncode == 0 and echo.stdout.strip(), echo.stderr[-2000:]


@pytest.mark.parametrize("pose", [[], OTHER], ids=["default", "seed3-other-pose"])
def test_calibration_is_within_5_mm_and_half_a_degree_and_the_pointer_takes_it(
    net: Net, tmp_path: Path, pose: list[str]
) -> None:
    up = _up(net, *CAMERA_AND_POINTER, *pose)
    try:
        _wait_for(net, "deixis/demo/status/pointer")  # the pointer is listening
        out = tmp_path / "ws.json"
        result = run_deixis(
            "calibrate", "aruco", "--json", "--timeout", "30", "--out", str(out), *pose,
            env=net.env, timeout=120,
        )  # fmt: skip
        assert result.returncode == 0, result.stderr[-3000:]
        summary = last_json_line(result.stdout)
        print("\n", {k: round(v * 1000, 2) for k, v in summary["truth_error_m"].items()}, "mm,")
        print(f" axes {summary['axes_error_deg']:.3f} deg")
        assert sorted(summary["corners"]) == ["100", "101", "102", "103"]
        assert np.median(list(summary["truth_error_m"].values())) <= 0.005
        assert summary["axes_error_deg"] <= 0.5
        assert summary["warnings"] == []
        assert set(summary["plane"]) == {"normal", "d", "residual_m"}
        assert len(summary["frame"]["quaternion"]) == 4
        assert summary["frame"]["origin"] == summary["corners"]["100"]
        assert summary["published"]["accepted_by"] == 1  # the running pointer took it
        assert "100 (lower-left) 20/20" in result.stderr  # per-marker progress
        doc = json.loads(out.read_text())
        assert doc["workspace"]["source"] == "aruco"
        assert doc["calibration"]["markers"]["101"]["samples"] == 20
        rows = list(csv.reader(out.with_suffix(".csv").open()))
        assert tuple(rows[0]) == HEADER and [r[0] for r in rows[1:]] == ["100", "101", "102", "103"]
    finally:
        code, up_out, up_err = stop_deixis(up)
    assert code == 0, up_err[-3000:]
    assert last_json_line(up_out)["workspace"]["source"] == "aruco"


def test_a_marker_out_of_view_stops_with_its_name_and_what_to_check(
    net: Net, tmp_path: Path
) -> None:
    up = _up(net, "--set", 'services=["camera"]', *CUT_OFF)
    try:
        # A short marker timeout must not include the camera's start.
        _wait_for(net, "deixis/demo/sim/cam0/truth")
        result = run_deixis(
            "calibrate", "aruco", "--timeout", "3", "--samples", "5",
            "--out", str(tmp_path / "ws.json"), *CUT_OFF, env=net.env, timeout=90,
        )  # fmt: skip
    finally:
        stop_deixis(up)
    assert result.returncode == 1, result.stderr[-2000:]
    assert "marker 100 (lower-left) (0 of 5 samples) not seen enough within 3 s" in result.stderr
    for hint in ("lighting", "occlusion", "marker_size_m", "dictionary"):
        assert hint in result.stderr
    assert "101 (upper-left) 5/5" in result.stderr
    assert not (tmp_path / "ws.json").exists()


def test_no_camera_is_said_plainly(net: Net, hub: object) -> None:
    result = run_deixis("calibrate", "aruco", "--timeout", "1.5", env=net.env, timeout=60)
    assert result.returncode == 1
    assert "no camera frames on deixis/demo/camera/cam0/frame within 1.5 s" in result.stderr
