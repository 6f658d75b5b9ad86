"""ArUco calibration against the simulated cell's truth, in process (no Zenoh)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from services.calibrate.aruco import ArucoCalibration, CalibrationError, CalibrationResult
from services.calibrate.truth import rotation_angle_deg, truth_errors
from services.geometry import Intrinsics
from services.sim import SimConfig, SimulatedCell
from tests.helpers.sim_camera import geometry_intrinsics

OTHER_POSE = {"seed": 3, "camera": {"position": (0.3, -0.6, 1.6)}}
#: The pose the issue suggests: marker 100's lower edge falls just off the 640x480 image.
CUT_OFF_POSE = {"seed": 3, "camera": {"position": (0.3, -0.55, 1.5)}}


def _intr(cell: SimulatedCell) -> Intrinsics:
    return geometry_intrinsics(cell.intrinsics)


def _calibrate(
    cell: SimulatedCell, samples: int = 20, with_depth: bool = True, frames: int = 120
) -> ArucoCalibration:
    cal = ArucoCalibration(cell.config.board, samples)
    for seq in range(frames):
        if cal.done():
            break
        f = cell.render(seq)
        cal.add_frame(f.color, f.depth if with_depth else None, cell.depth_scale, _intr(cell))
    return cal


@pytest.fixture(scope="module")
def default_cell() -> SimulatedCell:
    return SimulatedCell(SimConfig(), 640, 480, 30.0)


def _report(name: str, result: CalibrationResult, cfg: SimConfig) -> dict[str, Any]:
    te = truth_errors(result.corners(), result.workspace.frame, cfg)
    mm = {k: round(v * 1000, 2) for k, v in te["truth_error_m"].items()}
    print(f"\n{name}: corner errors (mm) {mm}, axes {te['axes_error_deg']:.3f} deg")
    return te


def test_default_cell_corners_within_5_mm_and_axes_within_half_a_degree(
    default_cell: SimulatedCell,
) -> None:
    cal = _calibrate(default_cell)
    assert cal.done()
    result = cal.result("cam0")
    te = _report("default", result, default_cell.config)
    assert te["truth_error_median_m"] <= 0.005
    assert max(te["truth_error_m"].values()) <= 0.005
    assert te["axes_error_deg"] <= 0.5
    assert result.warnings == []
    assert all(e.method == "depth" and e.used >= 15 for e in result.estimates)
    # Each marker's own PnP pose is what depth corrects: centimetres off along the ray.
    truth = dict(zip((100, 101, 102, 103), default_cell.corners_camera(), strict=True))
    pnp = [np.linalg.norm(e.pnp_position - truth[e.marker_id]) for e in result.estimates]
    print(f"PnP-only centre errors (mm): {[round(float(p) * 1000, 1) for p in pnp]}")
    assert np.median(pnp) > 0.01
    # Marker orientations (the CSV's quaternions) agree with the board's axes to ~3 degrees.
    true_rot = default_cell.world_to_camera[:3, :3]
    for e in result.estimates:
        assert rotation_angle_deg(e.rotation, true_rot) < 3.5


def test_another_seed_and_camera_pose() -> None:
    cfg = SimConfig.model_validate(OTHER_POSE)
    cal = _calibrate(SimulatedCell(cfg, 640, 480, 30.0))
    te = _report("seed 3, camera (0.3, -0.6, 1.6)", cal.result("cam0"), cfg)
    assert te["truth_error_median_m"] <= 0.005
    assert te["axes_error_deg"] <= 0.5


def test_without_depth_the_pnp_pose_is_used_and_said_so(default_cell: SimulatedCell) -> None:
    cal = _calibrate(default_cell, samples=8, with_depth=False)
    result = cal.result("cam0")
    assert all(e.method == "pnp" for e in result.estimates)
    assert sum("no usable depth" in w for w in result.warnings) == 4
    te = _report("PnP only", result, default_cell.config)
    assert max(te["truth_error_m"].values()) < 0.08


def test_a_marker_out_of_view_is_named_with_what_to_check() -> None:
    cell = SimulatedCell(SimConfig.model_validate(CUT_OFF_POSE), 640, 480, 30.0)
    cal = _calibrate(cell, samples=3, frames=6)
    assert cal.missing() == [100]
    with pytest.raises(CalibrationError) as info:
        cal.result("cam0")
    text = str(info.value)
    assert "100 (lower-left) not seen in 6 frames" in text
    for hint in ("lighting", "occlusion", "marker_size_m = 0.08", "DICT_ARUCO_ORIGINAL"):
        assert hint in text
