"""The pick and place protocols' pure parts: layouts, argument checks, judging, summaries, the
gesture tracker and the scenario overrides (loaded as the services would load them)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from lab.evaluate.pick_cmd import bolt_overrides
from lab.evaluate.place_cmd import area_overrides
from lab.evaluate.report import dumps, speed_table
from lab.evaluate.selection import (
    GestureTracker,
    RoundSpec,
    protocol_timing,
    round_overrides,
)
from lab.evaluate.selection_scoring import (
    BOLTS,
    Outcome,
    SquareArea,
    bolt_square,
    check_count,
    cm_key,
    failure_kind,
    judge_pick,
    judge_place,
    max_side_m,
    offset_units,
    parse_lengths_cm,
    place_areas,
    place_centres,
    summarise_pick,
    summarise_place,
)
from schemas.action import SelectionGoal
from schemas.sim import SimTruth
from services.sim.operator import OperatorModel
from services.sim.scene import aim_point_workplane
from services.snap.base import Evidence, PointSample, TargetObject, Waiting
from services.snap.gesture_pick import GesturePick
from services.snap.stability import check
from settings import load_settings
from settings.sim import SimConfig
from settings.snap import SnapSettings

W, H = 0.80, 0.60
MODES = ("deixis", "reference")


# --- arguments and layouts ----------------------------------------------------------------------


def test_cm_keys_are_short_centimetre_strings() -> None:
    assert cm_key(0.40) == "40"
    assert cm_key(0.02) == "2"
    assert cm_key(0.025) == "2.5"
    assert cm_key(0.3 / 3) == "10"


def test_lengths_parse_to_metres_in_order() -> None:
    assert parse_lengths_cm("40, 30,2.5", "--sides", upper_cm=54) == pytest.approx(
        [0.40, 0.30, 0.025]
    )


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("0", "positive"),
        ("-2", "positive"),
        ("abc", "not a number"),
        ("nan", "positive"),
        ("", "at least one"),
        (",", "at least one"),
        ("60", "larger than"),
        ("10,10.0", "more than once"),
    ],
)
def test_bad_lengths_say_what_to_fix(text: str, words: str) -> None:
    with pytest.raises(ValueError, match=words) as info:
        parse_lengths_cm(text, "--sides", upper_cm=54)
    assert "--sides" in str(info.value)


def test_counts_are_bounded() -> None:
    assert check_count(5, "--places", 1, 5) == 5
    for bad in (0, 6, -1):
        with pytest.raises(ValueError, match="--places"):
            check_count(bad, "--places", 1, 5)


def test_bolts_sit_on_a_square_around_the_centre_in_pointing_order() -> None:
    bolts = bolt_square(0.10, (0.40, 0.30))
    assert list(bolts) == list(BOLTS)
    assert bolts["B1"] == (0.35, 0.25)
    assert bolts["B3"] == (0.45, 0.35)
    pts = list(bolts.values())
    # consecutive bolts (and the wrap B4 -> B1) are one side apart: no repeated target
    for a, b in zip(pts, pts[1:] + pts[:1], strict=True):
        assert math.dist(a, b) == pytest.approx(0.10)
    assert bolt_square(0.30, (0.40, 0.30))["B3"] == (0.55, 0.45)  # tidy, not 0.44999...


def test_the_largest_square_keeps_the_bolts_on_the_board() -> None:
    side = max_side_m(W, H)
    bolts = bolt_square(side, (W / 2, H / 2))
    assert all(0.0 < x < W and 0.0 < y < H for x, y in bolts.values())


@pytest.mark.parametrize("count", [1, 2, 3, 4, 5])
def test_place_layouts_fit_and_spread(count: int) -> None:
    areas = place_areas(0.20, count, W, H)
    assert [a.id for a in areas] == [f"A{i + 1}" for i in range(count)]
    assert len({a.centre for a in areas}) == count
    for i, a in enumerate(areas):
        x, y = a.centre
        assert 0.1 <= x <= W - 0.1 and 0.1 <= y <= H - 0.1
        for b in areas[:i]:
            assert abs(a.centre[0] - b.centre[0]) >= 0.20 or abs(a.centre[1] - b.centre[1]) >= 0.20
    if count >= 2:  # spread: the two farthest places are far apart on the board
        far = max(math.dist(a.centre, b.centre) for a in areas for b in areas)
        assert far > 0.5


def test_place_areas_that_overlap_or_fall_off_are_refused() -> None:
    with pytest.raises(ValueError, match="overlap"):
        place_areas(0.23, 5, W, H)
    with pytest.raises(ValueError, match="do not fit"):
        place_areas(0.58, 1, W, H)
    with pytest.raises(ValueError, match="--places"):
        place_centres(6, W, H)
    assert len(place_areas(0.23, 4, W, H)) == 4  # without the middle one they do fit


def test_square_area_units_and_containment() -> None:
    a = SquareArea("A1", (0.40, 0.30), 0.10)
    assert a.units((0.45, 0.28)) == pytest.approx((0.5, -0.2))
    assert a.contains((0.449, 0.349))
    assert not a.contains((0.40, 0.36))


# --- judging one selection ----------------------------------------------------------------------


def _waiting_text(points: list[tuple[float, float]], objects: list[TargetObject]) -> str:
    """What the real gesture-pick strategy says while it waits on these points."""
    samples = [PointSample(100.0 + i / 30.0, x, y) for i, (x, y) in enumerate(points)]
    ev = Evidence(now=samples[-1].stamp, since=0.0, points={"right": samples}, objects=objects)
    # The window rule's texts; the posterior's are named in the test after the next.
    decision = GesturePick(SelectionGoal(), SnapSettings(decision="window")).decide(ev)
    assert isinstance(decision, Waiting)
    return decision.text


def test_timeouts_are_named_by_what_the_strategy_was_waiting_for() -> None:
    bolts = [
        TargetObject("B1", "bolt", "bolt", 0.39, 0.30),
        TargetObject("B2", "bolt", "bolt", 0.41, 0.30),
    ]
    ambiguous = _waiting_text([(0.40, 0.30)] * 15, bolts)
    far = _waiting_text([(0.10, 0.50)] * 15, bolts)
    few = check([(0.4, 0.3)] * 5, 15, 0.05).describe()
    shaky = check([(0.4 + (0.12 if i % 2 else 0.0), 0.3) for i in range(15)], 15, 0.05).describe()
    for text, kind in [
        (ambiguous, "timeout_ambiguous"),
        (far, "timeout_no_target"),
        (few, "timeout_few_samples"),
        (shaky, "timeout_unstable"),
        ("no pointing for 0.6 s", "timeout_no_pointing"),
        ("no objects in view: none detected", "timeout_no_objects"),
        ("something new", "timeout"),
    ]:
        assert failure_kind("ABORTED", f"timed out after 2.3 s: {text}") == kind, text
    assert failure_kind("ABORTED", "no areas configured (snap.areas)") == "aborted"
    assert failure_kind("REJECTED", "no action server") == "rejected"
    assert failure_kind("LOST", "") == "lost"
    assert failure_kind("NO_ANSWER", "") == "no_answer"
    assert failure_kind("NO_RESULT", "succeeded without a valid result") == "no_result"


def test_the_posterior_decisions_timeouts_are_named_too() -> None:
    bolts = [
        TargetObject("B1", "bolt", "bolt", 0.39, 0.30),
        TargetObject("B2", "bolt", "bolt", 0.41, 0.30),
    ]
    s = SnapSettings()
    texts = {}
    for n in (3, 12, 40):  # few still points, before the deadline, after it
        samples = [PointSample(100.0 + i / 30.0, 0.40, 0.30) for i in range(n)]
        ev = Evidence(now=samples[-1].stamp, since=0.0, points={"right": samples}, objects=bolts)
        d = GesturePick(SelectionGoal(), s).decide(ev)
        assert isinstance(d, Waiting), d
        texts[n] = d.text
    for n, kind in [(3, "timeout_unstable"), (12, "timeout_undecided"), (40, "timeout_ambiguous")]:
        assert failure_kind("ABORTED", f"timed out after 2.3 s: {texts[n]}") == kind, texts[n]


def test_selection_summary_times_errors_and_decisions() -> None:
    def o(mode: str, selected: str | None, t: float | None, decision: str | None) -> Outcome:
        status = "SUCCEEDED" if selected else "ABORTED"
        return Outcome(
            mode, "4", "B1", status, selected=selected, time_to_select_s=t, decision=decision
        )

    rows = [
        o("deixis", "B1", 0.2, "posterior"),
        o("deixis", "B1", 0.3, "posterior"),
        o("deixis", "B2", 0.9, "deadline"),
        o("deixis", None, None, None),
        o("reference", "B1", 0.5, "window"),
    ]
    summary = summarise_pick(rows, ["4"], ("deixis", "reference"))
    sel = summary["deixis"]["selection"]
    assert sel["gestures"] == 4 and sel["wrong_selections"] == 1
    assert sel["wrong_selection_rate"] == 0.25
    assert sel["decisions"] == {"deadline": 1, "posterior": 2}
    t = sel["time_to_select_s"]
    assert (t["median"], t["n"]) == (0.3, 3)
    assert abs(t["p10"] - 0.22) < 1e-12 and abs(t["p90"] - 0.78) < 1e-12
    assert summary["deixis"]["wrong_selection_rate"]["4"] == 0.25
    assert summary["reference"]["selection"]["decisions"] == {"window": 1}
    results = {**summary, "decision": {"deixis": "posterior", "reference": "window"}}
    table = speed_table(results, ("deixis", "reference"))
    assert (
        "| deixis | posterior | 0.300 | 0.220 | 0.780 | 25 % (1/4) | deadline 1, posterior 2 |"
        in table
    )


def test_a_pick_succeeds_only_on_the_aimed_bolt() -> None:
    ok = Outcome("deixis", "4", "B2", "SUCCEEDED", selected="B2")
    wrong = Outcome("deixis", "4", "B2", "SUCCEEDED", selected="B3")
    late = Outcome("deixis", "4", "B2", "ABORTED", "timed out after 2 s: pointing: 3 of 15 samples")
    assert judge_pick(ok) is None
    assert judge_pick(wrong) == "wrong_target"
    assert judge_pick(late) == "timeout_few_samples"


def test_a_place_needs_the_aimed_area_and_the_point_inside_it() -> None:
    areas = {a.id: a for a in place_areas(0.05, 2, W, H)}
    c1 = areas["A1"].centre
    inside = Outcome("reference", "5", "A1", "SUCCEEDED", selected="A1", gesture_point=c1)
    outside = Outcome(
        "reference", "5", "A1", "SUCCEEDED", selected="A1", gesture_point=(c1[0], c1[1] + 0.04)
    )
    wrong = Outcome("reference", "5", "A1", "SUCCEEDED", selected="A2", gesture_point=c1)
    assert judge_place(inside, areas) is None
    assert judge_place(outside, areas) == "outside_area"
    assert judge_place(wrong, areas) == "wrong_area"


# --- summaries ----------------------------------------------------------------------------------


def test_pick_summary_counts_per_side_and_mode() -> None:
    rows = [
        Outcome("deixis", "40", "B1", "SUCCEEDED", selected="B1", time_to_select_s=1.0),
        Outcome("deixis", "40", "B2", "SUCCEEDED", selected="B2", time_to_select_s=1.4),
        Outcome("deixis", "2", "B1", "SUCCEEDED", selected="B2", ambiguous=True),
        Outcome("deixis", "2", "B2", "ABORTED", "timed out after 2 s: pointing not stable yet"),
        Outcome("reference", "40", "B1", "SUCCEEDED", selected="B1"),
        Outcome("reference", "40", "B2", "LOST", "action server vanished"),
    ]
    s = summarise_pick(rows, ["40", "2"], MODES)
    assert s["deixis"]["success_rate"] == {"40": 1.0, "2": 0.0}
    assert s["deixis"]["failures"]["2"] == {"timeout_unstable": 1, "wrong_target": 1}
    assert s["deixis"]["ambiguous"] == {"40": 0, "2": 1}
    assert s["deixis"]["time_to_select_median_s"]["40"] == pytest.approx(1.2)
    assert s["deixis"]["per_key"]["2"]["reasons"]["wrong_target"] == ["selected B2 instead of B1"]
    assert s["reference"]["success_rate"]["40"] == 0.5
    assert s["reference"]["per_key"]["40"]["per_bolt"] == {"B1": 1.0, "B2": 0.0}
    assert s["reference"]["selections"]["2"] == 0
    # no selections at a side: no rate, written as JSON null
    assert '"2": null' in dumps(s["reference"]["success_rate"])


def test_place_summary_reports_offsets_in_area_units() -> None:
    layout = place_areas(0.10, 2, W, H)
    a1, a2 = layout
    rows = [
        Outcome("deixis", "10", "A1", "SUCCEEDED", selected="A1", gesture_point=a1.centre),
        Outcome(
            "deixis",
            "10",
            "A1",
            "SUCCEEDED",
            selected="A1",
            gesture_point=(a1.centre[0] + 0.03, a1.centre[1] + 0.04),
        ),
        Outcome(
            "deixis",
            "10",
            "A2",
            "SUCCEEDED",
            selected="A2",
            gesture_point=(a2.centre[0], a2.centre[1] - 0.08),
        ),
        Outcome("deixis", "10", "A2", "ABORTED", "timed out after 2 s: no pointing seen yet"),
    ]
    s = summarise_place(rows, {"10": layout}, MODES)["deixis"]
    assert s["success_rate"]["10"] == 0.5  # centre and 5 cm off inside; 8 cm off is outside
    assert s["failures"]["10"] == {"outside_area": 1, "timeout_no_pointing": 1}
    assert s["offset_mean"]["10"] == pytest.approx((0.0 + 0.5 + 0.8) / 3)
    assert s["offset_median"]["10"] == pytest.approx(0.5)
    assert s["per_key"]["10"]["per_area"] == {"A1": 1.0, "A2": 0.0}
    assert "outside it" in s["per_key"]["10"]["reasons"]["outside_area"][0]
    by_id = {a.id: a for a in layout}
    units = [c for p in offset_units(rows, by_id) for c in p]
    assert units == pytest.approx([0.0, 0.0, 0.3, 0.4, 0.0, -0.8])


# --- the gesture stream -------------------------------------------------------------------------


def _truth(seq: int, phase: str, index: int = -1, target: str | None = None) -> SimTruth:
    return SimTruth.model_validate(
        {
            "camera_id": "cam0",
            "frame_seq": seq,
            "stamp": 1000.0 + seq / 30.0,
            "joints": {},
            "keypoints": {},
            "phase": phase,
            "gesture_index": index,
            "aimed_target": target,
            "hand": "right" if target else None,
        }
    )


def test_gestures_start_after_a_rest_frame_and_carry_its_stamp() -> None:
    tracker = GestureTracker()
    stream = [
        _truth(0, "holding", 3, "B4"),  # already under way: start unknown
        _truth(1, "lowering", 3, "B4"),
        _truth(2, "rest"),
        _truth(3, "rest"),
        _truth(4, "raising", 0, "B1"),
        _truth(5, "settling", 0, "B1"),
        _truth(6, "holding", 0, "B1"),
        _truth(7, "lowering", 0, "B1"),
        _truth(8, "raising", 1, "B2"),  # no rest in between (frames skipped)
        _truth(9, "rest"),
        _truth(10, "rest"),
        _truth(11, "settling", 0, "B1"),  # same script step again, after a rest
    ]
    got = [g for g in (tracker.add(t) for t in stream) if g is not None]
    assert [(g.target, g.script_index) for g in got] == [("B4", 3), ("B1", 0), ("B2", 1), ("B1", 0)]
    assert [g.number for g in got] == [0, 1, 2, 3]
    assert got[0].since is None and got[2].since is None
    assert got[1].since == pytest.approx(1000.0 + 3 / 30.0)
    assert got[3].since == pytest.approx(1000.0 + 10 / 30.0)
    assert got[1].hand == "right"


# --- scenarios as the services load them --------------------------------------------------------


def _spec(overrides: list[str], targets: tuple[str, ...], strategy: str) -> RoundSpec:
    timing = protocol_timing(load_settings(None, [], environ={}))
    return RoundSpec(
        key="10",
        label="test",
        strategy=strategy,
        task="pick" if strategy == "gesture-pick" else "place",
        targets=targets,
        selections=1,
        timing=timing,
        protocol_overrides=tuple(overrides),
    )


def test_timing_holds_for_the_stability_window_and_keeps_the_operators_raise() -> None:
    s = load_settings(
        None,
        ["camera.fps=15", "snap.window=15", "sim.operator.raise_s=1.1", "pose.backend=simulated"],
        environ={},
    )
    t = protocol_timing(s)
    assert t.hold_s == pytest.approx(1.4 * 15 / 15 + 0.5)
    model = protocol_timing(
        s.model_copy(update={"pose": s.pose.model_copy(update={"backend": "blazepose"})})
    )
    assert model.hold_s == pytest.approx(1.4 * 15 / 7.5 + 0.5)  # a model keeps half the rate
    assert t.raise_s == 1.1 and t.settle_s == s.sim.operator.settle_s
    assert t.length_s == pytest.approx(t.pause_s + t.raise_s + t.settle_s + t.hold_s + t.lower_s)
    assert protocol_timing(s, hold_s=3.0).hold_s == 3.0


def test_pick_round_scenario_loads_with_the_bolts_as_the_only_objects() -> None:
    bolts = bolt_square(0.06, (W / 2, H / 2))
    spec = _spec(bolt_overrides(bolts), BOLTS, "gesture-pick")
    s = load_settings(None, ["sim.operator.handedness=left", *round_overrides(spec)], environ={})
    assert [o.id for o in s.sim.objects] == list(BOLTS)
    assert {o.group for o in s.sim.objects} == {"bolt"}
    assert s.snap.strategies == ["gesture-pick"]
    assert [st.target for st in s.sim.script.steps] == list(BOLTS)
    assert {st.hand for st in s.sim.script.steps} == {"dominant"} and s.sim.script.loop
    assert s.sim.operator.handedness == "left"  # the user's --set survive
    assert s.sim.operator.hold_s == spec.timing.hold_s
    for name, xy in bolts.items():
        assert tuple(aim_point_workplane(s.sim, name)[:2]) == pytest.approx(xy)


def test_place_round_scenario_names_the_area_centres_as_aim_points() -> None:
    areas = place_areas(0.05, 3, W, H)
    spec = _spec(area_overrides(areas), tuple(a.id for a in areas), "gesture-place")
    s = load_settings(None, round_overrides(spec), environ={})
    assert [(a.id, a.center, a.size) for a in s.snap.areas] == [
        (a.id, a.centre, (0.05, 0.05)) for a in areas
    ]
    assert s.snap.vocabulary == [] and s.snap.strategies == ["gesture-place"]
    model = OperatorModel(s.sim)
    for a in areas:
        assert tuple(aim_point_workplane(s.sim, a.id)[:2]) == pytest.approx(a.centre)
    # the operator really aims there: the pose during the first hold names the area
    step = model.steps[1]
    pose = model.pose_at(step.start + s.sim.operator.pause_s + s.sim.operator.raise_s + 0.5)
    assert pose.aimed_target == "A2"
    assert tuple(pose.aimed_point[:2]) == pytest.approx(areas[1].centre)


def test_sim_places_must_not_shadow_targets_or_objects() -> None:
    with pytest.raises(ValueError, match="place names"):
        SimConfig(places={"T1": (0.1, 0.1)})
    with pytest.raises(ValueError, match="unknown targets"):
        SimConfig.model_validate({"script": {"steps": [{"target": "P9"}]}})
    SimConfig.model_validate(
        {"places": {"P9": (0.2, 0.2)}, "script": {"steps": [{"target": "P9"}]}}
    )


# --- plots --------------------------------------------------------------------------------------


def test_plots_are_written(tmp_path: Path) -> None:
    from lab.evaluate.selection_plots import (
        plot_pick_points,
        plot_place_offsets,
        plot_success,
        plot_time_to_select,
    )

    bolts = {"4": bolt_square(0.04, (0.4, 0.3)), "40": bolt_square(0.40, (0.4, 0.3))}
    rows = [
        Outcome(m, k, "B1", "SUCCEEDED", selected=s, gesture_point=(0.39, 0.29))
        for m in MODES
        for k, s in (("4", "B1"), ("40", "B2"))
    ]
    layout = {"10": place_areas(0.10, 2, W, H)}
    place_rows = [
        Outcome(m, "10", "A1", "SUCCEEDED", selected="A1", gesture_point=(0.2, 0.16)) for m in MODES
    ]
    paths = [
        plot_success(
            tmp_path / "s.png",
            [40, 4],
            {"deixis": [1.0, 0.5], "reference": [1.0, math.nan]},
            xlabel="l",
            title="t",
        ),
        plot_pick_points(
            tmp_path / "p.png",
            {k: {b: list(v) for b, v in d.items()} for k, d in bolts.items()},
            rows,
        ),
        plot_place_offsets(tmp_path / "o.png", layout, place_rows),
        plot_time_to_select(
            tmp_path / "t.png",
            ["40", "4"],
            [
                Outcome(m, k, "B1", "SUCCEEDED", selected="B1", time_to_select_s=0.2 + 0.05 * i)
                for i in range(6)
                for m in MODES
                for k in ("40", "4")
            ]
            + [Outcome("deixis", "4", "B1", "ABORTED")],  # no time: left out
            xlabel="l",
            title="t",
        ),
    ]
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
