"""The tracker: stable ids while people move, cross and leave; ids are never reused."""

from __future__ import annotations

from schemas.pose import BBox, Keypoint2D, Person2D
from services.pose.tracker import Tracker, keypoint_distance
from settings.pose import TrackerSettings

ARMS = ("left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist")


def person(
    cx: float, cy: float = 240.0, w: float = 80.0, h: float = 240.0, kp_dx: float = 0.0
) -> Person2D:
    """A box centred at (cx, cy) with arm keypoints at fixed offsets (shifted by kp_dx)."""
    offsets = [(-25, -80), (25, -80), (-30, -40), (30, -40), (-30, 0), (30, 0)]
    kps = {
        name: Keypoint2D(u=cx + dx + kp_dx, v=cy + dy, score=0.9)
        for name, (dx, dy) in zip(ARMS, offsets, strict=True)
    }
    return Person2D(
        score=0.8,
        bbox=BBox(x0=cx - w / 2, y0=cy - h / 2, x1=cx + w / 2, y1=cy + h / 2),
        keypoints=kps,
    )


def ids(people: list[Person2D]) -> list[int | None]:
    return [p.track_id for p in people]


def test_ids_are_stable_while_people_move_and_ignore_detection_order() -> None:
    t = Tracker(TrackerSettings())
    first = ids(t.update([person(100), person(400)]))
    assert first == [1, 2]
    for step in range(1, 30):
        a, b = person(100 + 4 * step), person(400 - 3 * step)
        people = [b, a] if step % 2 else [a, b]  # backends do not keep an order
        got = dict(zip([id(p) for p in people], ids(t.update(people)), strict=True))
        assert got[id(a)] == 1 and got[id(b)] == 2


def test_a_bystander_passing_behind_keeps_apart_by_keypoints() -> None:
    # The operator stands still at x=300; a bystander walks through from x=200 to x=400, boxes
    # overlapping for several frames. Keypoints keep the two apart.
    t = Tracker(TrackerSettings())
    op_id, by_id = ids(t.update([person(300), person(200, w=70, h=220)]))
    for x in range(210, 410, 10):
        people = [person(x, w=70, h=220), person(300)]
        by, op = ids(t.update(people))
        assert (op, by) == (op_id, by_id), f"swap at bystander x={x}"


def test_tracks_expire_after_max_misses_and_ids_are_not_reused() -> None:
    t = Tracker(TrackerSettings(max_misses=3))
    assert ids(t.update([person(100)])) == [1]
    for _ in range(3):
        assert t.update([]) == []
    assert ids(t.update([person(102)])) == [1]  # 3 misses: still alive
    for _ in range(4):
        t.update([])
    assert t.tracks == []
    assert ids(t.update([person(102)])) == [2]  # gone: a new id, never 1 again


def test_a_far_jump_starts_a_new_track() -> None:
    t = Tracker(TrackerSettings())
    t.update([person(100)])
    assert ids(t.update([person(500)])) == [2]


def test_boxes_alone_match_when_keypoints_are_missing() -> None:
    t = Tracker(TrackerSettings())
    bare = person(100).model_copy(update={"keypoints": {}})
    t.update([bare])
    assert ids(t.update([person(105).model_copy(update={"keypoints": {}})])) == [1]
    assert ids(t.update([person(300).model_copy(update={"keypoints": {}})])) == [2]


def test_keypoint_distance_needs_common_points() -> None:
    import numpy as np

    a = np.array([[0.0, 0.0], [10.0, 0.0], [np.nan, np.nan]])
    b = np.array([[3.0, 4.0], [10.0, 5.0], [1.0, 1.0]])
    assert keypoint_distance(a, b, scale=10.0) == (5.0 + 5.0) / 2 / 10.0
    assert keypoint_distance(a[:1], b[:1], scale=10.0) is None
