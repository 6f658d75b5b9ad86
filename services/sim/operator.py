"""The simulated person: a standing operator who points at targets by a script.

Kinematics are built from body height (Drillis & Contini segment ratios). Pointing follows
Herbort & Kunde: the fingertip is put on the line from the sighting eye to the target, so the
shoulder->wrist line that a vision system extrapolates misses the target by some centimetres.
Everything is a pure function of (config, t), so any frame can be rendered in any order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np
from numpy.typing import NDArray

from schemas.sim import GesturePhase
from services.sim.hand import HandShape, hand_shape
from services.sim.scene import aim_point_workplane
from settings.base import Hand, HandChoice, Rgb
from settings.sim import BystanderConfig, OperatorConfig, SimConfig

F64 = NDArray[np.float64]
UP = np.array([0.0, 0.0, 1.0])
DOWN = -UP
_RAISE_LIFT_M = 0.2  # peak height of the raise/lower arc above the straight path


@dataclass(frozen=True)
class Body:
    """Segment lengths and limb radii of one person (metres)."""

    height: float
    floor_z: float
    upper_arm: float
    forearm: float
    hand: float
    shoulder_half: float
    hip_half: float
    thigh: float
    shin: float

    @property
    def arm_chain(self) -> float:
        """Forearm plus hand: the distal link when the wrist is held straight."""
        return self.forearm + self.hand

    @classmethod
    def of(cls, height: float, floor_z: float, op: OperatorConfig | None = None) -> Body:
        """Anthropometric body for a height; explicit operator lengths override the ratios."""

        def pick(value: float | None, ratio: float) -> float:
            return value if value is not None else ratio * height

        return cls(
            height=height,
            floor_z=floor_z,
            upper_arm=pick(op.upper_arm_m if op else None, 0.186),
            forearm=pick(op.forearm_m if op else None, 0.146),
            hand=pick(op.hand_m if op else None, 0.108),
            shoulder_half=pick(op.shoulder_width_m if op else None, 0.20) / 2.0,
            hip_half=0.052 * height,
            thigh=0.245 * height,
            shin=0.246 * height,
        )


@dataclass(frozen=True)
class Palette:
    """Clothing and skin colours (RGB 0-255) for the renderer."""

    shirt: Rgb
    trousers: Rgb
    skin: Rgb
    hair: Rgb


@dataclass(frozen=True)
class PersonPose:
    """One instant of a person: world-frame joints, body orientation and gesture state."""

    joints: dict[str, F64]
    torso_rotation: F64  # columns: right, forward, up of the (leaned) upper body
    head_rotation: F64  # columns: right, forward, up of the head
    body: Body
    palette: Palette
    phase: GesturePhase = "rest"
    hand: Hand | None = None
    gesture_index: int = -1
    aimed_target: str | None = None
    aimed_point: F64 | None = None
    #: How far each hand's index finger is extended, 0 (loose fist) to 1 (pointing); rendering
    #: and the fingertip truth only: the joints do not depend on it.
    index_extension: dict[str, float] = field(default_factory=dict)

    @cached_property
    def hands(self) -> dict[str, HandShape]:
        """Both hands' palm, fingers and rendered index fingertip (world frame), built once
        for the renderer and the truth."""
        out: dict[str, HandShape] = {}
        for side, sign in (("right", 1.0), ("left", -1.0)):
            out[side] = hand_shape(
                self.joints[f"{side}_wrist"],
                self.joints[f"{side}_index_tip"],
                sign * self.torso_rotation[:, 0],
                side == "right",
                self.index_extension.get(side, 0.0),
            )
        return out


#: Kept as an alias: the operator is the person whose gesture state matters.
OperatorPose = PersonPose


def min_jerk(x: float) -> float:
    """Minimum-jerk position profile on [0, 1] (Flash & Hogan), the shape of reaching moves."""
    x = min(max(x, 0.0), 1.0)
    return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)


def _unit(v: F64) -> F64:
    n = float(np.linalg.norm(v))
    out: F64 = v / n if n > 1e-12 else v
    return out


def _rot_x(a: float) -> F64:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(a: float) -> F64:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def body_rotation(facing_deg: float) -> F64:
    """Columns right, forward, up; facing 0 looks along -y (toward the camera)."""
    a = math.radians(facing_deg)
    fwd = np.array([math.sin(a), -math.cos(a), 0.0])
    right = np.cross(fwd, UP)
    return np.stack([right, fwd, UP], axis=1)


def solve_two_link(root: F64, goal: F64, l1: float, l2: float, pole: F64) -> tuple[F64, F64]:
    """Middle joint and reachable end of a 2-link chain, bending toward ``pole``.

    Unreachable goals are clamped onto the reachable shell along the root->goal direction.
    """
    v = goal - root
    dist = float(np.linalg.norm(v))
    u = v / dist if dist > 1e-9 else np.array([0.0, 0.0, -1.0])
    dist = min(max(dist, abs(l1 - l2) + 1e-6), l1 + l2 - 1e-6)
    cos_a = (l1 * l1 + dist * dist - l2 * l2) / (2.0 * l1 * dist)
    sin_a = math.sqrt(max(0.0, 1.0 - cos_a * cos_a))
    perp = pole - float(pole @ u) * u
    if float(np.linalg.norm(perp)) < 1e-9:
        perp = np.cross(u, UP) if abs(float(u @ UP)) < 0.99 else np.array([1.0, 0.0, 0.0])
    perp = _unit(perp)
    mid = root + l1 * (cos_a * u + sin_a * perp)
    end = root + dist * u
    return mid, end


@dataclass(frozen=True)
class ArmState:
    """Where an arm's wrist goes, how the elbow bends and how the hand is held."""

    wrist: F64
    pole: F64
    wrist_flex: float  # radians; hand bent from the forearm line toward gravity


@dataclass(frozen=True)
class _Frame:
    """Upper-body anchor points of a person at one instant."""

    pelvis: F64
    torso: F64
    shoulders: dict[Hand, F64]
    right: F64


class Skeleton:
    """Builds a person's joints from stance, lean, gaze and arm states."""

    def __init__(
        self,
        body: Body,
        palette: Palette,
        rest_flex_deg: float = 55.0,
        rest_back_deg: float = 6.0,
        rest_wrist_flex_deg: float = 35.0,
    ) -> None:
        self.body = body
        self.palette = palette
        self.rest_flex = math.radians(rest_flex_deg)
        self.rest_back = math.radians(rest_back_deg)
        self.rest_wrist_flex = math.radians(rest_wrist_flex_deg)

    def frame(self, feet: F64, facing_deg: float, lean: float) -> _Frame:
        """Pelvis, leaned torso rotation and shoulder joints."""
        h = self.body.height
        rb = body_rotation(facing_deg)
        torso = rb @ _rot_x(-lean)
        pelvis = feet + np.array([0.0, 0.0, 0.53 * h])
        shoulders: dict[Hand, F64] = {
            "right": pelvis + torso @ np.array([self.body.shoulder_half, 0.0, 0.28 * h]),
            "left": pelvis + torso @ np.array([-self.body.shoulder_half, 0.0, 0.28 * h]),
        }
        return _Frame(pelvis=pelvis, torso=torso, shoulders=shoulders, right=rb[:, 0])

    def head_rotation(self, fr: _Frame, gaze: F64) -> F64:
        """Head turned most of the way toward the gaze point (the eyes do the rest)."""
        pivot = self.head_pivot(fr)
        g = fr.torso.T @ _unit(gaze - pivot)
        yaw = math.atan2(-g[0], g[1])
        pitch = math.atan2(g[2], math.hypot(g[0], g[1]))
        yaw = max(-1.2, min(1.2, 0.8 * yaw))
        pitch = max(-0.9, min(0.5, 0.75 * pitch))
        out: F64 = fr.torso @ _rot_z(yaw) @ _rot_x(pitch)
        return out

    def head_pivot(self, fr: _Frame) -> F64:
        out: F64 = fr.pelvis + fr.torso @ np.array([0.0, 0.005, 0.355 * self.body.height])
        return out

    def eyes(self, fr: _Frame, head: F64) -> dict[Hand, F64]:
        """Eye centres for a head orientation (the sighting eye anchors the aim line)."""
        pivot = self.head_pivot(fr)
        up = 0.05 * self.body.height
        return {
            "right": pivot + head @ np.array([0.032, 0.085, up]),
            "left": pivot + head @ np.array([-0.032, 0.085, up]),
        }

    def rest_arm(self, fr: _Frame, side: Hand, swing: float = 0.0) -> ArmState:
        """Arm hanging relaxed, elbow a little flexed so the hand is in front of the thigh."""
        b = self.body
        fwd = np.cross(UP, fr.right)
        sign = 1.0 if side == "right" else -1.0
        out = sign * fr.right
        back = self.rest_back - swing
        d_up = _unit(DOWN * math.cos(back) - fwd * math.sin(back) + 0.08 * out)
        fore = back - self.rest_flex
        d_fore = _unit(DOWN * math.cos(fore) - fwd * math.sin(fore) + 0.05 * out)
        s = fr.shoulders[side]
        elbow = s + b.upper_arm * d_up
        wrist = elbow + b.forearm * d_fore
        return ArmState(wrist=wrist, pole=elbow - s, wrist_flex=self.rest_wrist_flex)

    def build(
        self,
        feet: F64,
        facing_deg: float,
        lean: float,
        gaze: F64,
        arms: dict[Hand, ArmState],
        leg_swing: float = 0.0,
    ) -> tuple[dict[str, F64], F64, F64]:
        """All joints (world) plus torso and head rotations."""
        b = self.body
        h = b.height
        fr = self.frame(feet, facing_deg, lean)
        rb = body_rotation(facing_deg)
        head = self.head_rotation(fr, gaze)
        pivot = self.head_pivot(fr)
        j: dict[str, F64] = {}
        j["pelvis"] = fr.pelvis
        j["neck"] = fr.pelvis + fr.torso @ np.array([0.0, -0.01, 0.315 * h])
        j["head_pivot"] = pivot
        j["head_centre"] = pivot + head @ np.array([0.0, 0.01, 0.05 * h])
        j["head_top"] = pivot + head @ np.array([0.0, 0.0, 0.115 * h + 0.01])
        eyes = self.eyes(fr, head)
        j["right_eye"], j["left_eye"] = eyes["right"], eyes["left"]
        j["nose"] = pivot + head @ np.array([0.0, 0.105, 0.03 * h])
        j["right_ear"] = pivot + head @ np.array([0.075, -0.005, 0.045 * h])
        j["left_ear"] = pivot + head @ np.array([-0.075, -0.005, 0.045 * h])
        for side, sign in (("right", 1.0), ("left", -1.0)):
            hip = fr.pelvis + rb @ np.array([sign * b.hip_half, 0.0, 0.0])
            swing = leg_swing * sign
            d_thigh = _unit(rb @ np.array([0.0, math.sin(swing), -math.cos(swing)]))
            knee = hip + b.thigh * d_thigh
            d_shin = _unit(rb @ np.array([0.0, math.sin(swing) * 0.6, -1.0]))
            j[f"{side}_hip"], j[f"{side}_knee"] = hip, knee
            j[f"{side}_ankle"] = knee + b.shin * d_shin
        for side in ("right", "left"):
            hs: Hand = "right" if side == "right" else "left"
            arm = arms[hs]
            s = fr.shoulders[hs]
            elbow, wrist = solve_two_link(s, arm.wrist, b.upper_arm, b.forearm, arm.pole)
            d_fore = _unit(wrist - elbow)
            perp = DOWN - float(DOWN @ d_fore) * d_fore
            if float(np.linalg.norm(perp)) > 1e-6 and arm.wrist_flex > 0:
                d_hand = _unit(
                    d_fore * math.cos(arm.wrist_flex) + _unit(perp) * math.sin(arm.wrist_flex)
                )
            else:
                d_hand = d_fore
            j[f"{side}_shoulder"], j[f"{side}_elbow"], j[f"{side}_wrist"] = s, elbow, wrist
            j[f"{side}_knuckle"] = wrist + 0.5 * b.hand * d_hand
            j[f"{side}_index_tip"] = wrist + b.hand * d_hand
        return j, fr.torso, head


@dataclass(frozen=True)
class _Step:
    index: int
    target: str
    hand: Hand
    hold_s: float
    start: float  # start of this step's cycle within one pass of the script
    length: float


@dataclass(frozen=True)
class _Aim:
    """The solved pointing posture of one gesture occurrence (all world frame)."""

    target: F64  # the target named by the script
    aimed: F64  # where this gesture really aims (target + personal error)
    wrist: F64
    pole: F64
    fingertip: F64
    wrist_gain: float  # wrist displacement per fingertip displacement
    settle: F64  # fingertip offset at the end of raising
    tremor_f: F64  # (2, 3, K) frequencies: physiological, drift
    tremor_p: F64  # phases
    tremor_a: F64  # (2,) per-sinusoid amplitudes


def _sinusoids(t: float, freq: F64, phase: F64, amp: float) -> F64:
    out: F64 = amp * np.sin(2.0 * math.pi * freq * t + phase).sum(axis=-1)
    return out


class OperatorModel:
    """The operator of a ``SimConfig``: ``pose_at(t)`` is deterministic and random-access."""

    def __init__(self, config: SimConfig) -> None:
        self.config = config
        op = config.operator
        self.op = op
        self.body = Body.of(op.height_m, -config.table.height_m, op)
        self.skeleton = Skeleton(
            self.body,
            Palette(op.shirt_color, op.trousers_color, op.skin_color, op.hair_color),
            rest_flex_deg=op.rest_elbow_flex_deg,
            rest_back_deg=op.rest_upper_arm_back_deg,
        )
        self.feet = np.array([*op.standing_position, -config.table.height_m])
        board = config.board
        self.rest_gaze = np.array([board.width_m / 2, board.height_m / 2, 0.0])
        self.steps = self._schedule()
        self.period = sum(s.length for s in self.steps)
        self._aim_cache = lru_cache(maxsize=64)(self._solve_aim)

    # --- script timing -------------------------------------------------------------------

    def resolve_hand(self, choice: HandChoice) -> Hand:
        """Map dominant/non_dominant to the concrete side for this operator."""
        if choice == "dominant":
            return self.op.handedness
        if choice == "non_dominant":
            return "left" if self.op.handedness == "right" else "right"
        return choice

    def _schedule(self) -> list[_Step]:
        op = self.op
        steps: list[_Step] = []
        start = 0.0
        for i, s in enumerate(self.config.script.steps):
            hold = s.hold_s if s.hold_s is not None else op.hold_s
            length = op.pause_s + op.raise_s + op.settle_s + hold + op.lower_s
            steps.append(_Step(i, s.target, self.resolve_hand(s.hand), hold, start, length))
            start += length
        return steps

    def locate(self, t: float) -> tuple[int, _Step, float] | None:
        """(occurrence number, step, time since the step's cycle start) or None when done."""
        if not self.steps or t < 0:
            return None
        loop = int(t // self.period)
        if loop > 0 and not self.config.script.loop:
            return None
        tm = t - loop * self.period
        for s in self.steps:
            if tm < s.start + s.length:
                return loop * len(self.steps) + s.index, s, tm - s.start
        s = self.steps[-1]
        return loop * len(self.steps) + s.index, s, s.length

    # --- the aim of one gesture ----------------------------------------------------------

    def _solve_aim(self, occurrence: int, step_index: int) -> _Aim:
        op, cfg, b, sk = self.op, self.config, self.body, self.skeleton
        step = self.steps[step_index]
        rng = np.random.default_rng([cfg.seed, 3, occurrence])
        target = aim_point_workplane(cfg, step.target)
        dominant = step.hand == op.handedness
        fr = sk.frame(self.feet, op.facing_deg, math.radians(op.lean_deg))
        fwd = np.cross(UP, fr.right)
        outward = fr.right if step.hand == "right" else -fr.right
        err = rng.normal(0.0, 1.0, 2)
        sigma = op.aim_sigma_m if dominant else math.hypot(op.aim_sigma_m, op.non_dominant_sigma_m)
        offset = sigma * (err[0] * fr.right + err[1] * fwd)
        if not dominant:
            bias_lat, bias_fwd = op.non_dominant_bias_m
            offset = offset + bias_lat * outward + bias_fwd * fwd
        offset[2] = 0.0
        aimed = target + offset

        s = fr.shoulders[step.hand]
        bend = math.radians(op.elbow_bend_deg)
        pole = DOWN + op.elbow_outward * outward
        if op.aim_model == "arm_ray":
            reach_w = math.sqrt(
                b.upper_arm**2 + b.forearm**2 + 2 * b.upper_arm * b.forearm * math.cos(bend)
            )
            wrist_goal = s + reach_w * _unit(aimed - s)
            elbow, wrist = solve_two_link(s, wrist_goal, b.upper_arm, b.forearm, pole)
            tip = wrist + b.hand * _unit(wrist - elbow)
        else:
            head = sk.head_rotation(fr, target)
            eye = sk.eyes(fr, head)[op.resolved_dominant_eye()]
            origin = op.eye_weight * eye + (1.0 - op.eye_weight) * s
            l2 = b.arm_chain
            reach = math.sqrt(b.upper_arm**2 + l2**2 + 2 * b.upper_arm * l2 * math.cos(bend))
            d = _unit(aimed - origin)
            # Fingertip on the origin->target line at arm's reach from the shoulder.
            w = origin - s
            bq = float(d @ w)
            cq = float(w @ w) - reach * reach
            disc = bq * bq - cq
            along = -bq + math.sqrt(disc) if disc >= 0 else -bq
            along = min(along, float(np.linalg.norm(aimed - origin)) - op.fingertip_standoff_m)
            along = max(along, 0.05)
            tip_goal = origin + along * d
            elbow, tip = solve_two_link(s, tip_goal, b.upper_arm, l2, pole)
            wrist = elbow + b.forearm * _unit(tip - elbow)
        gain = float(np.linalg.norm(wrist - s)) / max(float(np.linalg.norm(tip - s)), 1e-6)

        settle = op.settle_offset_m * _unit(rng.normal(0.0, 1.0, 3))
        settle[2] = abs(settle[2])  # the hand arrives from above, never through the table
        k = 3
        f_phys = rng.uniform(op.tremor_hz[0], op.tremor_hz[1], (3, k))
        f_drift = op.drift_hz * rng.uniform(0.5, 1.5, (3, k))
        phases = rng.uniform(0.0, 2.0 * math.pi, (2, 3, k))
        scale = 1.0 if dominant else op.non_dominant_tremor_scale
        amp = math.sqrt(2.0 / (3.0 * k))
        return _Aim(
            target=target,
            aimed=aimed,
            wrist=wrist,
            pole=elbow - s,
            fingertip=tip,
            wrist_gain=gain,
            settle=settle,
            tremor_f=np.stack([f_phys, f_drift]),
            tremor_p=phases,
            tremor_a=np.array([op.tremor_m * amp * scale, op.drift_m * amp * scale]),
        )

    def _fingertip_offset(self, aim: _Aim, since_raise: float, t: float) -> F64:
        """Settling residual plus physiological tremor and slow drift, at the fingertip."""
        decay = math.exp(-max(since_raise, 0.0) / self.op.settle_tau_s)
        tremor = _sinusoids(t, aim.tremor_f[0], aim.tremor_p[0], float(aim.tremor_a[0]))
        drift = _sinusoids(t, aim.tremor_f[1], aim.tremor_p[1], float(aim.tremor_a[1]))
        out: F64 = aim.settle * decay + tremor + drift
        return out

    # --- the pose ------------------------------------------------------------------------

    def pose_at(self, t: float) -> PersonPose:
        """Joints (world frame) and gesture state at time t seconds since the script began."""
        op, sk = self.op, self.skeleton
        where = self.locate(t)
        phase: GesturePhase = "rest"
        progress = 0.0
        aim: _Aim | None = None
        step: _Step | None = None
        offset = np.zeros(3)
        if where is not None:
            occurrence, step, tau = where
            tau -= op.pause_s
            if tau >= 0:
                aim = self._aim_cache(occurrence, step.index)
                t_hold_end = op.raise_s + op.settle_s + step.hold_s
                if tau < op.raise_s:
                    phase, progress = "raising", min_jerk(tau / op.raise_s)
                    offset = progress * self._fingertip_offset(aim, 0.0, t)
                elif tau < op.raise_s + op.settle_s:
                    phase, progress = "settling", 1.0
                    offset = self._fingertip_offset(aim, tau - op.raise_s, t)
                elif tau < t_hold_end:
                    phase, progress = "holding", 1.0
                    offset = self._fingertip_offset(aim, tau - op.raise_s, t)
                elif tau < t_hold_end + op.lower_s:
                    phase = "lowering"
                    progress = 1.0 - min_jerk((tau - t_hold_end) / op.lower_s)
                    t_end = t - (tau - t_hold_end)
                    offset = progress * self._fingertip_offset(aim, t_hold_end - op.raise_s, t_end)
                else:
                    aim = None
        lean = math.radians(op.lean_deg) * progress
        fr = sk.frame(self.feet, op.facing_deg, lean)
        arms: dict[Hand, ArmState] = {
            "right": sk.rest_arm(fr, "right"),
            "left": sk.rest_arm(fr, "left"),
        }
        gaze = self.rest_gaze
        hand: Hand | None = None
        if aim is not None and step is not None:
            hand = step.hand
            gaze = (1.0 - progress) * self.rest_gaze + progress * aim.target
            rest = arms[hand]
            goal = aim.wrist + aim.wrist_gain * offset
            # Straight-line blend lifted into an arc, so the hand clears the table edge.
            lift = _RAISE_LIFT_M * math.sin(math.pi * progress) * UP
            wrist = (1.0 - progress) * rest.wrist + progress * goal + lift
            pole = _unit((1.0 - progress) * _unit(rest.pole) + progress * _unit(aim.pole))
            arms[hand] = ArmState(wrist, pole, (1.0 - progress) ** 3 * rest.wrist_flex)
        joints, torso, head = sk.build(self.feet, op.facing_deg, lean, gaze, arms)
        if aim is None or step is None:
            return PersonPose(joints, torso, head, self.body, sk.palette)
        return PersonPose(
            joints,
            torso,
            head,
            self.body,
            sk.palette,
            phase=phase,
            hand=hand,
            gesture_index=step.index,
            aimed_target=step.target,
            aimed_point=aim.target,
            index_extension={step.hand: progress},
        )


class BystanderModel:
    """A person walking back and forth behind the operator, arms and legs swinging."""

    def __init__(self, config: BystanderConfig, floor_z: float) -> None:
        self.config = config
        self.body = Body.of(config.height_m, floor_z)
        self.skeleton = Skeleton(
            self.body,
            Palette(config.shirt_color, config.trousers_color, (200, 160, 130), (30, 25, 20)),
            rest_flex_deg=15.0,
            rest_back_deg=0.0,
            rest_wrist_flex_deg=5.0,
        )
        self.floor_z = floor_z

    def pose_at(self, t: float) -> PersonPose:
        c = self.config
        x0, x1 = c.x_range
        span = max(x1 - x0, 1e-6)
        s = (t * c.speed_mps) % (2.0 * span)
        going = s < span
        x = x0 + s if going else x1 - (s - span)
        facing = 90.0 if going else -90.0
        feet = np.array([x, c.path_y_m, self.floor_z])
        stride_hz = c.speed_mps / 1.4
        phase = 2.0 * math.pi * stride_hz * t
        swing = 0.35 * math.sin(phase)
        sk = self.skeleton
        fr = sk.frame(feet, facing, 0.0)
        arms: dict[Hand, ArmState] = {
            "right": sk.rest_arm(fr, "right", swing=-0.5 * swing),
            "left": sk.rest_arm(fr, "left", swing=0.5 * swing),
        }
        gaze = feet + np.cross(UP, fr.right) * 3.0 + np.array([0.0, 0.0, 1.5])
        joints, torso, head = sk.build(feet, facing, 0.0, gaze, arms, leg_swing=swing)
        return PersonPose(joints, torso, head, self.body, sk.palette)
