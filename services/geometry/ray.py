"""Ray-plane intersection for pointing rays (shoulder/elbow -> wrist and beyond).

A pointing ray only counts forward of its origin: a hit behind the person (t <= 0) is the
reference code's defect (a ray pointing away from the table still "hit" it) and is refused.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .plane import GeometryError, Plane

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

# |origin - through| at or below this (metres) has no direction.
_DEGENERATE_LENGTH_M = 1e-12


class RayStatus(enum.StrEnum):
    """Why a ray did or did not produce a hit."""

    OK = "ok"
    PARALLEL = "parallel"
    POINTING_AWAY = "pointing_away"
    DEGENERATE = "degenerate"
    NON_FINITE = "non_finite"


@dataclass(frozen=True)
class RayHits:
    """Per-ray results: ``points`` (N, 3) and ``t`` (N,) are NaN where undefined.

    ``t`` is in units of ``through - origin`` (t = 1 is the ``through`` point) and is kept
    for pointing-away rays (negative) so callers can report how far behind the hit was;
    ``points`` are NaN wherever ``valid`` is False.
    """

    points: FloatArray
    t: FloatArray
    valid: BoolArray
    reasons: tuple[RayStatus, ...]

    def __len__(self) -> int:
        return int(self.valid.shape[0])


def _rays(origin: ArrayLike, through: ArrayLike) -> tuple[FloatArray, FloatArray]:
    o = np.asarray(origin, dtype=np.float64)
    p = np.asarray(through, dtype=np.float64)
    if o.ndim == 1:
        o = o.reshape(1, -1)
    if p.ndim == 1:
        p = p.reshape(1, -1)
    if o.ndim != 2 or p.ndim != 2 or o.shape[1] != 3 or p.shape[1] != 3:
        raise GeometryError(
            f"origin and through must have shape (3,) or (N, 3), got {o.shape} and {p.shape}"
        )
    try:
        o, p = np.broadcast_arrays(o, p)
    except ValueError as exc:
        raise GeometryError(f"cannot pair {o.shape[0]} origins with {p.shape[0]} points") from exc
    return np.array(o), np.array(p)


def _reasons(codes: NDArray[np.int_]) -> tuple[RayStatus, ...]:
    table = tuple(RayStatus)
    return tuple(table[int(c)] for c in codes)


_CODE = {status: i for i, status in enumerate(RayStatus)}


def intersect_ray_plane(
    origin: ArrayLike,
    through: ArrayLike,
    plane: Plane,
    *,
    parallel_tol: float = 1e-6,
) -> RayHits:
    """Intersect rays ``origin + t (through - origin)``, t > 0, with ``plane``.

    A ray is refused as ``parallel`` when ``|n . u| <= parallel_tol |n| |u|`` (the sine of
    its angle to the plane is below ``parallel_tol``), as ``pointing_away`` when the plane
    lies behind its origin (t <= 0), as ``degenerate`` when origin and through coincide and
    as ``non_finite`` when an input is NaN or inf. Far but forward hits of nearly parallel
    rays are returned: the workspace polygon test is what rejects them.
    """
    o, p = _rays(origin, through)
    n = plane.normal
    u = p - o
    finite = np.all(np.isfinite(o), axis=1) & np.all(np.isfinite(p), axis=1)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        length = np.linalg.norm(u, axis=1)
        denom = u @ n
        t = -(o @ n + plane.d) / denom
        parallel = np.abs(denom) <= parallel_tol * float(np.linalg.norm(n)) * length
        parallel |= ~np.isfinite(t)
    codes = np.full(o.shape[0], _CODE[RayStatus.OK], dtype=np.int_)
    codes[t <= 0.0] = _CODE[RayStatus.POINTING_AWAY]
    codes[parallel] = _CODE[RayStatus.PARALLEL]
    codes[length <= _DEGENERATE_LENGTH_M] = _CODE[RayStatus.DEGENERATE]
    codes[~finite] = _CODE[RayStatus.NON_FINITE]
    valid = codes == _CODE[RayStatus.OK]
    t = np.where(finite & ~parallel & (length > _DEGENERATE_LENGTH_M), t, np.nan)
    points = np.where(valid[:, None], o + t[:, None] * u, np.nan)
    return RayHits(points=points, t=t, valid=valid, reasons=_reasons(codes))


def reference_intersect(
    origin: ArrayLike,
    through: ArrayLike,
    plane: Plane,
    *,
    eps: float = 1e-8,
) -> RayHits:
    """The reference code's line-plane intersection, reproduced for a "reference mode".

    Only ``|n . u| > eps`` is checked (1e-8 in its ``WorkspacePlane``; its ROS 2 node used
    1e-6): there is no t > 0 test, so a ray pointing away from the table "hits" it behind
    the person, and ``eps`` is absolute, in the corners' units. Rays failing the test are
    ``parallel`` (the reference returned None); NaN inputs are ``non_finite``.
    """
    o, p = _rays(origin, through)
    n = plane.normal
    u = p - o
    finite = np.all(np.isfinite(o), axis=1) & np.all(np.isfinite(p), axis=1)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        denom = u @ n
        ok = np.abs(denom) > eps
        t = np.where(ok, -(o @ n + plane.d) / np.where(ok, denom, 1.0), np.nan)
    codes = np.where(ok, _CODE[RayStatus.OK], _CODE[RayStatus.PARALLEL])
    codes[~finite] = _CODE[RayStatus.NON_FINITE]
    valid = codes == _CODE[RayStatus.OK]
    points = np.where(valid[:, None], o + t[:, None] * u, np.nan)
    return RayHits(points=points, t=t, valid=valid, reasons=_reasons(codes))
