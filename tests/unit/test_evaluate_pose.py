"""`evaluate pose` scoring on hand-made truths and detections: rates, medians, swaps, the
operator's person, phases, roles and keypoints the truth cannot score."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.evaluate.pose_scoring import (
    FrameTruth,
    PersonTruth,
    PoseScorer,
    match_operator,
    mirror,
    person_distance,
)
from schemas.pose import BBox, Keypoint2D, Person2D
from schemas.sim import SimTruth

#: A small upright person (pixels): shoulders 100 px apart, wrists below them.
TRUE = {
    "nose": (300.0, 100.0),
    "left_shoulder": (350.0, 150.0),
    "right_shoulder": (250.0, 150.0),
    "left_wrist": (360.0, 300.0),
    "right_wrist": (240.0, 300.0),
}
LAYOUT = ("nose", "left_shoulder", "right_shoulder", "left_wrist", "right_wrist")


def person(points: dict[str, tuple[float, float]], track: int | None = None) -> Person2D:
    us = [p[0] for p in points.values()] or [0.0]
    vs = [p[1] for p in points.values()] or [0.0]
    return Person2D(
        score=0.9,
        bbox=BBox(x0=min(us), y0=min(vs), x1=max(us), y1=max(vs)),
        keypoints={k: Keypoint2D(u=u, v=v, score=0.9) for k, (u, v) in points.items()},
        track_id=track,
    )


def truth(
    phase: str = "holding",
    hand: str | None = "right",
    visible: dict[str, bool] | None = None,
    others: tuple[PersonTruth, ...] = (),
    points: dict[str, tuple[float, float]] = TRUE,
) -> FrameTruth:
    vis = {k: True for k in points} | (visible or {})
    return FrameTruth(PersonTruth(points, vis), phase, hand, others)  # type: ignore[arg-type]


def shifted(
    dx: float, dy: float = 0.0, names: tuple[str, ...] = LAYOUT
) -> dict[str, tuple[float, float]]:
    return {k: (TRUE[k][0] + dx, TRUE[k][1] + dy) for k in names}


def test_mirror() -> None:
    assert mirror("left_wrist") == "right_wrist"
    assert mirror("right_eye_inner") == "left_eye_inner"
    assert mirror("nose") is None


def test_rates_medians_and_p95() -> None:
    scorer = PoseScorer(LAYOUT)
    offsets = [1.0, 2.0, 3.0, 4.0, 10.0]
    for dx in offsets:
        scorer.add(truth(), [person(shifted(dx))])
    # Two frames where the right wrist is not found.
    for _ in range(2):
        scorer.add(truth(), [person(shifted(1.0, names=LAYOUT[:4]))])
    s = scorer.summary()
    assert s["frames"] == 7 and s["operator_found"] == 1.0
    nose = s["keypoints"]["nose"]
    errors = [*offsets, 1.0, 1.0]
    assert nose["detected"] == 1.0 and nose["frames"] == 7
    assert nose["median_px"] == pytest.approx(float(np.median(errors)))
    assert nose["p95_px"] == pytest.approx(float(np.percentile(errors, 95)), abs=0.01)
    rw = s["keypoints"]["right_wrist"]
    assert rw["detected"] == pytest.approx(5 / 7, abs=1e-4)
    assert rw["median_px"] == pytest.approx(3.0)
    assert s["swaps"] == 0.0 and rw["swaps"] == 0.0
    assert s["not_scored"] == {}


def test_a_mirrored_person_is_the_operator_and_counts_as_swapped() -> None:
    flipped = {mirror(k) or k: uv for k, uv in TRUE.items()}
    scorer = PoseScorer(LAYOUT)
    assert scorer.add(truth(), [person(flipped)]) == 0
    scorer.add(truth(), [person(shifted(0.5))])
    s = scorer.summary()
    ls = s["keypoints"]["left_shoulder"]
    assert ls["swaps"] == 0.5 and ls["detected"] == 1.0
    # Errors: 100 px (the shoulder width) when swapped, 0.5 px when not.
    assert ls["median_px"] == pytest.approx((100.0 + 0.5) / 2)
    assert s["keypoints"]["nose"]["swaps"] is None  # no side
    assert s["swaps"] == pytest.approx(4 / 8)


def test_the_bystander_is_never_the_operator() -> None:
    by_points = {k: (u + 200.0, v - 10.0) for k, (u, v) in TRUE.items()}
    bystander = PersonTruth(by_points, {k: True for k in by_points})
    t = truth(others=(bystander,))
    near_bystander = person({k: (u + 1, v) for k, (u, v) in by_points.items()})
    operator = person(shifted(2.0))
    assert match_operator(t, [{}, dict_of(near_bystander), dict_of(operator)]) == 2
    assert match_operator(t, [dict_of(near_bystander)]) is None
    far = person({k: (u + 400.0, v + 100.0) for k, (u, v) in TRUE.items()})
    assert match_operator(truth(), [dict_of(far)]) is None
    scorer = PoseScorer(LAYOUT)
    scorer.add(t, [near_bystander])
    s = scorer.summary()
    assert s["operator_found"] == 0.0 and s["keypoints"]["nose"]["detected"] == 0.0


def dict_of(p: Person2D) -> dict[str, tuple[float, float]]:
    return {k: (v.u, v.v) for k, v in p.keypoints.items()}


def test_person_distance_ignores_names() -> None:
    op = PersonTruth(TRUE, {k: True for k in TRUE})
    flipped = {mirror(k) or k: uv for k, uv in TRUE.items()}
    assert person_distance(flipped, op) == 0.0
    assert person_distance({}, op) == math.inf


def test_hidden_keypoints_and_phases() -> None:
    scorer = PoseScorer(LAYOUT)
    hidden = {"left_wrist": False}
    scorer.add(truth("rest", None, hidden), [person(shifted(1.0))])
    scorer.add(truth("rest", None, hidden), [person(shifted(1.0, names=LAYOUT[:3]))])
    scorer.add(truth("raising"), [person(shifted(2.0))])
    s = scorer.summary()
    lw = s["keypoints"]["left_wrist"]
    assert lw["frames"] == 1 and lw["hidden_frames"] == 2 and lw["hidden_detected"] == 0.5
    assert set(s["phases"]) == {"rest", "raising"}
    rest = s["phases"]["rest"]
    assert rest["frames"] == 2 and rest["keypoints"]["left_wrist"]["frames"] == 0
    assert rest["keypoints"]["left_wrist"]["detected"] is None
    assert rest["keypoints"]["right_wrist"]["detected"] == 0.5
    assert s["phases"]["raising"]["keypoints"]["nose"]["median_px"] == pytest.approx(2.0)
    assert rest["roles"] == {}  # no hand points at rest


def test_roles_follow_the_pointing_hand() -> None:
    scorer = PoseScorer(LAYOUT)
    # The right hand points; its wrist is found, the left one is not.
    scorer.add(truth("holding", "right"), [person(shifted(3.0, names=LAYOUT[:3] + LAYOUT[4:]))])
    scorer.add(truth("holding", "left"), [person(shifted(3.0, names=LAYOUT[:3] + LAYOUT[4:]))])
    roles = scorer.summary()["roles"]
    assert roles["pointing"]["wrist"]["detected"] == 0.5
    assert roles["other"]["wrist"]["detected"] == 0.5
    assert roles["pointing"]["shoulder"]["median_px"] == pytest.approx(3.0)
    assert set(roles["pointing"]) == {"shoulder", "wrist"}


def test_layout_points_the_truth_lacks_are_not_scored() -> None:
    scorer = PoseScorer((*LAYOUT, "left_heel"))
    scorer.add(truth(), [person({**shifted(1.0), "left_heel": (300.0, 460.0)})])
    scorer.add(truth(), [person(shifted(1.0))])
    s = scorer.summary()
    assert "left_heel" not in s["keypoints"]
    assert s["not_scored"] == {"left_heel": {"present": 0.5}}
    assert s["phases"]["holding"]["not_scored"] == {"left_heel": {"present": 0.5}}


def test_track_switches() -> None:
    scorer = PoseScorer(LAYOUT)
    for track in (1, 1, None, 1, 4, 4):
        people = [] if track is None else [person(shifted(1.0), track)]
        scorer.add(truth(), people)
    assert scorer.summary()["track_switches"] == 1


def test_from_the_wire_truth_fingertips_score() -> None:
    msg = SimTruth(
        camera_id="cam0",
        frame_seq=3,
        stamp=0.0,
        joints={},
        keypoints={"right_wrist": Keypoint2D(u=240.0, v=300.0, score=1.0)},
        fingertips={"right_index": Keypoint2D(u=235.0, v=330.0, score=1.0)},
        visible={"right_wrist": True, "right_index": False},
        phase="holding",
        hand="right",
    )
    t = FrameTruth.of(msg)
    assert t.operator.keypoints["right_index"] == (235.0, 330.0)
    assert t.operator.visible["right_index"] is False
    scorer = PoseScorer(("right_wrist", "right_index"))
    scorer.add(t, [person({"right_wrist": (241.0, 300.0), "right_index": (236.0, 330.0)})])
    s = scorer.summary()
    assert s["keypoints"]["right_index"]["hidden_detected"] == 1.0
    assert s["roles"]["pointing"]["index"]["hidden_frames"] == 1
