"""The simulated operator: kinematics, script phases, aiming and true-ray accuracy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.sim.operator import OperatorModel, min_jerk
from services.sim.scene import aim_point_workplane, ray_plane_hit
from settings.sim import OperatorConfig, ScriptConfig, ScriptStep, SimConfig

UP = np.array([0.0, 0.0, 1.0])


def _hold_times(model: OperatorModel, per_gesture: int = 8, passes: int = 1) -> list[float]:
    """Sample times spread over every holding phase of the first passes of the script."""
    op = model.op
    out = []
    for k in range(passes):
        for step in model.steps:
            start = k * model.period + step.start + op.pause_s + op.raise_s + op.settle_s
            out += list(np.linspace(start + 0.05, start + step.hold_s - 0.05, per_gesture))
    return out


def _true_ray_error(model: OperatorModel, t: float) -> tuple[str, float]:
    pose = model.pose_at(t)
    assert pose.hand is not None and pose.aimed_point is not None
    j = pose.joints
    hit = ray_plane_hit(j[f"{pose.hand}_shoulder"], j[f"{pose.hand}_wrist"], UP, 0.0)
    assert hit is not None
    return pose.hand, float(np.linalg.norm(hit - pose.aimed_point))


def test_min_jerk_profile() -> None:
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == 1.0 and min_jerk(0.5) == pytest.approx(0.5)
    xs = np.linspace(0, 1, 50)
    assert np.all(np.diff([min_jerk(x) for x in xs]) >= 0)


def test_pose_is_deterministic_and_random_access() -> None:
    a, b = OperatorModel(SimConfig(seed=3)), OperatorModel(SimConfig(seed=3))
    times = [7.3, 0.2, 55.1, 7.3]
    for t in times:
        pa, pb = a.pose_at(t), b.pose_at(t)
        assert all(np.array_equal(pa.joints[k], pb.joints[k]) for k in pa.joints)
    c = OperatorModel(SimConfig(seed=4))
    t = _hold_times(a)[3]
    assert not np.allclose(a.pose_at(t).joints["right_wrist"], c.pose_at(t).joints["right_wrist"])


def test_bone_lengths_constant_over_the_script() -> None:
    model = OperatorModel(SimConfig())
    b = model.body
    for t in np.arange(0.0, model.period, 0.37):
        j = model.pose_at(float(t)).joints
        for side in ("left", "right"):
            up = np.linalg.norm(j[f"{side}_elbow"] - j[f"{side}_shoulder"])
            fore = np.linalg.norm(j[f"{side}_wrist"] - j[f"{side}_elbow"])
            hand = np.linalg.norm(j[f"{side}_index_tip"] - j[f"{side}_wrist"])
            assert up == pytest.approx(b.upper_arm, abs=1e-6)
            assert fore == pytest.approx(b.forearm, abs=1e-6)
            assert hand == pytest.approx(b.hand, abs=1e-6)


def test_script_phases_in_order() -> None:
    model = OperatorModel(SimConfig())
    step = model.steps[0]
    phases = [model.pose_at(float(t)).phase for t in np.arange(0, step.length, 0.02)]
    order = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert order == ["rest", "raising", "settling", "holding", "lowering", "rest"][: len(order)]
    assert order[:5] == ["rest", "raising", "settling", "holding", "lowering"]
    rest = model.pose_at(0.1)
    assert rest.hand is None and rest.gesture_index == -1 and rest.aimed_target is None
    hold = model.pose_at(step.start + 2.5)
    assert hold.phase == "holding" and hold.hand == "right" and hold.aimed_target == "T1"
    assert hold.gesture_index == 0


def test_elbow_stays_below_and_outside_the_shoulder_wrist_line() -> None:
    model = OperatorModel(SimConfig())
    for t in _hold_times(model, 1):
        pose = model.pose_at(t)
        j, side = pose.joints, pose.hand
        s, e, w = j[f"{side}_shoulder"], j[f"{side}_elbow"], j[f"{side}_wrist"]
        u = (w - s) / np.linalg.norm(w - s)
        off = (e - s) - float((e - s) @ u) * u
        assert off[2] < 0  # elbow hangs below the line


def test_fingertip_on_eye_target_line_for_pure_eye_model() -> None:
    op = OperatorConfig(
        eye_weight=1.0, aim_sigma_m=0.0, tremor_m=0.0, drift_m=0.0, settle_offset_m=0.0
    )
    model = OperatorModel(SimConfig(operator=op))
    for step in model.steps[:10]:
        t = step.start + op.pause_s + op.raise_s + op.settle_s + 1.0
        pose = model.pose_at(t)
        eye = pose.joints["right_eye"]
        tip = pose.joints["right_index_tip"]
        target = aim_point_workplane(model.config, step.target)
        d = (target - eye) / np.linalg.norm(target - eye)
        miss = np.linalg.norm((tip - eye) - float((tip - eye) @ d) * d)
        assert miss < 2e-3, (step.target, miss)


def test_true_ray_accuracy_per_hand() -> None:
    model = OperatorModel(SimConfig())
    errors: dict[str, list[float]] = {"right": [], "left": []}
    # Each pass draws new per-gesture aim errors: 3 passes = 30 gestures per hand.
    for t in _hold_times(model, per_gesture=6, passes=3):
        hand, err = _true_ray_error(model, t)
        errors[hand].append(err)
    dom, non = np.mean(errors["right"]), np.mean(errors["left"])
    print(
        f"\ntrue shoulder->wrist ray error over the default script: dominant (right) "
        f"{100 * dom:.1f} cm (max {100 * max(errors['right']):.1f}), non-dominant (left) "
        f"{100 * non:.1f} cm (max {100 * max(errors['left']):.1f})"
    )
    assert float(np.percentile(errors["right"], 95)) < 0.10
    # The operator's own miss (about 2.8 and 4.4 cm). Measured through depth, the reference
    # mode lands at the paper's 3.0-3.3 and 6.4-6.7 cm (services/camera/README.md).
    assert 0.02 < dom < 0.045
    assert dom < non < 0.09


def test_pure_eye_fingertip_model_misses_more() -> None:
    """With the fingertip exactly on the eye->target line the arm line overshoots (Herbort &
    Kunde): report how much, so tuning the eye weight is an informed choice."""
    pure = OperatorModel(SimConfig(operator=OperatorConfig(eye_weight=1.0)))
    default = OperatorModel(SimConfig())
    times = [t for t in _hold_times(default, 3) if default.pose_at(t).hand == "right"]
    e_pure = np.mean([_true_ray_error(pure, t)[1] for t in times])
    e_default = np.mean([_true_ray_error(default, t)[1] for t in times])
    print(f"\npure eye->fingertip: {100 * e_pure:.1f} cm, default blend {100 * e_default:.1f} cm")
    assert e_pure > e_default


def test_arm_ray_model_hits_the_target() -> None:
    op = OperatorConfig(
        aim_model="arm_ray", aim_sigma_m=0.0, tremor_m=0.0, drift_m=0.0, settle_offset_m=0.0
    )
    model = OperatorModel(SimConfig(operator=op))
    for t in _hold_times(model, 1)[:10]:
        assert _true_ray_error(model, t)[1] < 1e-3


def test_left_handed_operator_points_with_left_hand() -> None:
    cfg = SimConfig(operator=OperatorConfig(handedness="left"))
    model = OperatorModel(cfg)
    assert cfg.operator.resolved_dominant_eye() == "left"
    first = model.steps[0]
    pose = model.pose_at(first.start + 2.5)
    assert pose.hand == "left" and pose.phase == "holding"
    j = pose.joints
    # The pointing (left) wrist is raised over the table, the right one hangs by the hip.
    assert j["left_wrist"][1] < j["right_wrist"][1] - 0.2
    second_half = model.steps[10]
    assert model.pose_at(second_half.start + 2.5).hand == "right"


def test_explicit_hand_and_object_target() -> None:
    script = ScriptConfig(steps=[ScriptStep(target="bolt_b1", hand="left", hold_s=1.0)], loop=False)
    model = OperatorModel(SimConfig(script=script))
    op = model.op
    t = op.pause_s + op.raise_s + op.settle_s + 0.5
    pose = model.pose_at(t)
    assert pose.hand == "left" and pose.aimed_target == "bolt_b1"
    assert model.pose_at(model.period + 5.0).phase == "rest"  # no loop: rests afterwards


def test_tremor_is_physiological_size() -> None:
    op = OperatorConfig(settle_offset_m=0.0, drift_m=0.0)
    model = OperatorModel(SimConfig(operator=op))
    step = model.steps[0]
    t0 = step.start + op.pause_s + op.raise_s + op.settle_s
    tips = np.array([model.pose_at(t0 + k / 120).joints["right_index_tip"] for k in range(240)])
    rms = math.sqrt(float(np.mean(np.sum((tips - tips.mean(axis=0)) ** 2, axis=1))))
    assert 0.001 < rms < 0.006
