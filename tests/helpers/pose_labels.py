"""Arm keypoints in the test photos, labelled BY HAND (not by a model).

How they were made: each photo was viewed with a pixel grid drawn over it, enlarged 3-9x around the
shoulders, elbows and wrists (OpenCV crops into PNGs), and each joint's centre was read off the
grid: the shoulder joint under the shirt outline, the elbow at the bend inside the arm, the wrist
where hand meets forearm. Names are the person's own sides (a person facing the camera has the
left wrist on the image's right). Expect a few pixels of reading error, more at the elbows,
which are motion-blurred in the basketball frames.

Tolerances: 20 px for shoulders and wrists, 25 px for elbows. That is 5-7 % of the person's height
in these photos and well under the 65-80 px between the two shoulders, so a left/right swap or a
wrong letterbox undo fails.
"""

from __future__ import annotations

TOLERANCE_PX = {"shoulder": 20.0, "wrist": 20.0, "elbow": 25.0}

Labels = dict[str, tuple[float, float]]

#: messi5.jpg (548x342): the one player, arms spread, facing the camera.
MESSI: Labels = {
    "right_shoulder": (196, 128),
    "right_elbow": (140, 117),
    "right_wrist": (100, 104),
    "left_shoulder": (278, 124),
    "left_elbow": (308, 152),
    "left_wrist": (342, 163),
}

#: basketball1.png (640x480): the man on the left, holding the ball in front of his chest.
BASKETBALL1_LEFT: Labels = {
    "right_shoulder": (45, 162),
    "right_elbow": (78, 203),
    "right_wrist": (128, 165),
    "left_shoulder": (115, 158),
    "left_elbow": (135, 218),
    "left_wrist": (140, 170),
}

#: basketball2.png: the same man one frame later.
BASKETBALL2_LEFT: Labels = {
    "right_shoulder": (48, 160),
    "right_elbow": (78, 200),
    "right_wrist": (128, 168),
    "left_shoulder": (118, 160),
    "left_elbow": (145, 210),
    "left_wrist": (150, 165),
}

#: The second man in both basketball frames, cut off at the right edge: his box, by hand.
BASKETBALL_RIGHT_BOX = (430, 20, 640, 480)

#: vtest_frame600.png (768x576): the six pedestrians' boxes (x0, y0, x1, y1), by hand.
VTEST_BOXES = [
    (285, 432, 330, 576),  # woman, bottom centre
    (455, 302, 505, 418),  # red jacket, by the tripod
    (642, 305, 670, 412),  # man in black, right
    (670, 208, 705, 296),  # further up, right
    (568, 200, 597, 288),  # further up, centre right
    (188, 145, 214, 214),  # far left by the cones, about 70 px tall
]


def tolerance(name: str) -> float:
    return TOLERANCE_PX[name.split("_", 1)[1]]
