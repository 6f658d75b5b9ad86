"""Where to look for a person next: MediaPipe's region of interest, from the hips and shoulders.

MediaPipe's BlazePose crops each person as a square centred on the mid-hip, turned so the body
stands upright, with a side of 2 x the radius of a circle around the whole body, times 1.25. Its
landmark model predicts the two alignment points for that next to the 33 landmarks: point 33 on
the mid-hip and point 34 one body radius away along the hip -> shoulder direction (on the test
photos at the mid-hip and 1.6-2.0 torso lengths above it). `region_from_alignment` is that rule.

Followed that way, the region is stable: on 150 frames of the simulated operator (the faceless
render, legs behind the table), 3 re-detections, 3 frames with left and right swapped and 5-9 px
shoulder error, against 13 re-detections, 21 swaps and 20-24 px for a region sized from the
hip-shoulder distance alone, and 51 swaps for MoveNet's box every frame: the hip estimate moves
with the crop, so a size taken from it feeds back, while the model's own radius does not.

When the hips are hidden (not visible, say behind a table edge), `region_from_shoulders` turns
the region across the shoulder line (up towards the face) and puts the hip one torso length below
the shoulders, the torso known from an earlier frame of the same person or estimated from the
shoulder width; the region then also grows to hold every point seen. Pure: points in, a crop out.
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
#: Smallest torso or body radius (pixels) taken as a body; below it the points are degenerate.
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
Vec = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Region:
    """A region for the next frame and what it was made from: `torso` (hip-shoulder pixels, 0
    when never measured) carries over to frames where the hips are hidden; `source` says which
    rule made it."""

    crop: RotatedCrop
    torso: float
    source: str  # "hips", "shoulders" or "box"


def mid(points: Points, a: str, b: str) -> Vec | None:
    """The midpoint of two named points, None unless both are there."""
    if a in points and b in points:
        out: Vec = (np.asarray(points[a], np.float64) + points[b]) / 2
        return out
    return None


def _angle(up: Vec) -> float:
    """Clockwise angle of `up` from image up (image y grows downwards)."""
    return math.atan2(float(up[0]), float(-up[1]))


def region_from_alignment(
    hip: Vec, body: Vec, size: int, scale: float, torso: float = 0.0
) -> Region | None:
    """MediaPipe's rule: centred on the mid-hip `hip`, upright along hip -> `body` (the point
    one body radius away), side 2 x radius x `scale`. None when the radius is degenerate."""
    up = np.asarray(body, np.float64) - hip
    radius = float(np.linalg.norm(up))
    if radius < MIN_TORSO_PX:
        return None
    crop = RotatedCrop(float(hip[0]), float(hip[1]), 2 * radius * scale, _angle(up), size)
    return Region(crop, torso, "hips")


def region_from_shoulders(
    points: Points,
    size: int,
    scale: float,
    prior_torso: float = 0.0,
    prior_angle: float | None = None,
) -> Region | None:
    """Hips hidden: up is across the shoulder line, towards the face (else the prior angle, else
    image up); the hip one torso (`prior_torso`, else from the shoulder width) below the
    shoulders; the radius RADIUS_PER_TORSO torsos, or more to hold every point. None without
    both shoulders."""
    shoulders = mid(points, "left_shoulder", "right_shoulder")
    if shoulders is None:
        return None
    across = np.asarray(points["left_shoulder"], np.float64) - points["right_shoulder"]
    width = float(np.linalg.norm(across))
    if width < MIN_TORSO_PX / TORSO_PER_SHOULDER_WIDTH:
        return None
    up = np.array([across[1], -across[0]]) / width  # up for a person facing the camera
    face = [np.asarray(points[n], np.float64) for n in FACE if n in points]
    if face:
        toward = np.mean(face, axis=0) - shoulders
    elif prior_angle is not None:
        toward = np.array([math.sin(prior_angle), -math.cos(prior_angle)])
    else:
        toward = np.array([0.0, -1.0])
    if float(up @ toward) < 0:  # seen from behind: left and right trade places
        up = -up
    torso = prior_torso if prior_torso > 0 else TORSO_PER_SHOULDER_WIDTH * width
    hip = shoulders - up * torso
    seen = np.asarray(list(points.values()), np.float64)
    radius = max(RADIUS_PER_TORSO * torso, float(np.linalg.norm(seen - hip, axis=1).max()))
    crop = RotatedCrop(float(hip[0]), float(hip[1]), 2 * radius * scale, _angle(up), size)
    return Region(crop, prior_torso, "shoulders")


def region_from_box(x0: float, y0: float, x1: float, y1: float, size: int, scale: float) -> Region:
    """An upright square on a detector's box, `scale` x its long side: a new person's region."""
    side = max(x1 - x0, y1 - y0, 1.0) * scale
    return Region(RotatedCrop((x0 + x1) / 2, (y0 + y1) / 2, side, 0.0, size), 0.0, "box")
