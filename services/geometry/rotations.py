"""Unit-quaternion helpers, ROS order (x, y, z, w), Hamilton product.

Kept minimal and dependency-free so the workplane frame can be built exactly as the thesis
describes (two quaternions) and still be checked against a plain rotation matrix.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def _vec(values: ArrayLike, size: int, name: str) -> FloatArray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def quat_from_axis_angle(axis: ArrayLike, angle: float) -> FloatArray:
    """Quaternion (x, y, z, w) rotating by ``angle`` radians about ``axis`` (any length > 0)."""
    a = _vec(axis, 3, "axis")
    norm = float(np.linalg.norm(a))
    if norm == 0.0:
        raise ValueError("rotation axis must be non-zero")
    half = 0.5 * float(angle)
    xyz = a / norm * np.sin(half)
    return np.array([xyz[0], xyz[1], xyz[2], np.cos(half)], dtype=np.float64)


def quat_multiply(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``); broadcasts over (..., 4)."""
    qa = np.asarray(a, dtype=np.float64)
    qb = np.asarray(b, dtype=np.float64)
    if qa.shape[-1:] != (4,) or qb.shape[-1:] != (4,):
        raise ValueError("quaternions must have a trailing dimension of 4")
    ax, ay, az, aw = qa[..., 0], qa[..., 1], qa[..., 2], qa[..., 3]
    bx, by, bz, bw = qb[..., 0], qb[..., 1], qb[..., 2], qb[..., 3]
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_to_matrix(q: ArrayLike) -> FloatArray:
    """Rotation matrix of a quaternion (normalised first; thesis eq. 3.31)."""
    v = _vec(q, 4, "quaternion")
    norm = float(np.linalg.norm(v))
    if norm == 0.0:
        raise ValueError("quaternion must be non-zero")
    x, y, z, w = v / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ],
        dtype=np.float64,
    )


def matrix_to_quat(matrix: ArrayLike) -> FloatArray:
    """Quaternion (x, y, z, w) of a rotation matrix, with ``w >= 0`` (Shepperd's method).

    Branches on the largest diagonal term so precision does not collapse near 180 degrees.
    """
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        raise ValueError(f"matrix must be a finite 3x3 array, got shape {m.shape}")
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    diag = (m[0, 0], m[1, 1], m[2, 2])
    if trace >= max(diag):
        s = 2.0 * np.sqrt(max(1.0 + trace, 0.0))
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif diag[0] >= diag[1] and diag[0] >= diag[2]:
        s = 2.0 * np.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 0.0))
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif diag[1] >= diag[2]:
        s = 2.0 * np.sqrt(max(1.0 - m[0, 0] + m[1, 1] - m[2, 2], 0.0))
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(max(1.0 - m[0, 0] - m[1, 1] + m[2, 2], 0.0))
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    out = np.array(q, dtype=np.float64)
    out /= np.linalg.norm(out)
    if out[3] < 0.0:
        out = -out
    return out


def rotate(q: ArrayLike, vectors: ArrayLike) -> FloatArray:
    """Rotate vectors ((3,) or (N, 3)) by quaternion ``q``; returns (N, 3)."""
    vs = np.asarray(vectors, dtype=np.float64).reshape(-1, 3)
    return vs @ quat_to_matrix(q).T
