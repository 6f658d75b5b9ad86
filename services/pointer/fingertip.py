"""The pointing fingertip, found in the depth image beyond the wrist.

No pose layout here has a fingertip (BlazePose's `index` landmark is the first knuckle, a
median 33 px behind the tip on the simulated operator), yet the fingertip is the end of the
line people sight along. The depth image sees the finger: it is the end of the hand, above
the table. So, from the wrist along the forearm's direction, the points of the aligned depth
image that lie above the table plane and within a finger's reach of that axis are binned by
their distance along it; the tip is where that run of occupied bins ends (a gap wider than
`gap_m` ends it, so a bolt on the table ahead of the finger is not taken for it). Depth sees
the finger's camera-facing surface, a few millimetres from its centre line.

Pure numpy: the frame's own depth, intrinsics and table plane in, a camera-frame point out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.geometry import Intrinsics, Plane, deproject, project

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class FingertipSearch:
    """How the fingertip is looked for (metres). `reach` scales the hand length that bounds
    the search along the axis; `min_beyond_m` is the least the tip must lie past the wrist."""

    above_table_m: float = 0.02
    axis_radius_m: float = 0.035
    bin_m: float = 0.005
    gap_m: float = 0.02
    reach: float = 1.6
    min_beyond_m: float = 0.03
    min_points: int = 2


@dataclass(frozen=True, slots=True)
class Fingertip:
    """The tip (camera frame, m), its pixel and depth as the camera saw them, and how far
    past the wrist along the axis it lies."""

    point: FloatArray
    u: float
    v: float
    z: float
    beyond_wrist_m: float


def find_fingertip(
    depth: NDArray[np.uint16],
    depth_scale: float,
    intr: Intrinsics,
    plane: Plane,
    wrist: FloatArray,
    direction: FloatArray,
    hand_length_m: float,
    search: FingertipSearch = FingertipSearch(),
) -> Fingertip | None:
    """The fingertip beyond `wrist` (camera frame) along `direction` (the forearm's), or None
    when the depth image shows no finger there."""
    norm = float(np.linalg.norm(direction))
    if not (norm > 1e-9 and math.isfinite(norm) and hand_length_m > 0.0):
        return None
    axis = np.asarray(direction, dtype=np.float64) / norm
    reach = search.reach * hand_length_m
    box = _search_box(intr, wrist, axis, reach, search.axis_radius_m, depth.shape)
    if box is None:
        return None
    x0, y0, x1, y1 = box
    sub = depth[y0:y1, x0:x1]
    rows, cols = np.nonzero(sub)
    if rows.size == 0:
        return None
    z = sub[rows, cols].astype(np.float64) * depth_scale
    pixels = np.column_stack([cols + x0, rows + y0]).astype(np.float64)
    points = deproject(intr, pixels, z)
    rel = points - wrist
    along = rel @ axis
    radial = np.linalg.norm(rel - along[:, None] * axis, axis=1)
    above = plane.signed_distance(points)
    keep = (
        (above > search.above_table_m)
        & (radial < search.axis_radius_m)
        & (along > -search.gap_m)
        & (along < reach)
    )
    if int(keep.sum()) < search.min_points:
        return None
    along_kept = along[keep]
    bins = np.floor(along_kept / search.bin_m).astype(np.int64)
    end = _run_end(bins, search.gap_m, search.bin_m)
    if end is None:
        return None
    at_tip = (bins >= end - 1) & (bins <= end)
    if int(at_tip.sum()) < search.min_points:
        return None
    idx = np.flatnonzero(keep)[at_tip]
    tip = points[idx].mean(axis=0)
    beyond = float((tip - wrist) @ axis)
    if beyond < search.min_beyond_m:
        return None
    u, v = pixels[idx].mean(axis=0)
    return Fingertip(tip, float(u), float(v), float(tip[2]), beyond)


def _run_end(bins: NDArray[np.int64], gap_m: float, bin_m: float) -> int | None:
    """The last bin of the run of occupied bins that starts nearest the wrist (bin 0 or the
    first occupied one after it), bridging gaps up to `gap_m`."""
    occupied = np.unique(bins)
    max_gap = max(1, round(gap_m / bin_m))
    start = occupied[occupied >= -max_gap]
    if start.size == 0:
        return None
    end = int(start[0])
    for b in start[1:]:
        if int(b) - end > max_gap:
            break
        end = int(b)
    return end


def _search_box(
    intr: Intrinsics,
    wrist: FloatArray,
    axis: FloatArray,
    reach: float,
    radius: float,
    shape: tuple[int, ...],
) -> tuple[int, int, int, int] | None:
    """The image box that holds the cylinder from the wrist along the axis: the projections
    of its two ends, padded by the radius at the nearer end's range."""
    ends = np.vstack([wrist, wrist + reach * axis])
    if not np.all(ends[:, 2] > 0.1):
        return None
    uv = project(intr, ends)
    pad = radius * max(intr.fx, intr.fy) / float(ends[:, 2].min()) + 2.0
    height, width = shape[0], shape[1]
    x0 = max(0, math.floor(float(uv[:, 0].min()) - pad))
    x1 = min(width, math.ceil(float(uv[:, 0].max()) + pad) + 1)
    y0 = max(0, math.floor(float(uv[:, 1].min()) - pad))
    y1 = min(height, math.ceil(float(uv[:, 1].max()) + pad) + 1)
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1, y1
