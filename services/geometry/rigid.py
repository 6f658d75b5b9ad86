"""Rigid transforms (rotation and translation, no scale) fitted to point pairs: Kabsch/Umeyama.

Used for the robot's frame: the same touched points in the workplane and in the robot base
frame give the transform between them. A proper rotation is always returned (det = +1): a
mirrored set of pairs is not a reflection to fit but a mistake, and its residuals say so.
Sets whose points lie (nearly) on one line or on one spot are refused with what to change,
because the rotation about that line (or every rotation) is then not determined.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .plane import GeometryError
from .rotations import matrix_to_quat, quat_to_matrix

FloatArray = NDArray[np.float64]


class RigidFitError(GeometryError):
    """Point pairs that give no trustworthy transform; the message says what to fix. `fit` is
    the refused fit when there was one (residuals over the threshold), for the report."""

    def __init__(self, message: str, fit: RigidFit | None = None) -> None:
        super().__init__(message)
        self.fit = fit


@dataclass(frozen=True)
class RigidTransform:
    """``b = rotation @ a + translation`` for a point ``a`` of one frame, ``b`` of the other."""

    rotation: FloatArray  # (3, 3), orthonormal, det +1
    translation: FloatArray  # (3,)

    def __post_init__(self) -> None:
        r = np.array(self.rotation, dtype=np.float64)
        t = np.array(self.translation, dtype=np.float64).reshape(-1)
        if r.shape != (3, 3) or t.shape != (3,) or not np.all(np.isfinite(r)):
            raise GeometryError("a rigid transform needs a finite 3x3 rotation and 3-vector")
        if not np.all(np.isfinite(t)):
            raise GeometryError("a rigid transform's translation must be finite")
        if not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0.0:
            raise GeometryError("rotation is not a proper rotation (orthonormal, det +1)")
        r.flags.writeable = False
        t.flags.writeable = False
        object.__setattr__(self, "rotation", r)
        object.__setattr__(self, "translation", t)

    @classmethod
    def from_quaternion(cls, quaternion: ArrayLike, translation: ArrayLike) -> RigidTransform:
        """From a quaternion (x, y, z, w) and a translation."""
        return cls(quat_to_matrix(quaternion), np.asarray(translation, dtype=np.float64))

    @property
    def quaternion(self) -> FloatArray:
        """The rotation as (x, y, z, w), w >= 0."""
        return matrix_to_quat(self.rotation)

    def apply(self, points: ArrayLike) -> FloatArray:
        """Map (3,) or (N, 3) points; returns (N, 3)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out: FloatArray = p @ self.rotation.T + self.translation
        return out

    def inverse(self) -> RigidTransform:
        return RigidTransform(self.rotation.T, -self.rotation.T @ self.translation)


@dataclass(frozen=True)
class RigidFit:
    """A fitted transform and how well each pair agrees with it (metres)."""

    transform: RigidTransform
    residuals_m: FloatArray  # (N,) |R a_i + t - b_i|

    @property
    def rms_m(self) -> float:
        return float(np.sqrt(np.mean(self.residuals_m**2)))

    @property
    def max_m(self) -> float:
        return float(np.max(self.residuals_m))


def _pairs(a: ArrayLike, b: ArrayLike) -> tuple[FloatArray, FloatArray]:
    pa = np.asarray(a, dtype=np.float64)
    pb = np.asarray(b, dtype=np.float64)
    if pa.ndim != 2 or pa.shape[1] != 3 or pa.shape != pb.shape:
        raise RigidFitError(
            f"point pairs must be two (N, 3) arrays of the same shape, got {pa.shape} and "
            f"{pb.shape}"
        )
    if len(pa) < 3:
        raise RigidFitError(f"a rigid transform needs at least 3 point pairs, got {len(pa)}")
    if not (np.all(np.isfinite(pa)) and np.all(np.isfinite(pb))):
        raise RigidFitError("point pairs contain NaN or infinity")
    return pa, pb


def spread(points: ArrayLike) -> tuple[float, float]:
    """(RMS distance of the points from their centroid, RMS distance from their best line)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    s = np.linalg.svd(p - p.mean(axis=0), compute_uv=False) / np.sqrt(len(p))
    return float(np.sqrt(np.sum(s**2))), float(np.sqrt(np.sum(s[1:] ** 2)))


def check_spread(points: ArrayLike, min_spread_m: float, frame: str) -> None:
    """Refuse points on one spot or one line: the rotation would not be determined."""
    around, off_line = spread(points)
    if around < min_spread_m:
        raise RigidFitError(
            f"the {frame} points are all within {around * 1000:.1f} mm (RMS) of one spot: "
            "touch points spread over the table, e.g. the board's four corner markers"
        )
    if off_line < min_spread_m:
        raise RigidFitError(
            f"the {frame} points lie on one line (RMS {off_line * 1000:.1f} mm off it, need "
            f"{min_spread_m * 1000:.0f} mm): add a point away from that line, e.g. another "
            "corner of the board"
        )


def fit_rigid(a: ArrayLike, b: ArrayLike) -> RigidFit:
    """The least-squares rigid transform taking points ``a`` onto ``b`` (Kabsch, no scale).

    Only refuses what has no answer at all (fewer than 3 pairs, non-finite, shapes); see
    ``fit_checked`` for the checks a calibration wants.
    """
    pa, pb = _pairs(a, b)
    ca, cb = pa.mean(axis=0), pb.mean(axis=0)
    h = (pa - ca).T @ (pb - cb)
    u, _, vt = np.linalg.svd(h)
    # The sign fix keeps det(R) = +1: the best proper rotation, never a reflection.
    d = 1.0 if np.linalg.det(vt.T @ u.T) >= 0.0 else -1.0
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    transform = RigidTransform(r, cb - r @ ca)
    residuals = np.linalg.norm(transform.apply(pa) - pb, axis=1)
    return RigidFit(transform, residuals)


def fit_checked(
    a: ArrayLike,
    b: ArrayLike,
    max_residual_m: float,
    min_spread_m: float,
    names: tuple[str, str] = ("first", "second"),
    labels: list[str] | None = None,
) -> RigidFit:
    """``fit_rigid`` that refuses degenerate sets (in either frame) and any pair whose residual
    exceeds ``max_residual_m``, naming the worst pairs (``labels``, else their 1-based numbers)."""
    pa, pb = _pairs(a, b)
    check_spread(pa, min_spread_m, names[0])
    check_spread(pb, min_spread_m, names[1])
    fit = fit_rigid(pa, pb)
    over = [i for i in np.argsort(-fit.residuals_m) if fit.residuals_m[i] > max_residual_m]
    if over:
        name = labels or [f"pair {i + 1}" for i in range(len(pa))]
        worst = ", ".join(f"{name[i]} {fit.residuals_m[i] * 1000:.1f} mm" for i in over)
        raise RigidFitError(
            f"the fit leaves {worst} off (max allowed {max_residual_m * 1000:g} mm): check "
            f"{'that pair' if len(over) == 1 else 'those pairs'} (a wrong marker, a slipped "
            "tool tip, a moved board), or add pairs",
            fit,
        )
    return fit
