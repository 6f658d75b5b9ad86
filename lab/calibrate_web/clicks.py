"""Clicked image points -> 3D corners, the plane's residual and what looks wrong (pure).

The reference deprojected each click with one pixel of a median-blurred depth image; here a
click's depth is the median of the valid depth in a window around it (holes and edge flicker
ignored) and the point is deprojected at the click's sub-pixel position. Warnings say which
click has no valid depth under it and whether the four corners are a believable rectangle.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from services.calibrate.checks import CORNER_NAMES, check_board
from services.geometry import GeometryError, Intrinsics, deproject, robust_depth
from services.workspace.model import WorkspaceModel

F64 = NDArray[np.float64]


@dataclass
class ClickedCorner:
    index: int
    u: float
    v: float
    xyz: F64 | None
    warning: str | None = None

    def as_json(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "name": CORNER_NAMES[self.index],
            "u": self.u,
            "v": self.v,
            "xyz": None if self.xyz is None else [float(c) for c in self.xyz],
            "warning": self.warning,
        }


@dataclass
class ClickResult:
    """What the page shows after every click, and the workspace once four corners are good."""

    corners: list[ClickedCorner]
    warnings: list[str] = field(default_factory=list)
    residual_m: float | None = None
    angles_deg: list[float] | None = None
    workspace: WorkspaceModel | None = None

    def as_json(self) -> dict[str, Any]:
        return {
            "corners": [c.as_json() for c in self.corners],
            "warnings": list(self.warnings),
            "residual_m": self.residual_m,
            "angles_deg": self.angles_deg,
            "complete": len(self.corners) == 4,
            "can_save": self.workspace is not None,
        }


def evaluate_clicks(
    points: Sequence[Sequence[float]],
    depth: NDArray[np.uint16],
    depth_scale: float,
    intr: Intrinsics,
    camera_id: str,
    window: int = 9,
) -> ClickResult:
    """Deproject up to four clicks (reference order) and judge them."""
    if len(points) > 4:
        raise ValueError(f"at most 4 corners, got {len(points)}")
    corners = []
    for i, p in enumerate(points):
        u, v = float(p[0]), float(p[1])
        z = robust_depth(depth, depth_scale, u, v, window)
        if z is None:
            warning = (
                f"no valid depth under corner {i + 1} ({CORNER_NAMES[i]}): click on the "
                "table surface, not on a hole, an edge or off the image"
            )
            corners.append(ClickedCorner(i, u, v, None, warning))
        else:
            corners.append(ClickedCorner(i, u, v, deproject(intr, (u, v), z)[0]))
    result = ClickResult(corners)
    result.warnings.extend(c.warning for c in corners if c.warning)
    good = [c.xyz for c in corners if c.xyz is not None]
    if len(corners) < 4 or len(good) < 4:
        return result
    xyz = np.array(good)
    try:
        model = WorkspaceModel.from_corners(camera_id, xyz, "web")
    except GeometryError as exc:
        result.warnings.append(f"these corners cannot be a table: {exc}")
        return result
    report = check_board(xyz)
    result.residual_m = float(model.plane.residual_m)
    result.angles_deg = [round(a, 2) for a in report.angles_deg]
    result.warnings.extend(report.warnings)
    result.workspace = model
    return result
