"""MediaPipe-style regions: rotated square crops, and where the next one goes from the alignment
points (hips) or the shoulders alone, with hand-worked numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.pose.regions import (
    RADIUS_PER_TORSO,
    TORSO_PER_SHOULDER_WIDTH,
    region_from_alignment,
    region_from_box,
    region_from_shoulders,
)
from services.pose.topdown import RotatedCrop

#: Facing the camera: the left shoulder on the image's right.
SHOULDERS = {"left_shoulder": (345.0, 200.0), "right_shoulder": (295.0, 200.0)}


def test_rotated_crop_maps_back_what_it_warps() -> None:
    crop = RotatedCrop(cx=300.0, cy=200.0, side=128.0, angle=math.radians(30), size=256)
    pts = np.array([[300.0, 200.0], [250.0, 180.0], [340.0, 260.0]])
    m = crop.matrix()
    index = (m @ np.c_[pts, np.ones(3)].T).T  # input pixel indices
    u, v = crop.to_original(index[:, 0] + 0.5, index[:, 1] + 0.5)  # continuous coordinates
    assert np.c_[u, v] == pytest.approx(pts)
    # The centre lands in the middle of the input; the scale is size / side = 2.
    u, v = crop.to_original(np.array([128.0, 138.0]), np.array([128.0, 128.0]))
    assert (u[0], v[0]) == pytest.approx((300.0, 200.0))
    assert math.dist((u[1], v[1]), (u[0], v[0])) == pytest.approx(5.0)
    corners = crop.corners()
    sides = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
    assert sides == pytest.approx([128.0] * 4)


def test_rotated_crop_stands_a_lying_person_upright() -> None:
    # Head to the image's right: up is +x, angle pi/2. A dot at the head must appear straight
    # above the crop's centre, and a dot below the centre (turned a quarter) on its right.
    crop = RotatedCrop(cx=200.0, cy=150.0, side=200.0, angle=math.pi / 2, size=100)
    img = np.zeros((300, 400, 3), np.uint8)
    img[148:153, 258:263, 0] = 255  # head, 60 px right of the centre
    img[188:193, 198:203, 1] = 255  # 40 px below the centre
    out = crop.warp(img)
    y, x = np.unravel_index(np.argmax(out[:, :, 0]), out.shape[:2])
    assert (x, y) == pytest.approx((50 - 0.5, 50 - 30 - 0.5), abs=1.0)
    y, x = np.unravel_index(np.argmax(out[:, :, 1]), out.shape[:2])
    assert (x, y) == pytest.approx((50 + 20 - 0.5, 50 - 0.5), abs=1.0)


def test_alignment_points_give_centre_rotation_and_scale() -> None:
    # MediaPipe's rule: the mid-hip, and a point one body radius (200 px) straight up.
    r = region_from_alignment(np.array([320.0, 300.0]), np.array([320.0, 100.0]), 256, 1.25, 95.0)
    assert r is not None and r.source == "hips" and r.torso == 95.0
    assert (r.crop.cx, r.crop.cy, r.crop.angle, r.crop.side) == pytest.approx(
        (320.0, 300.0, 0.0, 500.0)
    )
    # Leaning 45 degrees to the image's right: the crop turns with it.
    r = region_from_alignment(np.array([300.0, 300.0]), np.array([400.0, 200.0]), 256, 1.25)
    assert r is not None and r.crop.angle == pytest.approx(math.pi / 4)
    assert r.crop.side == pytest.approx(2 * math.hypot(100, 100) * 1.25)
    assert region_from_alignment(np.array([1.0, 1.0]), np.array([2.0, 2.0]), 256, 1.25) is None


def test_shoulders_alone_when_the_hips_are_hidden() -> None:
    torso = TORSO_PER_SHOULDER_WIDTH * 50.0
    r = region_from_shoulders({**SHOULDERS, "nose": (320.0, 160.0)}, 256, 1.25)
    assert r is not None and r.source == "shoulders"
    assert (r.crop.cx, r.crop.cy, r.crop.angle) == pytest.approx((320.0, 200.0 + torso, 0.0))
    assert r.crop.side == pytest.approx(2 * RADIUS_PER_TORSO * torso * 1.25)
    assert r.torso == 0.0  # an estimate is not carried as a measured torso
    # Seen from behind, the sides trade places; up still points to the face (here the ears).
    behind = {"left_shoulder": (295.0, 200.0), "right_shoulder": (345.0, 200.0)}
    ears = {"left_ear": (305.0, 170.0), "right_ear": (335.0, 170.0)}
    r = region_from_shoulders({**behind, **ears}, 256, 1.25)
    assert r is not None and r.crop.angle == pytest.approx(0.0)
    # No face: the prior angle decides (here: the last region was upright), else image up.
    r = region_from_shoulders(behind, 256, 1.25, prior_angle=0.1)
    assert r is not None and r.crop.angle == pytest.approx(0.0)
    r = region_from_shoulders(behind, 256, 1.25)
    assert r is not None and r.crop.cy == pytest.approx(200.0 + torso)
    # A torso measured earlier (hips seen) places the hidden hip and scales the region.
    r = region_from_shoulders(SHOULDERS, 256, 1.25, prior_torso=90.0)
    assert r is not None and (r.crop.cy, r.torso) == pytest.approx((290.0, 90.0))
    assert r.crop.side == pytest.approx(2 * RADIUS_PER_TORSO * 90.0 * 1.25)


def test_shoulder_region_holds_an_outstretched_arm_and_needs_shoulders() -> None:
    arm = {**SHOULDERS, "right_wrist": (20.0, 200.0)}
    r = region_from_shoulders(arm, 256, 1.25, prior_torso=100.0)  # hip at (320, 300)
    assert r is not None
    assert r.crop.side == pytest.approx(2 * math.hypot(300.0, 100.0) * 1.25)
    assert region_from_shoulders({"left_shoulder": (300.0, 200.0)}, 256, 1.25) is None
    same = {"left_shoulder": (300.0, 200.0), "right_shoulder": (300.5, 200.0)}
    assert region_from_shoulders(same, 256, 1.25) is None


def test_a_new_person_starts_from_an_upright_square_on_the_box() -> None:
    r = region_from_box(100, 50, 200, 250, 256, 1.25)
    assert (r.crop.cx, r.crop.cy, r.crop.side, r.crop.angle) == (150, 150, 250, 0.0)
    assert r.source == "box" and r.torso == 0.0
