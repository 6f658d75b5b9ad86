"""Skeleton overlays for people: a quick visual check of what a backend found."""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from schemas.pose import Person2D

#: COCO-17 limbs, by keypoint name (BlazePose's layout shares these names), then BlazePose's
#: hands and feet; a limb is drawn when both its keypoints are there.
SKELETON: tuple[tuple[str, str], ...] = (
    ("left_ankle", "left_knee"), ("left_knee", "left_hip"), ("right_ankle", "right_knee"),
    ("right_knee", "right_hip"), ("left_hip", "right_hip"), ("left_shoulder", "left_hip"),
    ("right_shoulder", "right_hip"), ("left_shoulder", "right_shoulder"),
    ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
    ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"), ("nose", "left_eye"),
    ("nose", "right_eye"), ("left_eye", "left_ear"), ("right_eye", "right_ear"),
    ("left_wrist", "left_index"), ("left_wrist", "left_pinky"), ("left_index", "left_pinky"),
    ("left_wrist", "left_thumb"), ("right_wrist", "right_index"), ("right_wrist", "right_pinky"),
    ("right_index", "right_pinky"), ("right_wrist", "right_thumb"), ("left_ankle", "left_heel"),
    ("left_heel", "left_foot_index"), ("right_ankle", "right_heel"),
    ("right_heel", "right_foot_index"), ("mouth_left", "mouth_right"),
)  # fmt: skip

# RGB: the person's left in orange, right in blue, the middle in green.
LEFT, RIGHT, MIDDLE, BOX = (255, 140, 0), (0, 140, 255), (0, 200, 0), (255, 255, 0)


def _colour(a: str, b: str = "") -> tuple[int, int, int]:
    names = (a, b or a)
    if all(n.startswith("left") for n in names):
        return LEFT
    if all(n.startswith("right") for n in names):
        return RIGHT
    return MIDDLE


def draw_people(rgb: NDArray[np.uint8], people: list[Person2D]) -> NDArray[np.uint8]:
    """A copy of the RGB image with boxes, limbs and keypoints drawn; line widths scale with it."""
    out = np.ascontiguousarray(rgb.copy())
    thick = max(1, round(max(out.shape[:2]) / 300))
    for person in people:
        b = person.bbox
        cv2.rectangle(out, (round(b.x0), round(b.y0)), (round(b.x1), round(b.y1)), BOX, thick)
        label = f"{person.score:.2f}" + (f" #{person.track_id}" if person.track_id else "")
        cv2.putText(
            out,
            label,
            (round(b.x0) + 2, max(12, round(b.y0) - 4)),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.4 * thick,
            BOX,
            thick,
            cv2.LINE_AA,
        )
        kps = person.keypoints
        for a, c in SKELETON:
            if a in kps and c in kps:
                p, q = kps[a], kps[c]
                cv2.line(
                    out,
                    (round(p.u), round(p.v)),
                    (round(q.u), round(q.v)),
                    _colour(a, c),
                    thick + 1,
                    cv2.LINE_AA,
                )
        for name, kp in kps.items():
            cv2.circle(out, (round(kp.u), round(kp.v)), thick + 2, _colour(name), -1, cv2.LINE_AA)
    return out
