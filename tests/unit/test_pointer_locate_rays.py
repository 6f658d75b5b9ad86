"""deixis mode casts the `pointer.ray` model: each model's hit where its joints' line meets the
table, a missing joint is a miss that names it (no other ray stands in), and the workspace and
below-the-table checks hold for every model."""

from __future__ import annotations

import numpy as np
import pytest

from services.pointer.locate import HandHit, locate_hands
from services.pointer.rays import RAY_MODELS, sight_origin
from services.workspace.model import WorkspaceModel
from tests.helpers.pointer_scene import CORNERS, INTR, depth_with, paint_segment, person_at

# A right arm over the table z = 1.2 (camera frame), elbow bent 48 deg (past blend's full bend).
BENT = {
    "shoulder": np.array([0.05, -0.25, 0.6]),
    "elbow": np.array([0.0, -0.09, 0.76]),
    "wrist": np.array([0.1, -0.02, 0.9]),
    "index": np.array([0.12, -0.06, 0.95]),  # off the forearm line: every model hits apart
    "eye": np.array([0.0, -0.2, 0.5]),
}
LINE = {
    "shoulder_wrist": ("shoulder", "wrist"),
    "elbow_wrist": ("elbow", "wrist"),
    "shoulder_index": ("shoulder", "index"),
    "eye_index": ("eye", "index"),
    "shoulder_fingertip": ("shoulder", "fingertip"),
    "eye_fingertip": ("eye", "fingertip"),
    "sight_fingertip": ("sight", "fingertip"),
}
#: The other eye (BENT's "eye" is the right one): `sight_fingertip` starts toward their midpoint.
LEFT_EYE = np.array([-0.06, -0.2, 0.5])
# The fingertip the fingertip rays pass: the forearm carried on by a hand (0.108 / 0.146 of it).
# The depth image shows that finger (`locate` draws it), which `sight_fingertip` finds.
POINTS = dict(BENT, fingertip=BENT["wrist"] + 0.108 / 0.146 * (BENT["wrist"] - BENT["elbow"]))
POINTS["sight"] = sight_origin(BENT["shoulder"], (BENT["eye"] + LEFT_EYE) / 2)


def on_table(o: np.ndarray, t: np.ndarray, z: float = 1.2) -> np.ndarray:
    """Where the line from o through t meets the plane z (worked out here, not by the code)."""
    hit: np.ndarray = o + (z - o[2]) / (t[2] - o[2]) * (t - o)
    return hit


def locate(
    joints: dict[str, np.ndarray],
    ray: str,
    depth: np.ndarray | None = None,
    ws: WorkspaceModel | None = None,
    max_below_m: float | None = None,
    measure_every_ray: bool = False,
) -> HandHit:
    named = {f"right_{j}": p for j, p in joints.items()}
    if "eye" in joints:
        named["left_eye"] = joints["eye"] + (LEFT_EYE - BENT["eye"])
    if depth is None:
        depth = depth_with(named)
        wrist, elbow = joints["wrist"], joints.get("elbow")
        if elbow is not None:
            hand = 0.108 / 0.146 * (wrist - elbow)  # drawn clear of the wrist's own patch
            paint_segment(depth, wrist + 0.15 * hand, wrist + hand)
    return locate_hands(
        person_at(named),
        ["right"],
        depth,
        0.001,
        INTR,
        ws or WorkspaceModel.from_corners("cam0", CORNERS),
        0.3,
        5,
        None,
        ray,
        max_below_m,
        measure_every_ray,
    )["right"]


@pytest.mark.parametrize("model", RAY_MODELS)
def test_each_ray_model_hits_where_its_line_meets_the_table(model: str) -> None:
    hit = locate(BENT, model)
    # blend past full bend follows the forearm alone: the elbow->wrist line.
    o, t = LINE["elbow_wrist" if model == "blend" else model]
    expected = on_table(POINTS[o], POINTS[t])
    assert hit.reason == "ok" and hit.ray == model and hit.point is not None
    assert np.linalg.norm(hit.point - expected) < 0.01
    # The sight origin lies a quarter of the way from the shoulder to the eyes: its line and
    # shoulder->fingertip's meet the table 1.5 cm apart here, closer than the others.
    near = {"shoulder_fingertip": "sight_fingertip", "sight_fingertip": "shoulder_fingertip"}
    others = [
        on_table(POINTS[a], POINTS[b])
        for m, (a, b) in LINE.items()
        if (a, b) != (o, t) and near.get(model) != m
    ]
    assert all(float(np.linalg.norm(hit.point - e)) > 0.03 for e in others)
    if model in near:
        twin = LINE[near[model]]
        assert np.linalg.norm(hit.point - on_table(POINTS[twin[0]], POINTS[twin[1]])) > 0.01


def test_blend_of_a_straight_arm_is_the_shoulder_wrist_line() -> None:
    straight = dict(BENT, elbow=(BENT["shoulder"] + BENT["wrist"]) / 2)
    hit = locate(straight, "blend")
    expected = on_table(BENT["shoulder"], BENT["wrist"])
    assert hit.reason == "ok" and hit.point is not None
    assert np.linalg.norm(hit.point - expected) < 0.01


def test_a_missing_joint_names_itself_and_no_other_ray_stands_in() -> None:
    coco = {j: BENT[j] for j in ("shoulder", "elbow", "wrist")}
    no_elbow = {j: BENT[j] for j in ("shoulder", "wrist")}
    for model in ("elbow_wrist", "blend"):
        hit = locate(no_elbow, model)
        assert hit.reason == "no_keypoint: elbow" and hit.point is None
        assert hit.shoulder is not None and hit.wrist is not None
    assert locate(coco, "eye_index").reason == "no_keypoint: eye and index"
    assert locate(coco, "shoulder_index").reason == "no_keypoint: index"
    assert locate(coco, "shoulder_wrist").reason == "ok"
    # The elbow is detected but the depth camera has a hole there.
    named = {f"right_{j}": p for j, p in coco.items()}
    depth = depth_with(named)
    u, v = (round(x) for x in (320 + 500 * BENT["elbow"][0] / 0.76, 240 - 500 * 0.09 / 0.76))
    depth[v - 6 : v + 7, u - 6 : u + 7] = 0
    assert locate(coco, "elbow_wrist", depth=depth).reason == "no_depth: elbow"
    assert locate(coco, "shoulder_wrist", depth=depth).reason == "ok"


def test_the_sight_ray_needs_both_eyes_and_a_finger_in_the_depth_image() -> None:
    assert locate(BENT, "sight_fingertip").reason == "ok"
    no_eyes = {j: BENT[j] for j in ("shoulder", "elbow", "wrist")}
    assert locate(no_eyes, "sight_fingertip").reason == "no_keypoint: eyes"
    named = {f"right_{j}": p for j, p in BENT.items()}
    named["left_eye"] = LEFT_EYE
    bare = depth_with(named)  # the joints' patches but no finger beyond the wrist
    hit = locate(BENT, "sight_fingertip", depth=bare)
    assert hit.reason.startswith("no_fingertip") and hit.point is None and hit.fingertip is None
    found = locate(BENT, "sight_fingertip")
    assert found.fingertip is not None and found.eyes is not None
    assert np.linalg.norm(found.fingertip - POINTS["fingertip"]) < 0.01


def test_the_eyes_and_fingertip_are_measured_for_other_rays_only_when_asked() -> None:
    # A ray that does not run through them skips the fingertip search (the hot path) ...
    plain = locate(BENT, "shoulder_wrist")
    assert plain.reason == "ok" and plain.fingertip is None and plain.eyes is None
    assert "fingertip" not in plain.observed and "eyes" not in plain.observed
    # ... unless every ray is to be scored on the same frames: then the same point, and both.
    every = locate(BENT, "shoulder_wrist", measure_every_ray=True)
    assert every.point is not None and plain.point is not None
    assert np.allclose(every.point, plain.point)
    assert every.fingertip is not None and every.eyes is not None
    assert np.linalg.norm(every.fingertip - POINTS["fingertip"]) < 0.01
    assert np.allclose(every.eyes, (BENT["eye"] + LEFT_EYE) / 2, atol=0.01)


@pytest.mark.parametrize("model", RAY_MODELS)
def test_workspace_and_below_table_checks_hold_for_every_model(model: str) -> None:
    # The same table plane, its workspace 0.9 m to the side: every line meets it outside.
    aside = WorkspaceModel.from_corners("cam0", CORNERS - np.array([0.9, 0.0, 0.0]))
    assert locate(BENT, model, ws=aside).reason == "outside workspace"
    # The hand under the table top: the arm passes through it, which is no pointing.
    under = {j: p + np.array([0.0, 0.0, 0.42]) for j, p in BENT.items()}
    under["shoulder"] = BENT["shoulder"] + np.array([0.0, 0.0, 0.42 - 0.3])
    under["eye"] = BENT["eye"] + np.array([0.0, 0.0, 0.3])
    hit = locate(under, model, max_below_m=0.05)
    if model == "sight_fingertip":  # the table hides a finger under it from the camera
        assert hit.reason.startswith("no_fingertip"), hit.reason
        return
    far = "index knuckle" if model.endswith("_index") else "wrist"
    assert hit.reason == f"{far} below table", hit.reason
    assert locate(under, model, max_below_m=1.0).reason != f"{far} below table"
