"""The accuracy protocol's pure parts: arguments, the script, the sample rule, the results
contract, the heat map's interpolation and the live prompt's gate."""

from __future__ import annotations

import numpy as np
import pytest

from lab.evaluate.accuracy import (
    Gesture,
    ProtocolError,
    Sample,
    SimSampler,
    check_samples,
    first_n,
    markdown,
    parse_hands,
    parse_targets,
    plan,
    results,
    script_steps,
)
from lab.evaluate.accuracy_plots import idw
from lab.evaluate.holds import hold_seconds, pipeline_rate_hz
from lab.evaluate.live import PromptedGesture, Stage
from schemas.base import WORKPLANE_FRAME, Point3
from schemas.pointer import PointedPoint
from schemas.sim import SimTruth
from services.sim.operator import OperatorModel
from settings.sim import SimConfig

BOARD = [f"T{i}" for i in range(1, 11)]
MODES = ("deixis", "reference")


# --- arguments ----------------------------------------------------------------------------------


def test_targets_default_to_the_whole_board_and_keep_board_order() -> None:
    assert parse_targets(None, BOARD) == BOARD
    assert parse_targets("T6, T1", BOARD) == ["T1", "T6"]


def test_unknown_target_names_what_the_board_has() -> None:
    with pytest.raises(ProtocolError, match=r"unknown T11.*T1, T2"):
        parse_targets("T1,T11", BOARD)
    with pytest.raises(ProtocolError, match="at least one"):
        parse_targets(" , ", BOARD)


def test_hands_by_role_in_protocol_order() -> None:
    assert parse_hands("dominant,non_dominant") == ["dominant", "non_dominant"]
    assert parse_hands("non-dominant,dominant") == ["dominant", "non_dominant"]
    assert parse_hands("both") == ["dominant", "non_dominant"]
    assert parse_hands("non_dominant") == ["non_dominant"]
    with pytest.raises(ProtocolError, match="unknown 'right'"):
        parse_hands("right")


def test_samples_must_be_positive() -> None:
    assert check_samples(1) == 1
    with pytest.raises(ProtocolError, match="at least 1"):
        check_samples(0)


# --- gestures and the script --------------------------------------------------------------------


def test_plan_is_dominant_first_then_the_other_hand_of_this_operator() -> None:
    gestures = plan(["T1", "T6"], ["dominant", "non_dominant"], "left")
    assert [(g.index, g.target, g.role, g.side) for g in gestures] == [
        (0, "T1", "dominant", "left"),
        (1, "T6", "dominant", "left"),
        (2, "T1", "non_dominant", "right"),
        (3, "T6", "non_dominant", "right"),
    ]
    only = plan(["T3"], ["non_dominant"], "right")
    assert [(g.index, g.side) for g in only] == [(0, "left")]


def test_hold_leaves_room_for_n_frames_and_a_margin() -> None:
    assert hold_seconds(100, 30.0) == pytest.approx(1.4 * 100 / 30 + 0.5)
    assert hold_seconds(8, 15.0) * 15.0 > 8


def test_holds_are_sized_for_a_model_at_half_the_camera_rate() -> None:
    from settings import load_settings

    simulated = load_settings(None, ["pose.backend=simulated"], environ={})
    model = load_settings(None, ["pose.backend=blazepose", "camera.fps=30"], environ={})
    assert pipeline_rate_hz(simulated) == simulated.camera.fps
    assert pipeline_rate_hz(model) == 15.0
    assert hold_seconds(100, pipeline_rate_hz(model)) > hold_seconds(100, 30.0)


@pytest.mark.parametrize("handedness", ["right", "left"])
def test_the_simulation_plays_the_script_as_planned(handedness: str) -> None:
    """The scripted operator holds each gesture long enough, with the planned hand, and
    announces the planned gesture index: what the sample rule relies on."""
    gestures = plan(["T1", "T6"], ["dominant", "non_dominant"], handedness)  # type: ignore[arg-type]
    hold = hold_seconds(10, 30.0)
    config = SimConfig.model_validate(
        {
            "operator": {"handedness": handedness},
            "script": {"steps": script_steps(gestures, hold), "loop": False},
        }
    )
    op = OperatorModel(config)
    fps = 30.0
    frames = int(op.period * fps) + 30
    holding: dict[int, list[int]] = {}
    for seq in range(frames):
        pose = op.pose_at(seq / fps)
        if pose.phase == "holding":
            holding.setdefault(pose.gesture_index, []).append(seq)
            g = gestures[pose.gesture_index]
            assert pose.hand == g.side and pose.aimed_target == g.target
    assert sorted(holding) == [g.index for g in gestures]
    assert all(len(seqs) >= 1.4 * 10 for seqs in holding.values())
    assert op.pose_at(op.period + 1.0).gesture_index == -1  # no loop: the script ends


# --- the sample rule ----------------------------------------------------------------------------


def _truth(seq: int, phase: str, index: int, hand: str | None, target=(0.1, 0.2, 1.5)) -> SimTruth:  # type: ignore[no-untyped-def]
    return SimTruth(
        camera_id="cam0",
        frame_seq=seq,
        stamp=float(seq),
        joints={},
        keypoints={},
        hand=hand,
        phase=phase,
        gesture_index=index,
        aimed_target="T1" if index >= 0 else None,
        aimed_point=Point3.of("camera:cam0", target) if index >= 0 else None,
        aimed_point_workplane=Point3.of(WORKPLANE_FRAME, (0.12, 0.12, 0.0)) if index >= 0 else None,
    )


def _point(
    seq: int,
    hand: str = "right",
    mode: str = "deixis",
    valid: bool = True,
    cam: tuple[float, float, float] = (0.13, 0.24, 1.5),
    wp: tuple[float, float, float] | None = (0.15, 0.16, 0.0),
) -> PointedPoint:
    return PointedPoint(
        camera_id="cam0",
        hand=hand,
        valid=valid,
        point=Point3.of("camera:cam0", cam) if valid else None,
        point_workplane=Point3.of(WORKPLANE_FRAME, wp) if valid and wp is not None else None,
        frame_seq=seq,
        frame_stamp=float(seq),
        stamp=float(seq),
        mode=mode,
    )


def test_sample_rule_takes_holding_frames_of_the_gesture_and_its_hand_only() -> None:
    gestures = [Gesture(0, "T1", "dominant", "right"), Gesture(1, "T6", "non_dominant", "left")]
    s = SimSampler(gestures, 3, MODES)
    phases = {0: ("raising", 0), 1: ("settling", 0), 2: ("holding", 0), 3: ("holding", 0)}
    phases |= {4: ("holding", 0), 5: ("holding", 0), 6: ("lowering", 0), 7: ("rest", -1)}
    for seq, (phase, index) in phases.items():
        s.add_truth(_truth(seq, phase, index, "right" if index == 0 else None))
    for seq in range(8):
        s.add_point(_point(seq))  # deixis, right
        s.add_point(_point(seq, hand="left"))  # the other hand: never gesture 0's
    s.add_point(_point(3, mode="reference", valid=False))
    s.add_point(_point(4, mode="reference"))
    got = s.samples()
    assert [x.frame_seq for x in got[("deixis", 0)]] == [2, 3, 4]  # first N of 2..5
    assert [x.frame_seq for x in got[("reference", 0)]] == [4]
    assert got[("deixis", 1)] == [] and got[("reference", 1)] == []
    assert s.count("deixis", 0) == 3 and not s.complete()
    err = got[("deixis", 0)][0]
    assert err.error_camera_m == pytest.approx(np.hypot(0.03, 0.04))
    assert err.error_workplane_m == pytest.approx(np.hypot(0.03, 0.04))


def test_points_before_their_truth_wait_and_late_arrivals_sort_by_frame() -> None:
    s = SimSampler([Gesture(0, "T1", "dominant", "right")], 2, ["deixis"])
    s.add_truth(_truth(10, "holding", 0, "right"))
    s.add_point(_point(12))  # truth not here yet
    s.add_point(_point(11))
    s.add_truth(_truth(11, "holding", 0, "right"))
    s.add_truth(_truth(12, "holding", 0, "right"))
    s.add_point(_point(10))  # arrives last, but is the first frame
    assert [x.frame_seq for x in s.samples()[("deixis", 0)]] == [10, 11]
    assert s.complete()


def test_a_point_whose_truth_was_lost_is_not_kept_waiting() -> None:
    s = SimSampler([Gesture(0, "T1", "dominant", "right")], 2, ["deixis"])
    s.add_truth(_truth(20, "holding", 0, "right"))
    s.add_point(_point(15))  # frame 15's truth never came and will not (truth is in order)
    s.add_truth(_truth(21, "holding", 0, "right"))
    assert s.samples()[("deixis", 0)] == []
    assert s.valid_points == 1


def test_first_n_orders_by_frame() -> None:
    z = np.zeros(3)
    smp = [Sample(seq, z, z, None, None) for seq in (5, 3, 9, 4)]
    assert [x.frame_seq for x in first_n(smp, 3)] == [3, 4, 5]


# --- results ------------------------------------------------------------------------------------


def _samples(errors: list[float], truth=(0.0, 0.0, 1.5)) -> list[Sample]:  # type: ignore[no-untyped-def]
    t = np.array(truth)
    return [
        Sample(i, t + np.array([e, 0.0, 0.0]), t, np.array([e, 0.0, 0.0]), np.zeros(3))
        for i, e in enumerate(errors)
    ]


def test_results_follow_the_json_contract() -> None:
    gestures = plan(["T1", "T6"], ["dominant", "non_dominant"], "right")
    samples = {
        ("reference", 0): _samples([0.02, 0.04]),
        ("reference", 1): _samples([0.03, 0.03]),
        ("deixis", 0): _samples([0.01, 0.01]),
        ("deixis", 1): _samples([0.02]),
        ("reference", 2): _samples([0.06, 0.08]),
        ("reference", 3): [],
        ("deixis", 2): _samples([0.05, 0.05]),
        ("deixis", 3): _samples([0.05, 0.05]),
    }
    out = results(gestures, samples, 2, ("reference", "deixis"))
    dom = out["reference"]["dominant"]
    assert dom["samples"] == 4 and dom["expected_samples"] == 4 and dom["side"] == "right"
    assert dom["mean_error_m"] == pytest.approx(0.03)
    assert dom["workplane_mean_error_m"] == pytest.approx(0.03)
    assert set(dom) >= {
        "mean_error_m",
        "median_error_m",
        "std_error_m",
        "p95_error_m",
        "workplane_median_error_m",
        "workplane_p95_error_m",
    }
    assert out["deixis"]["dominant"]["samples"] == 3
    assert out["ratio_dominant"] == pytest.approx((0.04 / 3) / 0.03)
    assert out["ratio_non_dominant"] == pytest.approx(0.05 / 0.07)
    assert out["targets"]["reference"]["non_dominant"]["T6"]["samples"] == 0
    assert out["targets"]["reference"]["non_dominant"]["T6"]["mean_error_m"] is None
    assert out["targets"]["deixis"]["dominant"]["T1"]["truth_camera_m"] == [0.0, 0.0, 1.5]
    assert out["complete"] is False
    text = markdown(
        {**out, "source": "sim", "samples_per_target": 2, "seed": 0}, ("reference", "deixis")
    )
    assert "| dominant | right | 4/4 | 3.00 |" in text
    assert "| T6 | - | 0/2 | - |" in text


def test_only_the_evaluated_hands_appear_and_an_undefined_ratio_is_null() -> None:
    gestures = plan(["T1"], ["non_dominant"], "right")
    out = results(
        gestures,
        {("reference", 0): [], ("deixis", 0): _samples([0.02])},
        5,
        ("reference", "deixis"),
    )
    assert list(out["reference"]) == ["non_dominant"]
    assert "ratio_dominant" not in out
    assert out["ratio_non_dominant"] is None


# --- the heat map's interpolation ----------------------------------------------------------------


def test_idw_is_exact_at_the_targets_and_bounded_between_them() -> None:
    pts = np.array([[10.0, 10.0], [70.0, 50.0], [40.0, 30.0]])
    vals = np.array([2.0, 8.0, 5.0])
    xs = np.linspace(0.0, 80.0, 81)
    ys = np.linspace(0.0, 60.0, 61)
    grid = idw(pts, vals, xs, ys)
    assert grid.shape == (61, 81)
    assert grid[10, 10] == pytest.approx(2.0)
    assert grid[50, 70] == pytest.approx(8.0)
    assert grid.min() >= 2.0 - 1e-9 and grid.max() <= 8.0 + 1e-9
    assert np.allclose(idw(pts[:1], vals[:1], xs, ys), 2.0)
    with pytest.raises(ValueError):
        idw(pts, vals[:2], xs, ys)


# --- the live prompt ----------------------------------------------------------------------------


def _prompt(n: int = 4) -> PromptedGesture:
    g = Gesture(0, "T3", "dominant", "right")
    return PromptedGesture(
        g, np.array([0.13, 0.24, 1.5]), np.array([0.15, 0.16, 0.0]), n, MODES, window=5
    )


def _stage(p: PromptedGesture) -> Stage:
    """The stage as of now (feeding changes it; a plain attribute read stays narrowed)."""
    return p.stage


def test_live_prompt_gates_on_a_steady_gesture_then_collects_both_modes() -> None:
    p = _prompt()
    rng = np.random.default_rng(1)
    p.feed(_point(1, valid=False))
    for seq in range(2, 6):  # swinging in: 10 cm steps, not steady
        p.feed(_point(seq, wp=(0.1 * seq, 0.1, 0.0)))
    assert _stage(p) is Stage.WAIT
    seq = 6
    while p.stage is Stage.WAIT:
        jitter = rng.normal(0.0, 0.003, 2)
        p.feed(_point(seq, wp=(0.15 + jitter[0], 0.16 + jitter[1], 0.0)))
        if seq == 8:  # a reference point of a frame after the gate, arriving before it opens
            p.feed(_point(seq + 4, mode="reference"))
        p.feed(_point(seq, hand="left"))  # the other hand is not this prompt's
        seq += 1
    assert _stage(p) is Stage.COLLECT and p.gate_seq == 10
    for s in range(seq, seq + 6):
        p.feed(_point(s))
        if s != 12:  # frame 12's reference point came early, above
            p.feed(_point(s, mode="reference"))
    assert _stage(p) is Stage.LOWER
    got = p.samples()
    assert [x.frame_seq for x in got["reference"]] == [11, 12, 13, 14]
    assert [x.frame_seq for x in got["deixis"]] == [11, 12, 13, 14]
    assert got["deixis"][0].error_workplane_m == pytest.approx(0.0, abs=1e-12)
    p.feed(_point(40, valid=False))
    p.feed(_point(41, valid=True))  # not down yet: the count restarts
    for s in range(42, 44):
        p.feed(_point(s, valid=False))
    assert _stage(p) is Stage.LOWER
    p.feed(_point(44, valid=False))
    assert _stage(p) is Stage.DONE and not p.ended_early


def test_live_prompt_reports_a_gesture_that_ends_early() -> None:
    p = _prompt(n=50)
    for seq in range(5):
        p.feed(_point(seq))
    assert _stage(p) is Stage.COLLECT
    p.feed(_point(5))
    for seq in range(6, 16):
        p.feed(_point(seq, valid=False))
    assert p.ended_early and _stage(p) is Stage.DONE
    assert p.counts() == {"deixis": 1, "reference": 0}


def test_live_prompt_stops_when_the_other_mode_never_comes() -> None:
    p = _prompt(n=4)
    for seq in range(5):
        p.feed(_point(seq))
    for seq in range(5, 5 + 8):  # 2N frames of the gate mode, no reference point at all
        p.feed(_point(seq))
    assert _stage(p) is Stage.LOWER
    assert p.counts() == {"deixis": 4, "reference": 0}


# --- the online-correction session --------------------------------------------------------------


def test_rounds_repeat_the_targets_per_hand_and_pool_per_target() -> None:
    from lab.evaluate.accuracy import check_rounds

    gestures = plan(["T1", "T2"], ["dominant", "non_dominant"], "right", rounds=3)
    assert [(g.target, g.role) for g in gestures[:6]] == [
        ("T1", "dominant"),
        ("T2", "dominant"),
    ] * 3
    assert [g.index for g in gestures] == list(range(12)) and gestures[6].side == "left"
    with pytest.raises(ProtocolError, match="--rounds"):
        check_rounds(0)
    truth = np.zeros(3)
    samples = {
        (m, g.index): [Sample(0, np.array([0.01 * (g.index + 1), 0, 0]), truth, None, None)]
        for m in MODES
        for g in gestures
    }
    out = results(gestures, samples, 1, MODES)
    t1 = out["targets"]["deixis"]["dominant"]["T1"]  # gestures 0, 2, 4: 1, 3, 5 cm
    assert t1["samples"] == 3 and t1["expected_samples"] == 3
    assert t1["mean_error_m"] == pytest.approx(0.03)


def test_online_summary_splits_a_hands_gestures_at_the_nth_confirmation() -> None:
    from lab.evaluate.accuracy import RayPoints, markdown, online_summary, window_mean

    gestures = plan(["T1", "T2"], ["dominant", "non_dominant"], "right", rounds=3)
    truth = np.array([0.2, 0.3, 0.0])
    samples = {}
    for g in gestures:  # the miss shrinks along each hand's session: 6, 5, 4, ... cm
        miss = 0.01 * (6 - (g.index % 6))
        pts = [truth + np.array([miss, 0.0, 0.0]), truth + np.array([miss, 0.002, 0.0])]
        raw = RayPoints(raw_point=truth + np.array([0.07, 0.0, 0.0]))  # 7 cm uncorrected
        samples[("deixis", g.index)] = [
            Sample(i, p, truth, p, truth, raw) for i, p in enumerate(pts)
        ]
    mean_point, mean_truth = window_mean(samples[("deixis", 0)])  # type: ignore[misc]
    assert mean_point == pytest.approx([0.26, 0.301]) and mean_truth == pytest.approx([0.2, 0.3])
    confirmed = {g.index for g in gestures if g.index != 7}  # one left-hand window went short
    out = online_summary(gestures, samples, confirmed, split=2)
    dom = out["dominant"]
    assert out["split"] == 2 and dom["confirmations"] == 6 and dom["side"] == "right"
    assert [r["confirmations_before"] for r in dom["sequence"]] == [0, 1, 2, 3, 4, 5]
    assert dom["gestures_before"] == 2 and dom["gestures_after"] == 4
    assert dom["mean_error_before_m"] == pytest.approx(np.mean([0.06, 0.05]), abs=2e-4)
    assert dom["mean_error_after_m"] == pytest.approx(np.mean([0.04, 0.03, 0.02, 0.01]), abs=2e-4)
    assert dom["sequence"][0]["window_miss_m"] == pytest.approx(np.hypot(0.06, 0.001))
    nd = out["non_dominant"]
    assert [r["confirmations_before"] for r in nd["sequence"]] == [0, 1, 1, 2, 3, 4]
    assert nd["confirmations"] == 5 and nd["gestures_after"] == 3
    assert dom["sequence"][3]["uncorrected_error_m"] == pytest.approx(0.07)
    assert dom["uncorrected_error_after_m"] == pytest.approx(0.07)
    base = results(
        gestures, {**samples, **{("reference", k): v for (_, k), v in samples.items()}}, 2, MODES
    )
    text = markdown({**base, "online_correction": out}, MODES)
    assert "## deixis with the online correction" in text and "| dominant (right) | 6 |" in text
