"""Planes in camera coordinates: ``normal . x + d = 0``.

Fitted planes have a unit normal oriented toward the camera (origin), so ``d > 0`` and the
signed distance of a point above the table (camera side) is positive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

# Relative size of the second singular value below which points count as collinear.
_COLLINEAR_RTOL = 1e-6


class GeometryError(ValueError):
    """Input that has no geometric answer (collinear corners, zero-length axis, ...)."""


@dataclass(frozen=True)
class Plane:
    """Plane ``normal . x + d = 0`` (metres); ``residual_m`` is the RMS fit distance."""

    normal: FloatArray
    d: float
    residual_m: float = 0.0

    def __post_init__(self) -> None:
        # Freeze the array too, so a shared Plane cannot be changed behind a consumer's back.
        normal = np.array(self.normal, dtype=np.float64)
        if normal.shape != (3,) or not np.all(np.isfinite(normal)):
            raise GeometryError(f"plane normal must be 3 finite numbers, got {self.normal!r}")
        if not (np.isfinite(self.d) and np.isfinite(self.residual_m)):
            raise GeometryError("plane d and residual_m must be finite")
        normal.flags.writeable = False
        object.__setattr__(self, "normal", normal)
        object.__setattr__(self, "d", float(self.d))
        object.__setattr__(self, "residual_m", float(self.residual_m))

    def signed_distance(self, points: ArrayLike) -> FloatArray:
        """Signed distances (N,) of points ((3,) or (N, 3)); positive on the normal's side."""
        pts = _points(points, 1, "points")
        result: FloatArray = pts @ self.normal + self.d
        return result

    def project_points(self, points: ArrayLike) -> FloatArray:
        """Orthogonal projections (N, 3) of points onto the plane."""
        pts = _points(points, 1, "points")
        dist = self.signed_distance(pts)
        return pts - dist[:, None] * self.normal[None, :] / float(self.normal @ self.normal)


def _points(points: ArrayLike, min_count: int, name: str) -> FloatArray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise GeometryError(f"{name} must have shape (N, 3), got {np.shape(points)}")
    if arr.shape[0] < min_count:
        raise GeometryError(f"{name} needs at least {min_count} points, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise GeometryError(f"{name} contain NaN or inf")
    return arr


def _orient_toward_camera(normal: FloatArray, d: float) -> tuple[FloatArray, float]:
    # The camera sits at the origin, whose signed distance is d: make it positive. A plane
    # through the camera (d == 0) cannot be seen; fall back to facing -z (toward the lens).
    if d < 0.0 or (d == 0.0 and normal[2] > 0.0):
        return -normal, -d
    return normal, d


def plane_from_three_points(p0: ArrayLike, p1: ArrayLike, p2: ArrayLike) -> Plane:
    """Exact plane through three points, normal toward the camera; collinear raises."""
    pts = _points(np.stack([np.asarray(p, dtype=np.float64) for p in (p0, p1, p2)]), 3, "points")
    cross = np.cross(pts[1] - pts[0], pts[2] - pts[0])
    norm = float(np.linalg.norm(cross))
    scale = max(
        float(np.linalg.norm(pts[1] - pts[0])) * float(np.linalg.norm(pts[2] - pts[0])),
        np.finfo(np.float64).tiny,
    )
    if norm <= _COLLINEAR_RTOL * scale or norm == 0.0:
        raise GeometryError("the three points are collinear or coincide: no unique plane")
    normal = cross / norm
    normal, d = _orient_toward_camera(normal, -float(normal @ pts.mean(axis=0)))
    return Plane(normal=normal, d=d, residual_m=0.0)


def fit_plane(points: ArrayLike) -> Plane:
    """Least-squares plane (total least squares via SVD) through N >= 3 points.

    The normal is the right singular vector of the smallest singular value of the centred
    points; ``residual_m`` is the RMS point-to-plane distance. Raises ``GeometryError``
    when the points do not span a plane (all coincident or collinear).
    """
    pts = _points(points, 3, "points")
    centroid = pts.mean(axis=0)
    centred = pts - centroid
    _, s, vt = np.linalg.svd(centred, full_matrices=False)
    if s[0] == 0.0 or s[1] <= _COLLINEAR_RTOL * s[0]:
        raise GeometryError(
            "points are collinear or coincide: they do not define a plane "
            f"(singular values {s[0]:.3g}, {s[1]:.3g})"
        )
    normal = vt[2] / np.linalg.norm(vt[2])
    normal, d = _orient_toward_camera(normal, -float(normal @ centroid))
    residual = float(np.sqrt(np.mean((centred @ normal) ** 2)))
    return Plane(normal=normal, d=d, residual_m=residual)


def reference_plane(corners: ArrayLike) -> Plane:
    """The reference code's plane, reproduced exactly (for a "reference mode").

    ``n = (c1 - c2) x (c3 - c2) / (|.| + 1e-6)``, ``d = -n . c3``: corner 0 is unused, the
    normal is only nearly unit (the 1e-6 is in the corners' units) and its side is whatever
    the corner order gives (toward the camera for corners ordered as seen in the image).
    Collinear corners give a zero normal, not an error, as in the reference; every ray is
    then reported parallel. ``residual_m`` is the RMS of ``n . c + d`` over all 4 corners,
    i.e. how far corner 0 is off the plane.
    """
    c = np.asarray(corners, dtype=np.float64)
    if c.shape != (4, 3):
        raise GeometryError(f"corners must have shape (4, 3), got {c.shape}")
    if not np.all(np.isfinite(c)):
        raise GeometryError("corners contain NaN or inf")
    normal_v = np.cross(c[1] - c[2], c[3] - c[2])
    normal = normal_v / (np.linalg.norm(normal_v) + 1e-6)
    d = -float(np.dot(normal, c[3]))
    residual = float(np.sqrt(np.mean((c @ normal + d) ** 2)))
    return Plane(normal=normal, d=d, residual_m=residual)
