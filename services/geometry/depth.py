"""Depth look-up and keypoint deprojection that never invent a depth.

The reference read one raw depth pixel at the keypoint, and for a missing keypoint (-1, -1)
it read ``depth[-1, -1]`` (the image's last pixel) and deprojected that. Here a missing,
off-image or low-score keypoint is never deprojected, and depth is the median of the valid
(non-zero) values in a small window, which rides over RealSense holes and edge flicker.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .intrinsics import Intrinsics
from .projection import deproject

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
DepthImage = NDArray[np.uint16]


def _check_args(depth: NDArray[np.generic], depth_scale: float, window: int) -> None:
    if depth.ndim != 2:
        raise ValueError(f"depth must be a 2D (H, W) image, got shape {depth.shape}")
    if not np.issubdtype(depth.dtype, np.integer):
        raise ValueError(f"depth must hold integer z16 units, got dtype {depth.dtype}")
    if not (math.isfinite(depth_scale) and depth_scale > 0.0):
        raise ValueError(f"depth_scale must be positive (metres per unit), got {depth_scale}")
    if window < 1 or window % 2 == 0:
        raise ValueError(f"window must be a positive odd number of pixels, got {window}")


def pixel_index(u: float, v: float, width: int, height: int) -> tuple[int, int] | None:
    """The pixel (column, row) containing image point (u, v), or None when off the image.

    Pixel centres are at integer coordinates, so rounding is half-up (``floor(x + 0.5)``),
    not Python's round-half-to-even.
    """
    if not (math.isfinite(u) and math.isfinite(v)):
        return None
    col = math.floor(u + 0.5)
    row = math.floor(v + 0.5)
    if not (0 <= col < width and 0 <= row < height):
        return None
    return col, row


def robust_depth(
    depth: DepthImage, depth_scale: float, u: float, v: float, window: int = 5
) -> float | None:
    """Median valid depth (metres) in a ``window`` x ``window`` box around pixel (u, v).

    The box is clipped to the image; zeros (no depth) are ignored. Returns None when (u, v)
    is off the image or not finite, or when the box holds no valid value.
    """
    _check_args(depth, depth_scale, window)
    index = pixel_index(u, v, depth.shape[1], depth.shape[0])
    if index is None:
        return None
    col, row = index
    half = window // 2
    box = depth[max(row - half, 0) : row + half + 1, max(col - half, 0) : col + half + 1]
    valid = box[box > 0]
    if valid.size == 0:
        return None
    return float(np.median(valid.astype(np.float64))) * depth_scale


def robust_depths(
    depth: DepthImage, depth_scale: float, uv: ArrayLike, window: int = 5
) -> FloatArray:
    """Vectorised :func:`robust_depth` for (N, 2) image points; NaN where it gives None."""
    _check_args(depth, depth_scale, window)
    pts = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    height, width = depth.shape
    half = window // 2
    out = np.full(pts.shape[0], np.nan)
    finite = np.all(np.isfinite(pts), axis=1)
    cols = np.zeros(pts.shape[0], dtype=np.int64)
    rows = np.zeros(pts.shape[0], dtype=np.int64)
    cols[finite] = np.floor(pts[finite, 0] + 0.5).astype(np.int64)
    rows[finite] = np.floor(pts[finite, 1] + 0.5).astype(np.int64)
    inside = finite & (cols >= 0) & (cols < width) & (rows >= 0) & (rows < height)
    if not inside.any():
        return out
    # Gather only the boxes (not a padded copy of the whole image): off-image cells read as
    # "no depth", which the median ignores.
    offsets = np.arange(window) - half
    r = rows[inside][:, None, None] + offsets[None, :, None]
    c = cols[inside][:, None, None] + offsets[None, None, :]
    off = (r < 0) | (r >= height) | (c < 0) | (c >= width)
    boxes = depth[np.clip(r, 0, height - 1), np.clip(c, 0, width - 1)].astype(np.float64)
    boxes[off | (boxes <= 0)] = np.nan
    boxes = boxes.reshape(-1, window * window)
    boxes.sort(axis=1)  # NaNs sort last
    count = np.count_nonzero(~np.isnan(boxes), axis=1)
    has = count > 0
    lo = np.where(has, (count - 1) // 2, 0)
    hi = np.where(has, count // 2, 0)
    idx = np.arange(boxes.shape[0])
    median = 0.5 * (boxes[idx, lo] + boxes[idx, hi])
    out[np.flatnonzero(inside)] = np.where(has, median * depth_scale, np.nan)
    return out


def _keypoint_ok(u: float, v: float, score: float, min_score: float) -> bool:
    # Missing keypoints arrive as NaN or negative coordinates ((-1, -1) in OpenPose).
    if not all(math.isfinite(x) for x in (u, v, score)):
        return False
    return u >= 0.0 and v >= 0.0 and score >= min_score


def deproject_keypoint(
    intr: Intrinsics,
    depth: DepthImage,
    depth_scale: float,
    u: float,
    v: float,
    score: float,
    min_score: float,
    window: int = 5,
) -> FloatArray | None:
    """Camera-frame point (3,) of a 2D keypoint, or None when it must not be used.

    None for a missing keypoint (NaN or negative coordinates), one off the image, one with
    ``score < min_score`` or without valid depth around it. The point is deprojected at the
    keypoint's sub-pixel position with the window's median depth. ``depth`` must be aligned
    to the stream ``intr`` describes (same size), else ``ValueError``.
    """
    if depth.shape != (intr.height, intr.width):
        raise ValueError(
            f"depth is {depth.shape[1]}x{depth.shape[0]} but intrinsics are "
            f"{intr.width}x{intr.height}: depth must be aligned to this stream"
        )
    if not _keypoint_ok(float(u), float(v), float(score), float(min_score)):
        return None
    z = robust_depth(depth, depth_scale, float(u), float(v), window)
    if z is None:
        return None
    result: FloatArray = deproject(intr, (float(u), float(v)), z)[0]
    return result


def deproject_keypoints(
    intr: Intrinsics,
    depth: DepthImage,
    depth_scale: float,
    uv: ArrayLike,
    scores: ArrayLike,
    min_score: float,
    window: int = 5,
) -> tuple[FloatArray, BoolArray]:
    """Vectorised :func:`deproject_keypoint`: points (N, 3) (NaN rows) and a valid mask (N,)."""
    if depth.shape != (intr.height, intr.width):
        raise ValueError(
            f"depth is {depth.shape[1]}x{depth.shape[0]} but intrinsics are "
            f"{intr.width}x{intr.height}: depth must be aligned to this stream"
        )
    pts = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    sc = np.asarray(scores, dtype=np.float64).reshape(-1)
    if sc.shape[0] != pts.shape[0]:
        raise ValueError(f"{pts.shape[0]} keypoints but {sc.shape[0]} scores")
    with np.errstate(invalid="ignore"):
        ok = (
            np.all(np.isfinite(pts), axis=1)
            & np.isfinite(sc)
            & (pts[:, 0] >= 0.0)
            & (pts[:, 1] >= 0.0)
            & (sc >= min_score)
        )
    z = np.full(pts.shape[0], np.nan)
    if ok.any():
        z[ok] = robust_depths(depth, depth_scale, pts[ok], window)
    valid = ok & np.isfinite(z)
    points = np.full((pts.shape[0], 3), np.nan)
    if valid.any():
        points[valid] = deproject(intr, pts[valid], z[valid])
    return points, valid
