"""The reference system's localisation, reproduced for side-by-side runs ("reference" mode).

What the published tool does per hand and frame (../shared/REFERENCE.md): both keypoints at or
above its confidence threshold, each deprojected at its integer pixel with that one raw depth
value (a zero reading deprojects to the camera origin, as there), the line through them cut
with the plane of corners 1-3 without a t > 0 check, and the hit kept only strictly inside
the camera-frame min/max box of the four corners. Smoothing (moving average of 5) is applied
by the caller, as for deixis's own mode.

Deliberate differences, so the comparison measures the algorithm and not the crashes: a
keypoint that is missing or off the image is a miss (the reference indexed ``depth[-1, -1]``
or raised), and the operator is the one deixis chose, so both modes see the same keypoints.
Pure: keypoints, the frame's own depth and intrinsics, and the workspace corners in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from schemas.pose import Person2D
from services.geometry import (
    GeometryError,
    Intrinsics,
    Plane,
    RayStatus,
    deproject,
    reference_box_contains,
    reference_intersect,
    reference_plane,
)
from services.pointer.locate import HandHit

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ReferenceWorkspace:
    """The reference's view of the table: the 4 corners (reference order) and their plane."""

    corners: FloatArray  # (4, 3) camera frame
    plane: Plane

    @classmethod
    def from_corners(cls, corners: NDArray[np.float64]) -> ReferenceWorkspace:
        c = np.asarray(corners, dtype=np.float64)
        if c.shape != (4, 3):
            raise GeometryError(
                f"reference mode needs exactly 4 workspace corners, got {c.shape[0]}"
            )
        return cls(c, reference_plane(c))


def raw_pixel_point(
    intr: Intrinsics, depth: NDArray[np.uint16], depth_scale: float, u: float, v: float
) -> FloatArray | None:
    """The reference's deprojection: the keypoint's integer pixel and its one raw depth value.

    Keypoints reached the reference as integer pixels (truncated); a zero depth value is not
    checked and deprojects to the camera origin. None only when the pixel is off the image.
    """
    if not (np.isfinite(u) and np.isfinite(v)) or u < 0 or v < 0:
        return None
    col, row = int(u), int(v)
    if col >= depth.shape[1] or row >= depth.shape[0]:
        return None
    z = float(depth[row, col]) * depth_scale
    point: FloatArray = deproject(intr, (float(col), float(row)), z)[0]
    return point


def locate_hands_reference(
    person: Person2D,
    hands: list[str],
    depth: NDArray[np.uint16],
    depth_scale: float,
    intr: Intrinsics,
    workspace: ReferenceWorkspace,
    min_score: float,
) -> dict[str, HandHit]:
    """Shoulder->wrist line of each hand against the reference plane, inside the reference box."""
    out: dict[str, HandHit] = {}
    for hand in hands:
        joints: dict[str, FloatArray | None] = {}
        missing = []
        for joint in ("shoulder", "wrist"):
            kp = person.keypoints.get(f"{hand}_{joint}")
            point = None
            if kp is not None and kp.score >= min_score:
                point = raw_pixel_point(intr, depth, depth_scale, kp.u, kp.v)
            joints[joint] = point
            if point is None:
                missing.append(joint)
        shoulder, wrist = joints["shoulder"], joints["wrist"]
        if shoulder is None or wrist is None:
            out[hand] = HandHit(
                hand, f"no_keypoint: {' and '.join(missing)}", None, shoulder, wrist
            )
            continue
        hits = reference_intersect(shoulder, wrist, workspace.plane)
        status = hits.reasons[0]
        if status is not RayStatus.OK:
            out[hand] = HandHit(hand, f"ray {status.value}", None, shoulder, wrist)
            continue
        point = hits.points[0]
        if not bool(reference_box_contains(workspace.corners, point)[0]):
            out[hand] = HandHit(hand, "outside workspace box", None, shoulder, wrist)
            continue
        out[hand] = HandHit(hand, "ok", point, shoulder, wrist)
    return out
