"""Where to look for a person next: MediaPipe's region of interest, from hips and shoulders.

MediaPipe's BlazePose crops each person as a square centred on the mid-hip, turned so that the
hip -> shoulder line points up, with a side of 2 x the radius of a circle around the whole body,
times 1.25. Its landmark model predicts two alignment points for that (the mid-hip, and a point
one body radius away); on the test photos those sit at the mid-hip and at 1.6-2.0 (median 1.7)
torso lengths above it, so the radius here is `RADIUS_PER_TORSO` x the hip-shoulder distance.

At a table the hips are often hidden: then the shoulders alone give the rotation (up is across
the shoulder line, towards the face) and the hip is put one torso length below them, the torso
known from an earlier frame of the same person or estimated from the shoulder width.

The region also grows to hold every point seen in the last frame, so an outstretched pointing arm
stays inside the crop. Pure: named points in, a crop out; the backend owns the state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.pose.topdown import RotatedCrop

#: Body radius around the mid-hip, in hip-shoulder distances (MediaPipe's alignment points on
#: tests/data photos: 1.62-2.02, median 1.7).
RADIUS_PER_TORSO = 1.7
#: Hip-shoulder distance per shoulder width when the hips are hidden and no torso is known yet.
TORSO_PER_SHOULDER_WIDTH = 1.4
#: The body's circle holds every point of the last frame (MediaPipe's circle circumscribes the
#: whole person); the crop's `scale` (1.25) is the room to spare.
EXTENT_MARGIN = 1.0
#: Smallest torso (pixels) taken as a body; below it the points are degenerate.
MIN_TORSO_PX = 4.0
FACE = (
    "nose",
    "left_eye",
    "right_eye",
    "left_ear",
    "right_ear",
    "left_eye_inner",
    "right_eye_inner",
    "mouth_left",
    "mouth_right",
)

Points = Mapping[str, tuple[float, float]]


@dataclass(frozen=True, slots=True)
class Region:
    """A region for the next frame and what it was made from: `torso` (pixels, 0 when unknown)
    carries over to frames where the hips are hidden; `source` says which rule made it."""

    crop: RotatedCrop
    torso: float
    source: str  # "hips", "shoulders" or "box"


def _mid(points: Points, a: str, b: str) -> NDArray[np.float64] | None:
    if a in points and b in points:
        mid: NDArray[np.float64] = (np.asarray(points[a], np.float64) + points[b]) / 2
        return mid
    return None


def _angle(up: NDArray[np.float64]) -> float:
    """Clockwise angle of `up` from image up (image y grows downwards)."""
    return math.atan2(float(up[0]), float(-up[1]))


def region_from_points(
    points: Points,
    size: int,
    scale: float,
    prior_torso: float = 0.0,
    prior_angle: float | None = None,
) -> Region | None:
    """The next region from one person's named points (image pixels), or None without both
    shoulders. Hips and shoulders both: centre, rotation and torso from them. Shoulders only:
    rotation across the shoulder line (towards the face, else the prior angle, else image up)
    and the torso from `prior_torso` or the shoulder width."""
    shoulders = _mid(points, "left_shoulder", "right_shoulder")
    if shoulders is None:
        return None
    hips = _mid(points, "left_hip", "right_hip")
    if hips is not None and float(np.linalg.norm(shoulders - hips)) >= MIN_TORSO_PX:
        up = shoulders - hips
        torso = float(np.linalg.norm(up))
        up = up / torso
        centre, source = hips, "hips"
    else:
        across = np.asarray(points["left_shoulder"], dtype=np.float64) - points["right_shoulder"]
        width = float(np.linalg.norm(across))
        if width < MIN_TORSO_PX / TORSO_PER_SHOULDER_WIDTH:
            return None
        up = np.array([across[1], -across[0]]) / width  # up for a person facing the camera
        face = [np.asarray(points[n], dtype=np.float64) for n in FACE if n in points]
        if face:
            toward = np.mean(face, axis=0) - shoulders
        elif prior_angle is not None:
            toward = np.array([math.sin(prior_angle), -math.cos(prior_angle)])
        else:
            toward = np.array([0.0, -1.0])
        if float(up @ toward) < 0:  # seen from behind: left and right trade places
            up = -up
        torso = prior_torso if prior_torso > 0 else TORSO_PER_SHOULDER_WIDTH * width
        centre, source = shoulders - up * torso, "shoulders"
    radius = RADIUS_PER_TORSO * torso
    if points:
        seen = np.asarray(list(points.values()), dtype=np.float64)
        radius = max(radius, EXTENT_MARGIN * float(np.linalg.norm(seen - centre, axis=1).max()))
    crop = RotatedCrop(float(centre[0]), float(centre[1]), 2 * radius * scale, _angle(up), size)
    return Region(crop, torso if source == "hips" else prior_torso, source)


def region_from_box(x0: float, y0: float, x1: float, y1: float, size: int, scale: float) -> Region:
    """An upright square on a detector's box, `scale` x its long side: a new person's region."""
    side = max(x1 - x0, y1 - y0, 1.0) * scale
    return Region(RotatedCrop((x0 + x1) / 2, (y0 + y1) / 2, side, 0.0, size), 0.0, "box")
