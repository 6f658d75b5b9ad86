"""Point-in-workspace tests.

``contains`` works in the workplane's own 2D coordinates, so a tilted table is handled
correctly; ``reference_box_contains`` keeps the reference's camera-frame box for comparison.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .plane import GeometryError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def _xy(values: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise GeometryError(f"{name} must have shape (N, 2), got {np.shape(values)}")
    return arr


def contains(polygon_xy: ArrayLike, points_xy: ArrayLike, *, edge_tol: float = 1e-9) -> BoolArray:
    """Which points lie inside a simple polygon (convex or not), by the even-odd rule.

    Points within ``edge_tol`` (same units as the coordinates) of an edge or vertex count as
    inside, so a target exactly on the board's border is kept. Vertex order (clockwise or
    not) does not matter; the closing edge is implicit. NaN points are outside. For a
    self-intersecting polygon the even-odd rule (not the winding number) decides.
    """
    poly = _xy(polygon_xy, "polygon_xy")
    pts = _xy(points_xy, "points_xy")
    if poly.shape[0] < 3:
        raise GeometryError(f"a polygon needs at least 3 vertices, got {poly.shape[0]}")
    if not np.all(np.isfinite(poly)):
        raise GeometryError("polygon_xy contains NaN or inf")
    a = poly[None, :, :]  # (1, M, 2) edge starts
    b = np.roll(poly, -1, axis=0)[None, :, :]  # (1, M, 2) edge ends
    p = pts[:, None, :]  # (N, 1, 2)
    ax, ay, bx, by = a[..., 0], a[..., 1], b[..., 0], b[..., 1]
    px, py = p[..., 0], p[..., 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        # Even-odd crossing test with a half-open rule on y so shared vertices count once.
        straddles = (ay > py) != (by > py)
        x_cross = ax + (py - ay) * (bx - ax) / (by - ay)
        crossings = np.count_nonzero(straddles & (px < x_cross), axis=1)
        inside = (crossings % 2) == 1
        # Distance to each edge segment, for the on-edge rule.
        ex, ey = bx - ax, by - ay
        len2 = ex * ex + ey * ey
        s = np.clip(((px - ax) * ex + (py - ay) * ey) / np.where(len2 > 0, len2, 1.0), 0.0, 1.0)
        dx = px - (ax + s * ex)
        dy = py - (ay + s * ey)
        on_edge = np.any(dx * dx + dy * dy <= edge_tol * edge_tol, axis=1)
    finite = np.all(np.isfinite(pts), axis=1)
    result: BoolArray = (inside | on_edge) & finite
    return result


def reference_box_contains(corners: ArrayLike, points: ArrayLike) -> BoolArray:
    """The reference's test: strictly inside the camera-frame min/max box of the 4 corners.

    Kept for a "reference mode" only: it is wrong for a tilted table (a box, not the
    board), and because the comparisons are strict (``min < p < max`` per axis, as in the
    reference node) a board whose corners share one coordinate (e.g. parallel to the
    image plane, constant z) contains nothing. Comparisons follow the reference ROS 2 node.
    """
    c = np.asarray(corners, dtype=np.float64)
    if c.shape != (4, 3):
        raise GeometryError(f"corners must have shape (4, 3), got {c.shape}")
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim == 1:
        pts = pts.reshape(1, -1)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise GeometryError(f"points must have shape (N, 3), got {np.shape(points)}")
    lo = c.min(axis=0)
    hi = c.max(axis=0)
    with np.errstate(invalid="ignore"):
        result: BoolArray = np.all((pts > lo) & (pts < hi), axis=1)
    return result
