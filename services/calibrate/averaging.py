"""Many poses of one marker -> one, with median-based outlier rejection.

The reference averaged 20 aruco_ros poses per marker, so one bad detection (a flipped IPPE
solution, a hand over a corner) dragged the mean. Here a sample is dropped when its distance
from the per-axis median is beyond ``k`` robust sigmas (1.4826 x the median distance, with a
floor so that a nearly noise-free set is not thinned for nothing); the mean of the rest is
the estimate. Orientations get the same test on their angle from a median orientation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.calibrate.markers import MarkerObservation, Method
from services.geometry import matrix_to_quat, quat_to_matrix

F64 = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

POSITION_FLOOR_M = 0.001
ANGLE_FLOOR_DEG = 0.5


@dataclass(frozen=True)
class MarkerEstimate:
    """A marker's averaged pose (camera frame) and how it was obtained."""

    marker_id: int
    position: F64
    rotation: F64
    method: Method
    samples: int
    used: int
    spread_m: float
    pnp_position: F64
    size_m: float | None

    @property
    def quaternion(self) -> F64:
        """(x, y, z, w), w >= 0."""
        return matrix_to_quat(self.rotation)

    @property
    def rejected(self) -> int:
        return self.samples - self.used


def robust_mean(
    points: F64, k: float = 3.0, floor: float = POSITION_FLOOR_M
) -> tuple[F64, BoolArray]:
    """Mean of the rows within ``k`` robust sigmas of the per-axis median, and that mask."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or len(pts) == 0:
        raise ValueError(f"need an (N, D) array with N >= 1, got shape {pts.shape}")
    median = np.median(pts, axis=0)
    dist = np.linalg.norm(pts - median, axis=1)
    limit = max(k * 1.4826 * float(np.median(dist)), floor)
    keep = dist <= limit
    mean: F64 = pts[keep].mean(axis=0)
    return mean, keep


def robust_rotation(
    rotations: Sequence[F64], k: float = 3.0, floor_deg: float = ANGLE_FLOOR_DEG
) -> tuple[F64, BoolArray]:
    """Average rotation (chordal mean of sign-aligned quaternions) of the inliers, and the mask."""
    quats = np.array([matrix_to_quat(r) for r in rotations])
    if len(quats) == 0:
        raise ValueError("need at least one rotation")
    quats[quats @ quats[0] < 0] *= -1.0  # q and -q are one rotation
    centre = np.median(quats, axis=0)
    centre /= np.linalg.norm(centre)
    angles = np.degrees(2.0 * np.arccos(np.clip(np.abs(quats @ centre), 0.0, 1.0)))
    limit = max(k * 1.4826 * float(np.median(angles)), floor_deg)
    keep = angles <= limit
    mean = quats[keep].mean(axis=0)
    return quat_to_matrix(mean / np.linalg.norm(mean)), keep


def _mean_rotation(a: F64, b: F64) -> F64:
    qa, qb = matrix_to_quat(a), matrix_to_quat(b)
    if qa @ qb < 0:
        qb = -qb
    q = qa + qb
    return quat_to_matrix(q / np.linalg.norm(q))


def combine(observations: Sequence[MarkerObservation], k: float = 3.0) -> MarkerEstimate:
    """One estimate from a marker's observations; depth-corrected ones win over PnP-only.

    Position: robust mean of the depth-corrected centres (else of the PnP ones). Orientation:
    the mean of the robust depth-based and PnP orientations of the samples kept.
    """
    if not observations:
        raise ValueError("no observations to combine")
    depth = [o for o in observations if o.method == "depth"]
    use = depth or list(observations)
    positions = np.array([o.position for o in use])
    position, keep = robust_mean(positions, k)
    kept = [o for o, ok in zip(use, keep, strict=True) if ok]
    rotation, _ = robust_rotation([o.rotation for o in kept], k)
    if depth:
        # The depth plane's normal and IPPE's are each 1-5 degrees off on a small far marker,
        # in different ways; their mean is better than either (measured on the simulated cell).
        pnp_rotation, _ = robust_rotation([o.pnp_rotation for o in kept], k)
        rotation = _mean_rotation(rotation, pnp_rotation)
    spread = float(np.sqrt(np.mean(np.sum((positions[keep] - position) ** 2, axis=1))))
    pnp, _ = robust_mean(np.array([o.pnp_position for o in kept]), k)
    sizes = [o.size_m for o in kept if o.size_m is not None]
    return MarkerEstimate(
        marker_id=observations[0].marker_id,
        position=position,
        rotation=rotation,
        method="depth" if depth else "pnp",
        samples=len(observations),
        used=len(kept),
        spread_m=spread,
        pnp_position=pnp,
        size_m=float(np.median(sizes)) if sizes else None,
    )
