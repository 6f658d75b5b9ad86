"""Pointer building blocks: filters, workspace model, operator choice, one hand's hit."""

from __future__ import annotations

import numpy as np
import pytest

from services.geometry import GeometryError
from services.pointer.locate import locate_hands
from services.pointer.operator import OperatorSelector
from services.pointer.smoothing import MovingAverage, OneEuro, Passthrough
from services.workspace.model import WorkspaceModel
from tests.helpers.pointer_scene import CORNERS, INTR, depth_with, person_at

# A table 1.2 m below a camera looking straight down: the plane z = 1.2 in camera frame,
# corners in the reference order as the camera sees them (lower-left first).


def test_moving_average_needs_a_full_window_and_resets_after_misses() -> None:
    f = MovingAverage(window=5, max_misses=2)
    outs = [f.update(np.array([float(i), 0, 0]), i / 30) for i in range(5)]
    assert all(o is None for o in outs[:4])
    assert outs[4] is not None and np.allclose(outs[4], [2.0, 0, 0])
    assert f.update(None, 0.2) is not None  # one miss keeps the window
    assert f.update(None, 0.23) is not None
    assert f.update(None, 0.26) is None  # third miss > max_misses empties it
    assert f.update(np.array([1.0, 0, 0]), 0.3) is None  # refilling


def test_one_euro_follows_a_step_and_damps_jitter() -> None:
    rng = np.random.default_rng(0)
    f = OneEuro(min_cutoff_hz=1.0, beta=0.0)
    outs = [f.update(np.array([0.0, 0, 0]) + rng.normal(0, 0.01, 3), i / 30) for i in range(60)]
    jitter_in = 0.01
    jitter_out = np.std(np.stack([o for o in outs[30:] if o is not None])[:, 0])
    assert jitter_out < jitter_in / 2
    for i in range(60, 150):
        out = f.update(np.array([0.2, 0, 0]), i / 30)
    assert out is not None and abs(out[0] - 0.2) < 0.01
    assert Passthrough().update(None, 0.0) is None


def test_workspace_model_frame_polygon_and_containment() -> None:
    ws = WorkspaceModel.from_corners("cam0", CORNERS)
    assert ws.plane.residual_m < 1e-9
    assert ws.plane.d > 0  # normal toward the camera
    local = ws.to_workplane(CORNERS)
    assert np.allclose(local[:, 2], 0.0, atol=1e-9)
    assert np.allclose(local[1, :2], [0.0, 0.6]) and np.allclose(local[3, :2], [0.8, 0.0])
    inside = ws.contains(np.array([[0.0, 0.0, 1.2], [0.5, 0.0, 1.2], [0.0, 0.35, 1.2]]))
    assert inside.tolist() == [True, False, False]
    three = WorkspaceModel.from_corners("cam0", CORNERS[:3])
    assert three.contains(np.array([[0.39, 0.29, 1.2]]))[0]
    msg = ws.to_message(stamp=1.0)
    assert WorkspaceModel.from_message(msg).corners.tolist() == CORNERS.tolist()
    with pytest.raises(GeometryError):
        WorkspaceModel.from_corners("cam0", [[0, 0, 1], [0.1, 0, 1], [0.2, 0, 1]])  # collinear
    with pytest.raises(GeometryError):
        WorkspaceModel.from_corners("cam0", CORNERS[:2])


def test_locate_hits_the_table_where_the_ray_points() -> None:
    ws = WorkspaceModel.from_corners("cam0", CORNERS)
    shoulder = np.array([0.0, -0.2, 0.6])
    target = np.array([0.1, 0.1, 1.2])
    wrist = shoulder + 0.5 * (target - shoulder)
    pts = {"right_shoulder": shoulder, "right_wrist": wrist}
    hits = locate_hands(person_at(pts), ["right", "left"], depth_with(pts), 0.001, INTR, ws, 0.3, 5)
    assert hits["right"].reason == "ok"
    assert np.linalg.norm(hits["right"].point - target) < 0.01  # type: ignore[operator]
    assert hits["left"].reason.startswith("no_keypoint")


def test_locate_refuses_pointing_away_outside_low_score_and_no_depth() -> None:
    ws = WorkspaceModel.from_corners("cam0", CORNERS)
    shoulder = np.array([0.0, -0.2, 0.9])
    up = {"right_shoulder": shoulder, "right_wrist": shoulder + np.array([0.0, 0.0, -0.3])}
    hit = locate_hands(person_at(up), ["right"], depth_with(up), 0.001, INTR, ws, 0.3, 5)["right"]
    assert hit.reason == "ray pointing_away" and hit.point is None
    far = {"right_shoulder": shoulder, "right_wrist": shoulder + np.array([0.3, 0.0, 0.1])}
    hit = locate_hands(person_at(far), ["right"], depth_with(far), 0.001, INTR, ws, 0.3, 5)["right"]
    assert hit.reason == "outside workspace"
    pts = {"right_shoulder": shoulder, "right_wrist": shoulder + np.array([0.0, 0.1, 0.2])}
    hit = locate_hands(person_at(pts, 0.1), ["right"], depth_with(pts), 0.001, INTR, ws, 0.3, 5)
    assert hit["right"].reason.startswith("no_keypoint")
    empty = np.zeros((480, 640), np.uint16)
    hit = locate_hands(person_at(pts), ["right"], empty, 0.001, INTR, ws, 0.3, 5)["right"]
    assert hit.reason.startswith("no_depth")


def test_operator_selector_prefers_nearest_and_sticks_to_its_track() -> None:
    near = {
        "left_shoulder": np.array([-0.1, -0.2, 1.0]),
        "right_shoulder": np.array([0.1, -0.2, 1.0]),
    }
    far = {
        "left_shoulder": np.array([0.2, -0.2, 2.0]),
        "right_shoulder": np.array([0.4, -0.2, 2.0]),
    }
    depth = depth_with(
        {**{f"a{k}": v for k, v in near.items()}, **{f"b{k}": v for k, v in far.items()}}
    )
    a = person_at(near).model_copy(update={"track_id": 1})
    b = person_at(far).model_copy(update={"track_id": 2})
    sel = OperatorSelector("nearest")
    assert sel.choose([b, a], depth, 0.001, 0.3) is a
    assert sel.current_track == 1
    fixed = OperatorSelector("track", track_id=2)
    assert fixed.choose([a, b], depth, 0.001, 0.3) is b
    assert fixed.choose([a], depth, 0.001, 0.3) is None
    assert sel.choose([], depth, 0.001, 0.3) is None


def test_joint_depth_pushes_surface_points_back_to_the_joints() -> None:
    """Depth sees the near side of a limb: points pushed back along their rays find the joints."""
    ws = WorkspaceModel.from_corners("cam0", CORNERS)
    shoulder = np.array([0.0, -0.25, 0.55])
    target = np.array([0.15, 0.1, 1.2])
    wrist = shoulder + 0.45 * (target - shoulder)
    joints = {"right_shoulder": shoulder, "right_wrist": wrist}
    behind = {"shoulder": 0.04, "wrist": 0.025}

    def surface(p: np.ndarray, r: float) -> np.ndarray:
        return p - r * p / np.linalg.norm(p)  # same pixel, r closer to the camera

    seen = {
        "right_shoulder": surface(shoulder, behind["shoulder"]),
        "right_wrist": surface(wrist, behind["wrist"]),
    }
    depth, person = depth_with(seen), person_at(joints)
    plain = locate_hands(person, ["right"], depth, 0.001, INTR, ws, 0.3, 5)["right"]
    pushed = locate_hands(person, ["right"], depth, 0.001, INTR, ws, 0.3, 5, behind)["right"]
    assert plain.point is not None and pushed.point is not None
    miss_plain = np.linalg.norm(plain.point - target)
    miss_pushed = np.linalg.norm(pushed.point - target)
    assert miss_plain > 0.008  # the surface tilts the ray: a centimetre on the table here
    assert miss_pushed < miss_plain / 3
    assert pushed.shoulder is not None
    assert np.linalg.norm(pushed.shoulder - shoulder) < 0.003


def test_index_knuckle_and_eye_are_carried_beside_the_shoulder_wrist_ray() -> None:
    """A BlazePose person: the index landmark and the hand's eye deproject beside the ray, and
    the ray (and so the point) stays shoulder->wrist, as with a COCO-17 person."""
    ws = WorkspaceModel.from_corners("cam0", CORNERS)
    shoulder = np.array([0.0, -0.2, 0.6])
    target = np.array([0.1, 0.1, 1.2])
    wrist = shoulder + 0.5 * (target - shoulder)
    # A knuckle off the shoulder-wrist line: used by the ray, it would move the point.
    knuckle = wrist + np.array([0.05, 0.0, 0.08])
    eye = np.array([0.05, -0.15, 0.5])
    coco = {"right_shoulder": shoulder, "right_wrist": wrist}
    blaze = {
        **coco,
        "right_index": knuckle,
        "right_eye": eye,
        "left_eye": eye + np.array([0.06, 0.0, 0.0]),
    }
    depth = depth_with(blaze)
    hits = locate_hands(person_at(blaze), ["right", "left"], depth, 0.001, INTR, ws, 0.3, 5)
    plain = locate_hands(person_at(coco), ["right"], depth, 0.001, INTR, ws, 0.3, 5)["right"]
    right = hits["right"]
    assert right.reason == "ok" and right.point is not None and plain.point is not None
    assert np.allclose(right.point, plain.point)
    assert right.index_knuckle is not None
    assert np.linalg.norm(right.index_knuckle - knuckle) < 0.003
    assert right.eye is not None and np.linalg.norm(right.eye - eye) < 0.003
    assert plain.index_knuckle is None and plain.eye is None
    # The left hand has no shoulder or wrist, but its eye is still there as data.
    left = hits["left"]
    assert left.reason.startswith("no_keypoint") and left.index_knuckle is None
    assert (
        left.eye is not None
        and np.linalg.norm(left.eye - (eye + np.array([0.06, 0.0, 0.0]))) < 0.003
    )
