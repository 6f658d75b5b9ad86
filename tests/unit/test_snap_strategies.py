"""Each strategy decides from evidence alone: what it selects, and what it says is missing."""

from __future__ import annotations

from schemas.action import SelectionGoal
from schemas.interaction import Transcript
from services.snap.base import Evidence, Failed, PointSample, Selected, TargetObject, Waiting
from services.snap.gesture_pick import GesturePick
from services.snap.gesture_place import GesturePlace
from services.snap.registry import STRATEGIES, strategy_class
from services.snap.speech_location import SpeechLocation
from services.snap.speech_object import SpeechObject
from settings.snap import SnapSettings

NOW = 1000.0
# These cases are the reference's fixed window rule; the posterior is tested in test_snap_posterior.py.
S = SnapSettings(decision="window")
OBJECTS = [
    TargetObject("bolt_s1", "small bolt", "small_bolt", 0.31, 0.215),
    TargetObject("bolt_s2", "small bolt", "small_bolt", 0.49, 0.215),
    TargetObject("bolt_b1", "big bolt", "big_bolt", 0.26, 0.40),
    TargetObject("screwdriver", "screwdriver", "screwdriver", 0.56, 0.40),
]


def pointing(x: float, y: float, n: int = 15, jitter: float = 0.002) -> list[PointSample]:
    return [PointSample(NOW - (n - i) / 30, x + jitter * ((-1) ** i), y) for i in range(n)]


def ev(
    points: list[PointSample] | None = None,
    transcripts: list[str] = (),  # type: ignore[assignment]
    objects: list[TargetObject] = OBJECTS,
) -> Evidence:
    return Evidence(
        now=NOW,
        since=NOW - 5,
        points={"right": points} if points else {},
        objects=objects,
        transcripts=[
            Transcript(text=t, stamp=NOW - 1 + i * 0.1) for i, t in enumerate(transcripts)
        ],
    )


def test_gesture_pick_selects_the_nearest_object_to_the_stable_mean() -> None:
    d = GesturePick(SelectionGoal(), S).decide(ev(pointing(0.47, 0.23)))
    assert isinstance(d, Selected)
    r = d.result
    assert (r.kind, r.target_id, r.target_name, r.hand) == (
        "object",
        "bolt_s2",
        "small bolt",
        "right",
    )
    assert r.distance_m is not None and r.distance_m < 0.03
    assert r.gesture_point is not None and abs(r.gesture_point.x - 0.47) < 0.003
    assert r.candidates[0].id == "bolt_s2" and not r.ambiguous


def test_gesture_pick_says_what_is_missing() -> None:
    wobbly = [
        PointSample(NOW - (15 - i) / 30, 0.3 + (0.07 if i % 2 else 0.0), 0.2) for i in range(15)
    ]
    for points, expected in [
        (None, "no pointing seen yet"),
        (pointing(0.47, 0.23, n=9), "pointing: 9 of 15 samples"),
        (wobbly, "pointing not stable yet: spread 3.7 cm"),
    ]:
        d = GesturePick(SelectionGoal(), S.model_copy(update={"radius_m": 0.03})).decide(ev(points))
        assert isinstance(d, Waiting) and d.text == expected, d
    far = GesturePick(SelectionGoal(), S).decide(ev(pointing(0.75, 0.05)))
    assert isinstance(far, Waiting) and far.text.startswith("not pointing at an object: nearest")
    none = GesturePick(SelectionGoal(), S).decide(ev(pointing(0.47, 0.23), objects=[]))
    assert isinstance(none, Waiting) and none.text.startswith("no objects in view")


def test_gesture_pick_within_a_group_ignores_the_others() -> None:
    # Nearest overall is the big bolt, but the goal asks for a small bolt.
    d = GesturePick(SelectionGoal(group="small_bolt"), S).decide(ev(pointing(0.29, 0.32)))
    assert isinstance(d, Selected) and d.result.target_id == "bolt_s1"
    # A vocabulary category is a group too: nearest bolt, though the screwdriver is nearer.
    d = GesturePick(SelectionGoal(group="bolt"), S).decide(ev(pointing(0.52, 0.33)))
    assert isinstance(d, Selected) and d.result.target_id == "bolt_s2"
    d = GesturePick(SelectionGoal(group="spanner"), S).decide(ev(pointing(0.3, 0.2)))
    assert isinstance(d, Waiting) and "group spanner" in d.text


def test_two_equally_near_objects_are_ambiguous() -> None:
    mid = pointing(0.40, 0.215)
    d = GesturePick(SelectionGoal(), S).decide(ev(mid, objects=OBJECTS[:2]))
    assert isinstance(d, Waiting) and d.text.startswith("ambiguous: "), d
    assert "bolt_s1" in d.text and "bolt_s2" in d.text
    s = S.model_copy(update={"max_object_distance_m": 0.2})
    d = GesturePick(SelectionGoal(allow_ambiguous=True), s).decide(ev(mid, objects=OBJECTS[:2]))
    assert isinstance(d, Selected) and d.result.ambiguous and len(d.result.candidates) == 2


def test_gesture_place_takes_the_area_containing_the_mean_else_the_nearest_centre() -> None:
    d = GesturePlace(SelectionGoal(task="place"), S).decide(ev(pointing(0.15, 0.48)))
    assert isinstance(d, Selected) and (d.result.kind, d.result.target_id) == ("area", "left")
    assert d.result.distance_m == 0.0
    d = GesturePlace(SelectionGoal(task="place"), S).decide(ev(pointing(0.62, 0.30)))
    assert isinstance(d, Selected) and d.result.target_id == "right" and d.result.distance_m
    limited = S.model_copy(update={"max_area_distance_m": 0.05})
    d = GesturePlace(SelectionGoal(task="place"), limited).decide(ev(pointing(0.40, 0.30)))
    assert isinstance(d, Waiting) and d.text.startswith("not pointing at an area")
    d = GesturePlace(SelectionGoal(), S.model_copy(update={"areas": []})).decide(ev())
    assert isinstance(d, Failed)


def test_speech_object_one_instance_is_an_object_several_are_a_group() -> None:
    d = SpeechObject(SelectionGoal(), S).decide(ev(transcripts=["pick the big bolt"]))
    assert isinstance(d, Selected) and (d.result.kind, d.result.target_id) == ("object", "bolt_b1")
    d = SpeechObject(SelectionGoal(), S).decide(ev(transcripts=["Pick the small bolts!"]))
    assert isinstance(d, Selected) and d.result.kind == "group"
    assert (d.result.target_id, d.result.group_members) == ("small_bolt", ["bolt_s1", "bolt_s2"])
    d = SpeechObject(SelectionGoal(), S).decide(ev(transcripts=["a bolt"]))
    assert isinstance(d, Selected) and d.result.kind == "group" and d.result.target_id == "bolt"
    assert len(d.result.candidates) == 3


def test_speech_object_waits_for_a_name_it_knows() -> None:
    for texts, start in [
        ([], "no object named yet"),
        (["pick"], "no object named yet"),
        (["the bolt and the screwdriver"], "heard several objects"),
    ]:
        d = SpeechObject(SelectionGoal(), S).decide(ev(transcripts=texts))
        assert isinstance(d, Waiting) and d.text.startswith(start), d
    d = SpeechObject(SelectionGoal(), S).decide(
        ev(transcripts=["screwdriver"], objects=OBJECTS[:3])
    )
    assert isinstance(d, Waiting) and "none is in view" in d.text


def test_speech_uses_the_newest_naming_utterance_and_the_goal_text() -> None:
    d = SpeechObject(SelectionGoal(), S).decide(
        ev(transcripts=["the screwdriver", "no, the big bolt"])
    )
    assert isinstance(d, Selected) and d.result.target_id == "bolt_b1"
    d = SpeechObject(SelectionGoal(text="give me the screwdriver"), S).decide(ev())
    assert isinstance(d, Selected) and d.result.target_id == "screwdriver"


def test_speech_location() -> None:
    d = SpeechLocation(SelectionGoal(task="place"), S).decide(
        ev(transcripts=["put it on the left"])
    )
    assert isinstance(d, Selected) and (d.result.kind, d.result.target_id) == ("location", "left")
    assert d.result.position is not None and d.result.target_name == "the left side"
    d = SpeechLocation(SelectionGoal(task="place"), S).decide(ev(transcripts=["place it there"]))
    assert isinstance(d, Waiting) and d.text == "no location named yet"


def test_registry() -> None:
    assert set(STRATEGIES) >= {"gesture-pick", "gesture-place", "speech-object", "speech-location"}
    assert strategy_class("gesture-object") is GesturePick
