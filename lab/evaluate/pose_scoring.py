"""Scoring a pose backend's persons against the simulation's keypoint truth (pure).

Per frame, the detected person that is the operator is chosen first (`match_operator`), by a
distance that ignores keypoint names, so a person whose left and right are swapped is still
the operator and the bystander is never taken for them. Then, for every keypoint that both
the backend's layout and the truth have:
- detection rate: frames where the truth says the keypoint is in view and unoccluded, and the
  operator's person has it;
- pixel error (median, p95) over those detections;
- left/right swap: a detected `left_X` nearer the true `right_X` than the true `left_X` (and
  the reverse), over every detection of a paired keypoint.
The same figures come per gesture phase (the truth's `phase`) and per arm role (the pointing
arm and the other one, while a hand points). Layout keypoints the truth lacks are counted only
for how often the backend gives them: they cannot be scored.
"""

from __future__ import annotations

import itertools
import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from schemas.pose import Person2D
from schemas.sim import GesturePhase, SimTruth

PHASES: tuple[GesturePhase, ...] = ("rest", "raising", "settling", "holding", "lowering")
#: Joints of an arm, by role name, as the layouts spell them after `left_`/`right_`.
ARM_JOINTS: tuple[str, ...] = ("shoulder", "elbow", "wrist", "index")
ROLES = ("pointing", "other")
#: A person is the operator only if the median distance from its keypoints to the operator's
#: nearest true keypoints is within this share of the operator's true box diagonal.
MATCH_GATE = 0.15
MATCH_GATE_MIN_PX = 20.0

UV = tuple[float, float]


def mirror(name: str) -> str | None:
    """`left_X` <-> `right_X`; None for a keypoint without a side (nose)."""
    for a, b in (("left_", "right_"), ("right_", "left_")):
        if name.startswith(a):
            return b + name[len(a) :]
    return None


@dataclass(frozen=True)
class PersonTruth:
    """One simulated person's keypoints (pixels; every projected one) and which are in view."""

    keypoints: Mapping[str, UV]
    visible: Mapping[str, bool]


@dataclass(frozen=True)
class FrameTruth:
    """What scoring needs of a frame's truth: the operator, the gesture state, the others."""

    operator: PersonTruth
    phase: GesturePhase
    hand: str | None = None
    others: Sequence[PersonTruth] = ()

    @classmethod
    def of(cls, truth: SimTruth) -> FrameTruth:
        """From the wire form (`schemas.sim.SimTruth`): its keypoints and fingertips; bystanders
        list only their visible points."""
        points = {**truth.keypoints, **truth.fingertips}
        op = PersonTruth({k: (p.u, p.v) for k, p in points.items()}, dict(truth.visible))
        others = [
            PersonTruth({k: (p.u, p.v) for k, p in b.items()}, {k: True for k in b})
            for b in truth.bystanders
        ]
        return cls(op, truth.phase, truth.hand, others)


def detected_points(person: Person2D) -> dict[str, UV]:
    return {k: (p.u, p.v) for k, p in person.keypoints.items()}


def person_distance(points: Mapping[str, UV], truth: PersonTruth) -> float:
    """Median distance (px) from each detected keypoint to the person's nearest true keypoint,
    whatever its name: swapped sides and definition gaps barely change it."""
    if not points or not truth.keypoints:
        return math.inf
    true = np.array(list(truth.keypoints.values()), dtype=np.float64)
    det = np.array(list(points.values()), dtype=np.float64)
    d = np.linalg.norm(det[:, None, :] - true[None, :, :], axis=2).min(axis=1)
    return float(np.median(d))


def _gate_px(truth: PersonTruth) -> float:
    pts = [uv for k, uv in truth.keypoints.items() if truth.visible.get(k, False)]
    if len(pts) < 2:
        pts = list(truth.keypoints.values())
    if not pts:
        return MATCH_GATE_MIN_PX
    arr = np.array(pts)
    diag = float(np.linalg.norm(arr.max(axis=0) - arr.min(axis=0)))
    return max(MATCH_GATE_MIN_PX, MATCH_GATE * diag)


def match_operator(truth: FrameTruth, people: Sequence[Mapping[str, UV]]) -> int | None:
    """Index of the person that is the operator: the nearest one (`person_distance`) within the
    gate and nearer the operator than any other simulated person; None when there is none."""
    gate = _gate_px(truth.operator)
    best: tuple[float, int] | None = None
    for i, points in enumerate(people):
        d = person_distance(points, truth.operator)
        if d > gate or any(person_distance(points, o) < d for o in truth.others):
            continue
        if best is None or d < best[0]:
            best = (d, i)
    return None if best is None else best[1]


@dataclass
class KeypointTally:
    """Counts behind one keypoint's figures (one phase, or all frames)."""

    visible: int = 0
    detected: int = 0
    errors: list[float] = field(default_factory=list)
    hidden: int = 0
    hidden_detected: int = 0
    swap_tested: int = 0
    swapped: int = 0

    def add(self, true: UV, seen: bool, det: UV | None, mirrored: UV | None) -> None:
        if seen:
            self.visible += 1
            if det is not None:
                self.detected += 1
                self.errors.append(math.dist(det, true))
        else:
            self.hidden += 1
            if det is not None:
                self.hidden_detected += 1
        if det is not None and mirrored is not None:
            self.swap_tested += 1
            if math.dist(det, mirrored) < math.dist(det, true):
                self.swapped += 1

    def summary(self) -> dict[str, Any]:
        errors = np.asarray(self.errors)
        return {
            "frames": self.visible,
            "detected": _rate(self.detected, self.visible),
            "median_px": _px(float(np.median(errors))) if errors.size else None,
            "p95_px": _px(float(np.percentile(errors, 95))) if errors.size else None,
            "swaps": _rate(self.swapped, self.swap_tested),
            "hidden_frames": self.hidden,
            "hidden_detected": _rate(self.hidden_detected, self.hidden),
        }


def _rate(num: int, den: int) -> float | None:
    return round(num / den, 4) if den else None


def _px(value: float) -> float:
    return round(value, 2)


@dataclass
class Group:
    """The tallies of one slice of frames (all, or one phase)."""

    frames: int = 0
    found: int = 0
    keypoints: dict[str, KeypointTally] = field(default_factory=lambda: defaultdict(KeypointTally))
    roles: dict[str, KeypointTally] = field(default_factory=lambda: defaultdict(KeypointTally))
    present: dict[str, int] = field(default_factory=lambda: defaultdict(int))

    def summary(self, scored: Sequence[str], unscored: Sequence[str]) -> dict[str, Any]:
        tested = sum(self.keypoints[k].swap_tested for k in scored)
        swapped = sum(self.keypoints[k].swapped for k in scored)
        roles: dict[str, dict[str, Any]] = {}
        for role in ROLES:
            joints = {
                j: self.roles[f"{role}_{j}"].summary()
                for j in ARM_JOINTS
                if f"{role}_{j}" in self.roles
            }
            if joints:
                roles[role] = joints
        return {
            "frames": self.frames,
            "operator_found": _rate(self.found, self.frames),
            "keypoints": {k: self.keypoints[k].summary() for k in scored},
            "swaps": _rate(swapped, tested),
            "roles": roles,
            "not_scored": {k: {"present": _rate(self.present[k], self.frames)} for k in unscored},
        }


class PoseScorer:
    """Feed `add(truth, people)` once per frame; `summary()` gives the figures.

    `layout` is the backend's keypoint names. A name the truth never has (checked per frame, so
    a truth that gains points scores them) is reported under `not_scored` with its presence.
    """

    def __init__(self, layout: Iterable[str]) -> None:
        self.layout = tuple(layout)
        self.all = Group()
        self.phases: dict[str, Group] = {p: Group() for p in PHASES}
        self.truth_names: set[str] = set()
        self.track_ids: list[int | None] = []

    def add(self, truth: FrameTruth, people: Sequence[Person2D]) -> int | None:
        """Score one frame; returns the index in `people` taken for the operator (or None)."""
        points = [detected_points(p) for p in people]
        index = match_operator(truth, points)
        det = points[index] if index is not None else {}
        self.track_ids.append(people[index].track_id if index is not None else None)
        op = truth.operator
        self.truth_names.update(op.keypoints)
        groups = (self.all, self.phases.setdefault(truth.phase, Group()))
        for g in groups:
            g.frames += 1
            g.found += index is not None
        for name in self.layout:
            true = op.keypoints.get(name)
            if true is None:
                for g in groups:
                    g.present[name] += name in det
                continue
            other = mirror(name)
            mirrored = op.keypoints.get(other) if other is not None else None
            seen = bool(op.visible.get(name, False))
            for g in groups:
                g.keypoints[name].add(true, seen, det.get(name), mirrored)
                role = self._role(name, truth.hand)
                if role is not None:
                    g.roles[role].add(true, seen, det.get(name), mirrored)
        return index

    @staticmethod
    def _role(name: str, hand: str | None) -> str | None:
        """`pointing_wrist` / `other_wrist` for arm keypoints while a hand points."""
        if hand is None:
            return None
        side, _, joint = name.partition("_")
        if joint not in ARM_JOINTS or side not in ("left", "right"):
            return None
        return f"{'pointing' if side == hand else 'other'}_{joint}"

    def track_switches(self) -> int:
        """Times the operator's track id changed between frames where the operator was found."""
        ids = [t for t in self.track_ids if t is not None]
        return sum(1 for a, b in itertools.pairwise(ids) if a != b)

    def summary(self) -> dict[str, Any]:
        scored = [k for k in self.layout if k in self.truth_names]
        unscored = [k for k in self.layout if k not in self.truth_names]
        out = self.all.summary(scored, unscored)
        out["phases"] = {p: g.summary(scored, unscored) for p, g in self.phases.items() if g.frames}
        out["track_switches"] = self.track_switches()
        return out
