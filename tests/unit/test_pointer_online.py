"""The online correction: learning from confirmations, forgetting, bounds, resets, composition
with the file correction, and the pointer (and orchestrator) using it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from schemas.action import SelectionResult
from schemas.base import Point3
from schemas.pointer import PointedPoint, PointingConfirmation, PointingReset
from schemas.pose import People2D, Person2D
from services.orchestrator.confirm import Confirmer
from services.pointer.correction import HandCorrection, PointingCorrection
from services.pointer.online import (
    HandOnline,
    OnlineCorrection,
    OnlineParams,
    bound_linear,
    invert,
)
from services.pointer.service import Pointer
from services.workspace.model import WorkspaceModel
from settings import SettingsError
from tests.helpers.pointer_scene import (
    CORNERS,
    decoded_frame,
    depth_with,
    people_of,
    person_at,
    scene_settings,
)

RNG_SEED = 3
TABLE_LO, TABLE_HI = np.array([0.05, 0.05]), np.array([0.75, 0.55])


def _targets(n: int, seed: int = RNG_SEED) -> np.ndarray:
    return np.random.default_rng(seed).uniform(TABLE_LO, TABLE_HI, (n, 2))


def _session(
    online: OnlineCorrection, truth: np.ndarray, miss: HandCorrection, noise_m: float = 0.0
) -> list[float]:
    """Point at each target (measured = miss(truth) + noise), publish it corrected, confirm it;
    the error of each published point before its confirmation."""
    rng = np.random.default_rng(7)
    errors = []
    for t in truth:
        measured = miss.apply(t)[0] + rng.normal(0.0, noise_m, 2)
        published = online.apply("right", measured)[0]
        errors.append(float(np.linalg.norm(published - t)))
        online.confirm("right", published, t)
    return errors


def test_a_constant_offset_is_learned_from_ten_pairs() -> None:
    online = OnlineCorrection(OnlineParams())
    miss = HandCorrection(np.array([[1.0, 0.0, 0.03], [0.0, 1.0, -0.04]]))
    errors = _session(online, _targets(10), miss, noise_m=0.002)
    assert errors[0] == pytest.approx(0.05, abs=0.01)  # nothing learned before the first
    probe = _targets(20, seed=11)  # places it was not confirmed on
    after = np.linalg.norm(online.apply("right", miss.apply(probe)) - probe, axis=1)
    assert after.max() < 0.005, after
    assert online.for_hand("left") is not None and not online.applies("left")


def test_an_affine_miss_is_learned_once_there_are_enough_pairs() -> None:
    online = OnlineCorrection(OnlineParams(forgetting=1.0))
    miss = HandCorrection(np.array([[1.05, 0.02, -0.01], [0.0, 1.10, -0.03]]))
    truth = _targets(5)
    _session(online, truth, miss)
    h = online.hands["right"]
    assert h.pairs == 5 and np.allclose(h.map.matrix[:, :2], np.eye(2))  # shift only so far
    _session(online, _targets(15, seed=5), miss)
    probe = _targets(20, seed=12)
    after = np.linalg.norm(online.apply("right", miss.apply(probe)) - probe, axis=1)
    assert after.max() < 0.004, after  # the ridge leaves a little of the stretch


def test_forgetting_follows_an_offset_that_changes() -> None:
    first = HandCorrection(np.array([[1.0, 0.0, 0.04], [0.0, 1.0, 0.0]]))
    second = HandCorrection(np.array([[1.0, 0.0, -0.02], [0.0, 1.0, 0.03]]))
    forgetting = OnlineCorrection(OnlineParams(forgetting=0.8))
    keeping = OnlineCorrection(OnlineParams(forgetting=1.0))
    for online in (forgetting, keeping):
        _session(online, _targets(20), first)
        _session(online, _targets(20, seed=9), second)
    probe = _targets(10, seed=13)
    followed = np.linalg.norm(forgetting.apply("right", second.apply(probe)) - probe, axis=1)
    averaged = np.linalg.norm(keeping.apply("right", second.apply(probe)) - probe, axis=1)
    assert followed.max() < 0.005, followed
    assert averaged.mean() > 0.02  # without forgetting it is stuck between the two


def test_bounds_hold_against_an_absurd_pair() -> None:
    p = OnlineParams(max_offset_m=0.1, max_scale=0.15, max_rotation_deg=10.0, min_affine_pairs=3)
    h = HandOnline(p)
    m = h.add([0.4, 0.3], [3.0, -5.0])  # a grasp of something metres away
    shift = m.apply([0.4, 0.3])[0] - [0.4, 0.3]
    assert np.linalg.norm(shift) == pytest.approx(0.1)
    for g, t in (([0.1, 0.1], [0.9, 0.9]), ([0.6, 0.1], [-0.5, 0.2]), ([0.3, 0.5], [0.3, -2.0])):
        m = h.add(g, t)
    linear = m.matrix[:, :2]
    sv = np.linalg.svd(linear, compute_uv=False)
    assert np.all(sv <= 1.15 + 1e-9) and np.all(sv >= 0.85 - 1e-9)
    u, _, vt = np.linalg.svd(linear)
    rot = u @ vt
    assert abs(np.degrees(np.arctan2(rot[1, 0], rot[0, 0]))) <= 10.0 + 1e-6
    assert np.linalg.det(linear) > 0
    assert np.allclose(bound_linear(np.diag([1.0, -1.0]), 0.1, 5.0), np.eye(2))  # no mirror
    turned = bound_linear([[0.0, -1.0], [1.0, 0.0]], 0.1, 5.0)  # 90 degrees: clipped to 5
    assert np.degrees(np.arctan2(turned[1, 0], turned[0, 0])) == pytest.approx(5.0)
    with pytest.raises(ValueError, match="NaN"):
        h.add([np.nan, 0.0], [0.0, 0.0])


def _place_dependent_session(params: OnlineParams, rounds: int) -> tuple[OnlineCorrection, list]:
    """Ten places pointed at in turn, `rounds` times: each place's miss is its own (a pose
    model that loses the wrist at one place, not a map of the table), one of them 15 cm."""
    rng = np.random.default_rng(21)
    places = _targets(10, seed=17)
    misses = rng.normal(0.0, 0.02, (10, 2))
    misses[0] = [0.15, 0.0]
    online = OnlineCorrection(params)
    errors = []
    for _ in range(rounds):
        for t, miss in zip(places, misses, strict=True):
            measured = t + miss + rng.normal(0.0, 0.002, 2)
            published = online.apply("right", measured)[0]
            errors.append(float(np.linalg.norm(published - t)))
            online.confirm("right", published, t)
    return online, errors


def test_a_local_term_learns_misses_that_change_from_place_to_place() -> None:
    """The affine map cannot follow them, and the 15 cm place pulls it off the rest; with the
    local term each place is corrected by its own confirmations, and a place far from every
    confirmation gets the affine map alone."""
    _, affine_errors = _place_dependent_session(OnlineParams(local_bandwidth_m=0.0), 3)
    params = OnlineParams(local_bandwidth_m=0.04, local_prior=0.5)
    local, local_errors = _place_dependent_session(params, 3)
    last_round = slice(20, 30)
    assert np.mean(local_errors[last_round]) < 0.02, local_errors[last_round]
    assert np.mean(local_errors[last_round]) < 0.5 * np.mean(affine_errors[last_round])
    h = local.hands["right"]
    far = np.array([[5.0, 5.0]])  # no confirmation anywhere near
    assert np.allclose(h.local(far), 0.0, atol=1e-12)
    assert np.allclose(h.apply(far), h.map.apply(far))


def test_the_local_term_is_capped_shrunk_and_inverted() -> None:
    p = OnlineParams(local_bandwidth_m=0.05, local_prior=1.0, max_local_m=0.01)
    h = HandOnline(p)
    h.add([0.4, 0.3], [0.4, 0.3])
    h.add([0.1, 0.1], [0.1, 0.1])
    h.add([0.4, 0.3], [0.6, 0.3])  # one 20 cm miss at the same place
    at = np.array([[0.4, 0.3]])
    assert np.linalg.norm(h.local(at)) == pytest.approx(0.01)  # capped
    loose = HandOnline(OnlineParams(local_bandwidth_m=0.05, local_prior=100.0))
    loose.add([0.4, 0.3], [0.45, 0.3])
    assert np.linalg.norm(loose.local(at)) < 0.001  # a strong prior: barely moved by one pair
    for xy in ([0.4, 0.3], [0.43, 0.28], [0.2, 0.15]):
        y = h.apply(xy)
        assert np.allclose(h.apply(h.invert(y)), y, atol=1e-6)
    h.reset()
    assert np.allclose(h.apply(at), at)
    with pytest.raises(ValueError, match="local_bandwidth_m"):
        OnlineParams(local_bandwidth_m=-0.1)


def test_kept_pairs_forget_with_the_sums() -> None:
    h = HandOnline(OnlineParams(forgetting=0.5, local_bandwidth_m=0.05))
    for _ in range(12):
        h.add([0.2, 0.2], [0.2, 0.2])
    assert len(h._weight) == 10  # 0.5 ** 10 < MIN_PAIR_WEIGHT: the oldest fell away
    assert h._weight.max() == 1.0 and h._weight.min() == pytest.approx(0.5**9)


@pytest.mark.parametrize("target", [[1e300, 0.3], [-1e200, 1e200], [0.4, 11.0]])
def test_a_pair_on_no_table_is_refused_and_what_was_learned_stays(target: list[float]) -> None:
    """Found by the deep fuzz run: a confirmation whose target was 1e300 m away overflowed the
    weighted sums to infinity, the map became NaN and the pointer crashed publishing NaN."""
    h = HandOnline(OnlineParams())
    learned = h.add([0.4, 0.3], [0.42, 0.29])
    with pytest.raises(ValueError, match="from the workplane origin"):
        h.add([0.4, 0.3], target)
    assert h.pairs == 1 and np.array_equal(h.map.matrix, learned.matrix)
    assert np.all(np.isfinite(h.add([0.4, 0.3], [0.42, 0.29]).matrix))


def test_reset_clears_and_a_new_operator_resets() -> None:
    online = OnlineCorrection(OnlineParams())
    miss = HandCorrection(np.array([[1.0, 0.0, 0.03], [0.0, 1.0, 0.0]]))
    _session(online, _targets(5), miss)
    assert online.applies("right")
    online.reset("left")
    assert online.applies("right")  # the other hand's reset leaves this one
    online.reset()
    assert not online.applies("right") and online.hands["right"].pairs == 0
    assert np.allclose(online.apply("right", [0.3, 0.2]), [0.3, 0.2])
    assert online.observe_operator(4) is False  # the first operator: nothing to forget
    _session(online, _targets(5), miss)
    assert online.observe_operator(None) is False and online.observe_operator(4) is False
    assert online.applies("right")
    assert online.observe_operator(5) is True and not online.applies("right")


def test_invert_and_compose_with_a_file_correction() -> None:
    """The pointer applies the file map F, then the online map O; a confirmation carries
    O(F(raw)). Inverting O recovers F(raw), so O learns the residual and O(F(raw)) -> truth."""
    file_map = HandCorrection(np.array([[1.02, 0.01, 0.01], [-0.01, 0.98, 0.02]]))
    o = HandCorrection(np.array([[1.03, -0.02, 0.015], [0.01, 0.97, -0.01]]))
    pts = _targets(8)
    assert np.allclose(invert(o, o.apply(pts)), pts, atol=1e-12)
    # raw pointing misses such that the file map leaves a residual shift of (2, -3) cm
    online = OnlineCorrection(OnlineParams())
    truth = _targets(12)
    residual = np.array([0.02, -0.03])
    raw = invert(file_map, truth - residual)  # F(raw) = truth - residual
    for r, t in zip(raw, truth, strict=True):
        published = online.apply("right", file_map.apply(r))[0]
        online.confirm("right", published, t)
    h = online.hands["right"]
    assert np.allclose(h.map.matrix[:, 2], residual, atol=1e-3)  # the residual, not F's share
    probe = _targets(6, seed=21)
    composed = online.apply("right", file_map.apply(invert(file_map, probe - residual)))
    assert np.allclose(composed, probe, atol=1e-3)


def test_params_and_settings_say_what_to_fix() -> None:
    with pytest.raises(ValueError, match="forgetting"):
        OnlineParams(forgetting=0.0)
    with pytest.raises(ValueError, match="min_affine_pairs"):
        OnlineParams(min_affine_pairs=2)
    with pytest.raises(SettingsError, match="forgetting"):
        scene_settings(["pointer.online_correction.forgetting=1.5"])
    with pytest.raises(SettingsError, match="sources"):
        scene_settings(['pointer.online_correction.sources=["grasp", "grasp"]'])
    with pytest.raises(SettingsError, match="max_scale"):
        scene_settings(["pointer.online_correction.max_scale=2"])
    assert scene_settings().pointer.online_correction.enabled is False  # off by default


def _confirmation(**extra: object) -> PointingConfirmation:
    fields: dict[str, object] = {
        "camera_id": "cam0",
        "hand": "right",
        "gesture_point": Point3(frame="workplane", x=0.40, y=0.30, z=0.0),
        "target": Point3(frame="workplane", x=0.43, y=0.28, z=0.0),
        "source": "grasp",
        "stamp": 1.0,
    }
    fields.update(extra)
    return PointingConfirmation.model_validate(fields)


def test_a_confirmation_is_in_the_workplane() -> None:
    with pytest.raises(ValidationError, match="workplane"):
        _confirmation(target=Point3(frame="camera:cam0", x=0.4, y=0.3, z=1.0))


def _people(person: Person2D, seq: int) -> People2D:
    return people_of(person, seq)


def _run(pointer: Pointer, person: Person2D, depth: np.ndarray, frames: int) -> PointedPoint:
    got = {}
    for seq in range(frames):
        got = {
            (m.mode, m.hand): m
            for m in pointer.process(_people(person, seq), decoded_frame(depth, seq))
        }
    return got[("deixis", "right")]


def test_the_pointer_learns_from_confirmations_after_its_file_correction(tmp_path: Path) -> None:
    ws = WorkspaceModel.from_corners("cam0", CORNERS)
    shift = PointingCorrection(
        {"right": HandCorrection(np.array([[1.0, 0.0, 0.05], [0.0, 1.0, 0.0]]))}, {}
    )
    path = tmp_path / "corr.json"
    path.write_text(json.dumps(shift.to_json()))
    on = [
        "pointer.online_correction.enabled=true",
        f"pointer.correction_file={path}",
        'pointer.online_correction.sources=["grasp", "evaluation"]',
    ]
    pointer = Pointer(scene_settings(on), ws)
    shoulder = np.array([0.0, -0.2, 0.6])
    aim = np.array([0.1, 0.1, 1.2 + 0.02])
    pts = {"right_shoulder": shoulder, "right_wrist": shoulder + 0.5 * (aim - shoulder)}
    depth, person = depth_with(pts), person_at(pts).model_copy(update={"track_id": 7})
    before = _run(pointer, person, depth, 6)
    assert before.filter == "moving_average+correction" and before.point_workplane is not None
    g = before.point_workplane
    truth = Point3(frame="workplane", x=g.x + 0.02, y=g.y - 0.01, z=0.0)
    gesture = Point3(frame="workplane", x=g.x, y=g.y, z=0.0)
    # wrong camera, a hand it does not point, a source it does not learn from, another operator
    assert pointer.confirm(_confirmation(camera_id="cam9"))[0] == "wrong_camera"  # type: ignore[index]
    left_only = Pointer(scene_settings([*on[:1], 'pointer.hands=["left"]']), ws)
    assert left_only.confirm(_confirmation())[0] == "wrong_hand"  # type: ignore[index]
    assert pointer.confirm(_confirmation(source="speech"))[0] == "source_off"  # type: ignore[index]
    assert pointer.confirm(_confirmation(track_id=8))[0] == "other_operator"  # type: ignore[index]
    far = Point3(frame="workplane", x=1e300, y=0.0, z=0.0)
    assert pointer.confirm(_confirmation(target=far, track_id=7))[0] == "implausible"  # type: ignore[index]
    assert not pointer.online.applies("right")  # type: ignore[union-attr]
    assert pointer.confirm(_confirmation(gesture_point=gesture, target=truth, track_id=7)) is None
    after = _run(pointer, person, depth, 6)
    assert after.filter == "moving_average+correction+online"
    assert after.point_workplane is not None
    assert after.point_workplane.x == pytest.approx(truth.x, abs=1e-6)
    assert after.point_workplane.y == pytest.approx(truth.y, abs=1e-6)
    assert abs(after.point_workplane.z) < 1e-9
    # a second confirmation of the same (now corrected) point at the same truth changes nothing
    g2 = after.point_workplane
    pointer.confirm(
        _confirmation(gesture_point=Point3(frame="workplane", x=g2.x, y=g2.y, z=0.0), target=truth)
    )
    assert _run(pointer, person, depth, 6).point_workplane.x == pytest.approx(truth.x, abs=1e-6)  # type: ignore[union-attr]
    assert pointer.reset_online(PointingReset(camera_id="cam0", stamp=2.0)) is None
    assert _run(pointer, person, depth, 6).filter == "moving_average+correction"
    off = Pointer(scene_settings(), ws)
    assert off.online is None and off.confirm(_confirmation())[0] == "online_correction_off"  # type: ignore[index]


def _arm(shoulder: np.ndarray, aim: np.ndarray) -> dict[str, np.ndarray]:
    return {"right_shoulder": shoulder, "right_wrist": shoulder + 0.5 * (aim - shoulder)}


def test_a_new_operator_resets_the_pointers_online_correction() -> None:
    ws = WorkspaceModel.from_corners("cam0", CORNERS)
    pointer = Pointer(scene_settings(["pointer.online_correction.enabled=true"]), ws)
    pts = _arm(np.array([0.0, -0.2, 0.6]), np.array([0.1, 0.1, 1.22]))
    depth = depth_with(pts)
    first = person_at(pts).model_copy(update={"track_id": 1})
    _run(pointer, first, depth, 6)
    assert pointer.confirm(_confirmation()) is None
    assert _run(pointer, first, depth, 2).filter == "moving_average+online"
    # Someone else, half a metre to the side, takes the cell: what was learned is forgotten.
    aside = _arm(np.array([-0.5, -0.2, 0.6]), np.array([-0.35, 0.1, 1.22]))
    second = person_at(aside).model_copy(update={"track_id": 2})
    assert _run(pointer, second, depth_with(aside), 6).filter == "moving_average"


def test_the_operator_found_again_under_a_new_track_keeps_the_correction() -> None:
    """The pose model loses the operator for a moment and the tracker starts a new id: the same
    person where they stood, so the correction stays and their old track's confirmations count."""
    ws = WorkspaceModel.from_corners("cam0", CORNERS)
    pointer = Pointer(scene_settings(["pointer.online_correction.enabled=true"]), ws)
    pts = _arm(np.array([0.0, -0.2, 0.6]), np.array([0.1, 0.1, 1.22]))
    depth = depth_with(pts)
    _run(pointer, person_at(pts).model_copy(update={"track_id": 1}), depth, 6)
    assert pointer.confirm(_confirmation(track_id=1)) is None
    moved = _arm(np.array([0.05, -0.2, 0.6]), np.array([0.1, 0.1, 1.22]))  # a step of 5 cm
    again = person_at(moved).model_copy(update={"track_id": 2})
    assert _run(pointer, again, depth_with(moved), 6).filter == "moving_average+online"
    assert pointer.confirm(_confirmation(track_id=1)) is None  # the same operator's track
    assert pointer.confirm(_confirmation(track_id=2)) is None
    assert pointer.confirm(_confirmation(track_id=3))[0] == "other_operator"  # type: ignore[index]
    # Without the reset rule every track is one session, as before the rule existed.
    never = Pointer(
        scene_settings(
            [
                "pointer.online_correction.enabled=true",
                "pointer.online_correction.reset_on_new_operator=false",
            ]
        ),
        ws,
    )
    _run(never, person_at(pts).model_copy(update={"track_id": 1}), depth, 6)
    assert never.confirm(_confirmation(track_id=1)) is None
    aside = _arm(np.array([-0.5, -0.2, 0.6]), np.array([-0.35, 0.1, 1.22]))
    other = person_at(aside).model_copy(update={"track_id": 9})
    assert _run(never, other, depth_with(aside), 6).filter == "moving_average+online"


def _selection(**extra: object) -> SelectionResult:
    fields: dict[str, object] = {
        "strategy": "gesture-pick",
        "kind": "object",
        "target_id": "bolt",
        "target_name": "bolt",
        "position": Point3(frame="workplane", x=0.4, y=0.3, z=0.01),
        "gesture_point": Point3(frame="workplane", x=0.42, y=0.28, z=0.0),
        "hand": "left",
        "stamp": 1.0,
    }
    fields.update(extra)
    return SelectionResult.model_validate(fields)


def test_the_orchestrator_confirms_a_grasp_or_a_spoken_yes() -> None:
    sent: list[PointingConfirmation] = []
    words = ["yes", "that's it"]
    grasp = Confirmer("cam0", ["grasp", "speech"], words, 5.0, sent.append)
    grasp.selected("g1", "pick", _selection(), 10.0)
    assert [c.source for c in sent] == ["grasp"] and sent[0].hand == "left"
    assert sent[0].target.x == 0.4 and sent[0].gesture_point.y == 0.28 and sent[0].task_id == "g1"
    assert grasp.heard("yes", 11.0) is False  # already confirmed by the grasp
    grasp.selected("g2", "place", _selection(kind="area"), 12.0)
    grasp.selected("g3", "pick", _selection(strategy="speech-object", gesture_point=None), 12.0)
    grasp.selected("g4", "pick", _selection(ambiguous=True), 12.0)
    assert len(sent) == 1  # a place, a spoken selection and an ambiguous one teach nothing
    sent.clear()
    speech = Confirmer("cam0", ["speech"], words, 5.0, sent.append)
    speech.selected("g5", "give", _selection(), 20.0)
    assert sent == [] and speech.heard("pick the bolt", 21.0) is False
    assert speech.heard("That's it!", 22.0) is True
    assert [c.source for c in sent] == ["speech"] and sent[0].stamp == 22.0
    speech.selected("g6", "pick", _selection(), 30.0)
    assert speech.heard("yes", 36.0) is False and sent[1:] == []  # too late


def test_a_point_that_is_not_finite_is_published_invalid_and_the_pointer_goes_on(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The last guard behind the online correction's: a correction that made the point NaN
    crashed the pointer (Point3 refuses NaN). Now that frame's point is invalid, `non_finite`."""
    ws = WorkspaceModel.from_corners("cam0", CORNERS)
    pointer = Pointer(scene_settings(), ws)
    shoulder = np.array([0.0, -0.2, 0.6])
    aim = np.array([0.1, 0.1, 1.22])
    pts = {"right_shoulder": shoulder, "right_wrist": shoulder + 0.5 * (aim - shoulder)}
    depth, person = depth_with(pts), person_at(pts)
    assert _run(pointer, person, depth, 6).valid
    monkeypatch.setattr(pointer, "_corrected", lambda hand, xyz: (xyz * np.nan, ""))
    bad = _run(pointer, person, depth, 1)
    assert not bad.valid and bad.reason == "non_finite" and bad.point is None
    monkeypatch.undo()
    assert _run(pointer, person, depth, 1).valid
