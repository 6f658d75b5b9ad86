"""Calibration error against the simulated cell's truth (only meaningful with the sim camera).

The truth is the calibrating command's own `sim` settings: pass the calibrator the same cell
file and `--set sim...` overrides as the camera, or the errors describe another cell.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from services.geometry import WorkplaneFrame
from services.sim.scene import board_corners_camera, world_to_camera
from settings.sim import SimConfig

F64 = NDArray[np.float64]


def rotation_angle_deg(a: F64, b: F64) -> float:
    """Angle of the rotation taking ``a`` to ``b`` (geodesic distance, degrees)."""
    cos = (float(np.trace(a.T @ b)) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def truth_errors(
    corners: Mapping[int, F64], frame: WorkplaneFrame, sim: SimConfig
) -> dict[str, Any]:
    """Per-marker corner error (m), workplane-axes error (deg) and origin error (m)."""
    truth = dict(zip(sim.board.marker_ids, board_corners_camera(sim), strict=True))
    errors = {
        str(mid): float(np.linalg.norm(np.asarray(p) - truth[mid]))
        for mid, p in corners.items()
        if mid in truth
    }
    # World = workplane in the sim, so its rotation's columns are the true axes in camera.
    true_rotation = world_to_camera(sim)[:3, :3]
    origin_id = sim.board.marker_ids[0]
    return {
        "truth_error_m": errors,
        "truth_error_median_m": float(np.median(list(errors.values()))) if errors else None,
        "axes_error_deg": rotation_angle_deg(frame.rotation, true_rotation),
        "origin_error_m": float(np.linalg.norm(frame.origin - truth[origin_id])),
    }
