"""Is the calibrated table believable? Corner angles, flatness, size: warnings a person can act on.

The workplane frame takes its y axis from corner 0 -> 1 and assumes a right angle there (the
thesis notes that the corners' right angle directly decides the frame's accuracy), and the
pointer intersects rays with one plane: so a board that is not rectangular within 3 degrees
or whose corners are not coplanar within 1 cm is reported, as is a size that disagrees with
the printed board (a wrong marker-size setting or the wrong board).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from services.geometry import fit_plane

F64 = NDArray[np.float64]

CORNER_NAMES = ("lower-left", "upper-left", "upper-right", "lower-right")
MAX_ANGLE_DEG = 3.0
MAX_OFF_PLANE_M = 0.01
MAX_SIZE_ERROR_M = 0.02


@dataclass
class BoardReport:
    """Measured shape of the four corners and the warnings it raises."""

    angles_deg: list[float]
    off_plane_m: list[float]
    width_m: float
    height_m: float
    warnings: list[str] = field(default_factory=list)

    def as_json(self) -> dict[str, object]:
        return {
            "angles_deg": [round(a, 3) for a in self.angles_deg],
            "off_plane_m": [round(d, 5) for d in self.off_plane_m],
            "width_m": round(self.width_m, 5),
            "height_m": round(self.height_m, 5),
            "warnings": list(self.warnings),
        }


def corner_angles_deg(corners: F64) -> list[float]:
    """Interior angle at each corner of the quadrilateral (3D, degrees)."""
    out = []
    for i in range(4):
        a = corners[(i - 1) % 4] - corners[i]
        b = corners[(i + 1) % 4] - corners[i]
        cos = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
        out.append(float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))))
    return out


def check_board(
    corners: ArrayLike,
    labels: Sequence[str] | None = None,
    expected_size_m: tuple[float, float] | None = None,
) -> BoardReport:
    """Angles and flatness of 4 ordered corners (lower-left, upper-left, upper-right,
    lower-right); with ``expected_size_m`` = (width 0->3, height 0->1) also their size."""
    c = np.asarray(corners, dtype=np.float64)
    if c.shape != (4, 3):
        raise ValueError(f"need 4 corners (x, y, z), got shape {c.shape}")
    names = list(labels) if labels is not None else list(CORNER_NAMES)
    angles = corner_angles_deg(c)
    plane = fit_plane(c)
    off = [float(abs(v)) for v in plane.signed_distance(c)]
    width = float(np.mean([np.linalg.norm(c[3] - c[0]), np.linalg.norm(c[2] - c[1])]))
    height = float(np.mean([np.linalg.norm(c[1] - c[0]), np.linalg.norm(c[2] - c[3])]))
    report = BoardReport(angles, off, width, height)
    worst = int(np.argmax([abs(a - 90.0) for a in angles]))
    if abs(angles[worst] - 90.0) > MAX_ANGLE_DEG:
        report.warnings.append(
            f"not rectangular: the angle at {names[worst]} is {angles[worst]:.1f} degrees "
            f"(90 +- {MAX_ANGLE_DEG:g} expected); check the corner order and that the board "
            "is flat and square"
        )
    if max(off) > MAX_OFF_PLANE_M:
        far = int(np.argmax(off))
        report.warnings.append(
            f"not coplanar: {names[far]} is {off[far] * 100:.1f} cm off the plane of the "
            f"corners (limit {MAX_OFF_PLANE_M * 100:g} cm); is the table flat, is a marker "
            "lifted, is the depth there valid?"
        )
    if expected_size_m is not None:
        ew, eh = expected_size_m
        if abs(width - ew) > MAX_SIZE_ERROR_M or abs(height - eh) > MAX_SIZE_ERROR_M:
            report.warnings.append(
                f"size {width * 100:.1f} x {height * 100:.1f} cm differs from the board's "
                f"{ew * 100:g} x {eh * 100:g} cm by more than {MAX_SIZE_ERROR_M * 100:g} cm"
            )
    return report


def check_marker_size(measured_m: float | None, setting_m: float, marker: str) -> str | None:
    """A warning when depth measures a marker >10 % off its size setting (PnP would scale)."""
    if measured_m is None or setting_m <= 0:
        return None
    if abs(measured_m - setting_m) > 0.1 * setting_m:
        return (
            f"marker {marker} measures {measured_m * 100:.1f} cm across in depth but the "
            f"size setting is {setting_m * 100:g} cm (workspace.board.marker_size_m)"
        )
    return None
