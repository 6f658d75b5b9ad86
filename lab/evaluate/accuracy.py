"""The accuracy protocol, pure: which gestures, the simulated script, the sample rule, results.

The reference's protocol: every board target pointed at with the dominant hand, then with the
non-dominant hand; N localized gestured points per target and hand; error = Euclidean distance
between the ground-truth target and each point, in the camera frame and in the workplane frame.

Sample rule (simulation; `deixis evaluate accuracy` and the simulation's tuning share it):
the samples of a mode for gesture g are the first N valid PointedPoints of that mode and of g's
hand whose frame's SimTruth (same frame_seq) says phase "holding" and gesture_index g. The
truth is `SimTruth.aimed_point` (the target, camera frame) / `aimed_point_workplane`.

No I/O here: the command (accuracy_cmd.py) and the live prompts (live.py) feed messages in.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from lab.evaluate.errors import ProtocolError
from lab.evaluate.stats import ErrorStats, ratio, summarize
from schemas.pointer import PointedPoint
from schemas.sim import SimTruth
from services.pose.backends.simulated import SimulatedBackend, SimulatedPoseSettings
from services.sim.pairing import TruthPairing
from settings import Settings
from settings.base import Hand

HandRole = Literal["dominant", "non_dominant"]
ROLES: tuple[HandRole, ...] = ("dominant", "non_dominant")
#: The paper's published means for the reference method (camera frame, metres), for plots.
PAPER_REFERENCE_MEAN_M: dict[HandRole, tuple[float, float]] = {
    "dominant": (0.030, 0.033),
    "non_dominant": (0.064, 0.067),
}

Vec = np.ndarray


# --- arguments ----------------------------------------------------------------------------------


def parse_targets(text: str | None, board: Sequence[str]) -> list[str]:
    """Selected targets in board order (the protocol's order, whatever order they were given)."""
    if text is None or not text.strip():
        return list(board)
    names = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [t for t in names if t not in board]
    if unknown:
        raise ProtocolError(
            f"--targets: unknown {', '.join(unknown)}; the board has {', '.join(board)}"
        )
    if not names:
        raise ProtocolError("--targets: name at least one target")
    chosen = set(names)
    return [t for t in board if t in chosen]


def parse_hands(text: str) -> list[HandRole]:
    """`dominant`, `non_dominant` (or `non-dominant`), `both`, or a comma list; protocol order."""
    chosen: set[str] = set()
    for raw in text.split(","):
        word = raw.strip().lower().replace("-", "_")
        if not word:
            continue
        if word == "both":
            chosen.update(ROLES)
        elif word in ROLES:
            chosen.add(word)
        else:
            raise ProtocolError(
                f"--hands: unknown {raw.strip()!r}; use dominant, non_dominant or both"
            )
    if not chosen:
        raise ProtocolError("--hands: name at least one hand (dominant, non_dominant or both)")
    return [r for r in ROLES if r in chosen]


def check_samples(samples: int) -> int:
    if samples < 1:
        raise ProtocolError(f"--samples {samples}: need at least 1 point per target and hand")
    return samples


# --- the gestures and the simulated script ---------------------------------------------------


def side_of(role: HandRole, dominant: Hand) -> Hand:
    """The concrete hand of a role for an operator whose dominant hand is `dominant`."""
    if role == "dominant":
        return dominant
    return "left" if dominant == "right" else "right"


@dataclass(frozen=True, slots=True)
class Gesture:
    """One prompted (or scripted) gesture; `index` is its place in the protocol (SimTruth's
    gesture_index when the simulation plays the protocol's script)."""

    index: int
    target: str
    role: HandRole
    side: Hand


def plan(
    targets: Sequence[str], roles: Sequence[HandRole], dominant: Hand, rounds: int = 1
) -> list[Gesture]:
    """Every target with the dominant hand, then every target with the other one; `rounds`
    times over per hand (a session long enough for the online correction to learn)."""
    out: list[Gesture] = []
    for role in ROLES:
        if role not in roles:
            continue
        for _ in range(rounds):
            for target in targets:
                out.append(Gesture(len(out), target, role, side_of(role, dominant)))
    return out


def check_rounds(rounds: int) -> int:
    if not 1 <= rounds <= 20:
        raise ProtocolError(f"--rounds {rounds}: give 1..20 passes over the targets per hand")
    return rounds


def script_steps(gestures: Sequence[Gesture], hold_s: float) -> list[dict[str, Any]]:
    """`sim.script.steps` of the protocol (hands by role: the operator's handedness decides)."""
    return [{"target": g.target, "hand": g.role, "hold_s": hold_s} for g in gestures]


# --- samples ------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class RayPoints:
    """A deixis point's own geometry (camera frame, metres): its unsmoothed hit and the points
    that other rays could aim with, kept so `lab/evaluate/rays.py` can measure those rays on
    the same frames. None where the pointer published none."""

    raw_point: Vec | None = None
    shoulder: Vec | None = None
    wrist: Vec | None = None
    index_knuckle: Vec | None = None
    eye: Vec | None = None
    elbow: Vec | None = None
    eyes: Vec | None = None
    fingertip: Vec | None = None


@dataclass(frozen=True, slots=True)
class Sample:
    """One gestured point beside its ground truth; each pair in one frame (camera, workplane).
    `rays`: the deixis mode's PointedPoint geometry (None for the other modes)."""

    frame_seq: int
    point_camera: Vec
    truth_camera: Vec
    point_workplane: Vec | None
    truth_workplane: Vec | None
    rays: RayPoints | None = None

    @property
    def error_camera_m(self) -> float:
        return float(np.linalg.norm(self.point_camera - self.truth_camera))

    @property
    def error_workplane_m(self) -> float | None:
        if self.point_workplane is None or self.truth_workplane is None:
            return None
        return float(np.linalg.norm(self.point_workplane - self.truth_workplane))


def _vec(p: Any) -> Vec | None:
    return None if p is None else np.array(p.as_tuple(), dtype=float)


def sample_of(point: PointedPoint, truth_camera: Vec, truth_workplane: Vec | None) -> Sample:
    """A valid point as a sample against a truth (the caller checked validity); a deixis
    point keeps its ray geometry beside it."""
    cam = _vec(point.point)
    if cam is None:
        raise ValueError("a sample needs a valid point")
    rays = (
        RayPoints(
            _vec(point.raw_point),
            _vec(point.shoulder),
            _vec(point.wrist),
            _vec(point.index_knuckle),
            _vec(point.eye),
            _vec(point.elbow),
            _vec(point.eyes),
            _vec(point.fingertip),
        )
        if point.mode == "deixis"
        else None
    )
    wp = _vec(point.point_workplane)
    return Sample(point.frame_seq, cam, truth_camera, wp, truth_workplane, rays)


def first_n(samples: Iterable[Sample], n: int) -> list[Sample]:
    """The first n by frame: arrival order over several keys is not frame order."""
    return sorted(samples, key=lambda s: s.frame_seq)[:n]


SampleKey = tuple[str, int]  # (mode, gesture index)


class SimSampler:
    """The sample rule over a stream of SimTruth and PointedPoint messages (any order): the
    first N points of each mode per gesture, paired with their frames' truth by
    `services.sim.pairing` (truths are kept for the whole run: a few small arrays per frame).
    """

    def __init__(
        self,
        gestures: Sequence[Gesture],
        samples: int,
        modes: Sequence[str],
        max_pending: int = 2000,
    ) -> None:
        self.gestures = list(gestures)
        self.n = samples
        self.modes = list(modes)
        self._pairing = TruthPairing(self._pair, keep_truths=None, max_pending=max_pending)
        self._got: defaultdict[SampleKey, list[Sample]] = defaultdict(list)
        self.points = 0
        self.valid_points = 0

    @property
    def truths(self) -> int:
        return self._pairing.truths

    @property
    def last_truth_seq(self) -> int:
        return self._pairing.last_truth_seq

    def add_truth(self, truth: SimTruth) -> None:
        self._pairing.add_truth(truth)

    def add_point(self, point: PointedPoint) -> None:
        self.points += 1
        if not point.valid or point.mode not in self.modes:
            return
        self.valid_points += 1
        self._pairing.add_point(point)

    def _pair(self, point: PointedPoint, truth: SimTruth) -> None:
        g = truth.gesture_index
        if not 0 <= g < len(self.gestures) or point.hand != self.gestures[g].side:
            return
        truth_camera = _vec(truth.aimed_point)
        assert truth_camera is not None  # a holding truth has its aimed point
        sample = sample_of(point, truth_camera, _vec(truth.aimed_point_workplane))
        self._got[(point.mode, g)].append(sample)

    def count(self, mode: str, index: int) -> int:
        return min(self.n, len(self._got.get((mode, index), ())))

    def complete(self) -> bool:
        """Every gesture has N samples of every mode."""
        return all(self.count(m, g.index) >= self.n for g in self.gestures for m in self.modes)

    def window(self, mode: str, index: int) -> list[Sample]:
        """A gesture's first N samples of a mode (what a selection's window would rest on)."""
        return first_n(self._got.get((mode, index), ()), self.n)

    def samples(self) -> dict[SampleKey, list[Sample]]:
        return {
            (m, g.index): first_n(self._got.get((m, g.index), ()), self.n)
            for m in self.modes
            for g in self.gestures
        }


# --- results ------------------------------------------------------------------------------------


def _stats_json(samples: Sequence[Sample]) -> dict[str, Any]:
    cam = summarize(s.error_camera_m for s in samples)
    wp_errors = [e for e in (s.error_workplane_m for s in samples) if e is not None]
    wp = summarize(wp_errors)
    return {"samples": cam.samples, **cam.as_json(), **wp.as_json("workplane_")}


def _mean_vec(vecs: Sequence[Vec | None]) -> list[float] | None:
    present = [v for v in vecs if v is not None]
    if not present:
        return None
    return [float(x) for x in np.mean(np.stack(present), axis=0)]


def results(
    gestures: Sequence[Gesture],
    samples: Mapping[SampleKey, Sequence[Sample]],
    n: int,
    modes: Sequence[str],
) -> dict[str, Any]:
    """The JSON contract: per mode and hand role, the ratios, and per-target detail.

    `{mode: {role: {samples, mean_error_m, ..., workplane_mean_error_m, ...}}}`, then
    `ratio_{role}` = deixis mean / reference mean (camera frame) or None, then
    `targets: {mode: {role: {target: {...stats, truth and mean point}}}}`.
    """
    roles = [r for r in ROLES if any(g.role == r for g in gestures)]
    out: dict[str, Any] = {}
    per_target: dict[str, Any] = {}
    for mode in modes:
        out[mode] = {}
        per_target[mode] = {}
        for role in roles:
            mine = [g for g in gestures if g.role == role]
            pooled = [s for g in mine for s in samples.get((mode, g.index), ())]
            out[mode][role] = {
                **_stats_json(pooled),
                "expected_samples": n * len(mine),
                "side": mine[0].side,
            }
            per_target[mode][role] = {}
            for g in mine:  # a target pointed in several rounds: all its gestures pooled
                got = [
                    s
                    for h in mine
                    if h.target == g.target
                    for s in samples.get((mode, h.index), ())
                ]
                per_target[mode][role][g.target] = {
                    **_stats_json(got),
                    "expected_samples": n * sum(1 for h in mine if h.target == g.target),
                    "truth_camera_m": _mean_vec([s.truth_camera for s in got]),
                    "truth_workplane_m": _mean_vec([s.truth_workplane for s in got]),
                    "mean_point_camera_m": _mean_vec([s.point_camera for s in got]),
                    "mean_point_workplane_m": _mean_vec([s.point_workplane for s in got]),
                }
    for role in roles:
        ref = out.get("reference", {}).get(role, {}).get("mean_error_m")
        own = out.get("deixis", {}).get(role, {}).get("mean_error_m")
        out[f"ratio_{role}"] = ratio(own, ref)
    out["targets"] = per_target
    out["complete"] = all(len(samples.get((m, g.index), ())) >= n for m in modes for g in gestures)
    return out


#: The report's split of an online-correction session: before and after this many confirmations.
ONLINE_SPLIT = 20


def window_mean(samples: Sequence[Sample]) -> tuple[Vec, Vec] | None:
    """A gesture's window as a confirmation carries it: (mean point, truth), workplane x, y."""
    pts = [s.point_workplane for s in samples if s.point_workplane is not None]
    truths = [s.truth_workplane for s in samples if s.truth_workplane is not None]
    if not pts or not truths:
        return None
    return np.mean(np.stack(pts), axis=0)[:2], np.mean(np.stack(truths), axis=0)[:2]


def uncorrected_error(samples: Sequence[Sample]) -> float | None:
    """Mean distance of the deixis points' own unsmoothed hits (`raw_point`: before smoothing
    and before any table correction) to the truth, camera frame: what the same frames would
    have missed without the corrections."""
    errs = [
        float(np.linalg.norm(s.rays.raw_point - s.truth_camera))
        for s in samples
        if s.rays is not None and s.rays.raw_point is not None
    ]
    return float(np.mean(errs)) if errs else None


def online_summary(
    gestures: Sequence[Gesture],
    samples: Mapping[SampleKey, Sequence[Sample]],
    confirmed: Collection[int],
    split: int = ONLINE_SPLIT,
) -> dict[str, Any]:
    """Per hand role, deixis mode, in the order pointed: each gesture's error and how many
    confirmations of its hand the pointer had been sent before it (a hand's gestures come one
    after another, each confirmed at the end of its window); the mean error of the gestures
    before vs. after the `split`-th confirmation, and beside each the same frames' uncorrected
    error (`uncorrected_error`). `confirmed`: the gestures confirmed."""
    out: dict[str, Any] = {"split": split}
    for role in ROLES:
        mine = [g for g in gestures if g.role == role]
        if not mine:
            continue
        sequence = []
        sent = 0
        for g in mine:
            got = list(samples.get(("deixis", g.index), ()))
            st = _stats_json(got)
            wm = window_mean(got)
            sequence.append(
                {
                    "index": g.index,
                    "target": g.target,
                    "confirmations_before": sent,
                    "samples": st["samples"],
                    "mean_error_m": st["mean_error_m"],
                    "workplane_mean_error_m": st["workplane_mean_error_m"],
                    "uncorrected_error_m": uncorrected_error(got),
                    "window_miss_m": None if wm is None else float(np.linalg.norm(wm[0] - wm[1])),
                }
            )
            sent += g.index in confirmed

        def mean_of(rows: list[dict[str, Any]], key: str = "mean_error_m") -> float | None:
            vals = [r[key] for r in rows if r[key] is not None]
            return float(np.mean(vals)) if vals else None

        before = [r for r in sequence if r["confirmations_before"] < split]
        after = [r for r in sequence if r["confirmations_before"] >= split]
        out[role] = {
            "side": mine[0].side,
            "confirmations": sum(1 for g in mine if g.index in confirmed),
            "mean_error_before_m": mean_of(before),
            "mean_error_after_m": mean_of(after),
            "uncorrected_error_before_m": mean_of(before, "uncorrected_error_m"),
            "uncorrected_error_after_m": mean_of(after, "uncorrected_error_m"),
            "gestures_before": len(before),
            "gestures_after": len(after),
            "sequence": sequence,
        }
    return out


def relevant_settings(settings: Settings, source: str) -> dict[str, Any]:
    """What the numbers depend on: camera, pose, pointer, and (simulated) operator and noise."""
    s = settings
    out: dict[str, Any] = {
        "cell": s.cell,
        "camera": s.camera.model_dump(include={"id", "source", "width", "height", "fps"}),
        "pose": {
            "backend": s.pose.backend,
            "min_keypoint_score": s.pose.min_keypoint_score,
            **(
                {
                    "simulated": s.pose.plugin_settings(
                        SimulatedBackend, SimulatedPoseSettings
                    ).model_dump()
                }
                if s.pose.backend == "simulated"
                else {}
            ),
        },
        "pointer": s.pointer.model_dump(
            include={
                "modes",
                "filter",
                "window",
                "depth_window",
                "min_keypoint_score",
                "max_misses",
                "reference",
                "operator",
                "online_correction",
            }
        ),
    }
    if s.camera.source == "synthetic":
        out["sim"] = {
            "seed": s.sim.seed,
            "camera": s.sim.camera.model_dump(),
            "operator": s.sim.operator.model_dump(
                exclude={"shirt_color", "trousers_color", "skin_color", "hair_color"}
            ),
            "noise": s.sim.noise.model_dump(),
        }
    if source == "live":
        out["gate"] = {"window": s.snap.window, "radius_m": s.snap.radius_m}
    return out


# --- Markdown -----------------------------------------------------------------------------------


def _cm(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{value * 100:.{digits}f}"


def _ratio_text(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def markdown(summary: Mapping[str, Any], modes: Sequence[str]) -> str:
    """results.md: per hand, then per target per hand, every mode side by side (cm)."""
    from lab.evaluate.report import md_table

    roles = [r for r in ROLES if r in summary.get(modes[0], {})]
    lines = [
        "# Pointing accuracy",
        "",
        f"Source: {summary.get('source')}; {summary.get('samples_per_target')} gestured points "
        f"per target and hand; seed {summary.get('seed')}. Errors in cm: Euclidean distance "
        "between each gestured point and the target's ground truth, camera frame (as the "
        "reference reported) and workplane frame.",
        "",
        "## Per hand",
        "",
    ]
    header = ["hand", "side"]
    for m in modes:
        header += [f"{m} n", f"{m} mean", f"{m} median", f"{m} std", f"{m} p95", f"{m} wp mean"]
    header.append("ratio deixis/reference")
    rows: list[list[object]] = []
    for role in roles:
        row: list[object] = [role, summary[modes[0]][role]["side"]]
        for m in modes:
            st = summary[m][role]
            row += [
                f"{st['samples']}/{st['expected_samples']}",
                _cm(st["mean_error_m"]),
                _cm(st["median_error_m"]),
                _cm(st["std_error_m"]),
                _cm(st["p95_error_m"]),
                _cm(st["workplane_mean_error_m"]),
            ]
        row.append(_ratio_text(summary.get(f"ratio_{role}")))
        rows.append(row)
    lines += [md_table(header, rows), ""]
    for role in roles:
        lines += [f"## Per target, {role.replace('_', '-')} hand", ""]
        header = ["target", "truth x, y (cm)"]
        for m in modes:
            header += [f"{m} n", f"{m} mean", f"{m} median", f"{m} std", f"{m} p95", f"{m} wp mean"]
        rows = []
        targets = summary["targets"][modes[0]][role]
        for name in targets:
            first = targets[name]
            wp = first.get("truth_workplane_m")
            truth = "-" if wp is None else f"{wp[0] * 100:.1f}, {wp[1] * 100:.1f}"
            row = [name, truth]
            for m in modes:
                st = summary["targets"][m][role][name]
                row += [
                    f"{st['samples']}/{st['expected_samples']}",
                    _cm(st["mean_error_m"]),
                    _cm(st["median_error_m"]),
                    _cm(st["std_error_m"]),
                    _cm(st["p95_error_m"]),
                    _cm(st["workplane_mean_error_m"]),
                ]
            rows.append(row)
        lines += [md_table(header, rows), ""]
    corrected = summary.get("deixis_corrected")
    if corrected:
        lines += [
            "## deixis with a table correction (leave-one-target-out)",
            "",
            "Each target's deixis points corrected by the per-hand affine map fitted on the other "
            "targets (`--fit-correction FILE` writes the map fitted on all of them, for "
            "`pointer.correction_file`). Points and truths on the table: camera and workplane "
            "distances agree.",
            "",
        ]
        rows = []
        for role in roles:
            st = corrected.get(role, {})
            ref = summary.get("reference", {}).get(role, {})
            rows.append(
                [
                    role,
                    st.get("samples", 0),
                    _cm(st.get("mean_error_m")),
                    _cm(st.get("median_error_m")),
                    _cm(st.get("p95_error_m")),
                    _cm(ref.get("mean_error_m")),
                    _ratio_text(corrected.get(f"ratio_{role}")),
                ]
            )
        header = ["hand", "n", "mean", "median", "p95", "reference mean", "ratio to reference"]
        lines += [md_table(header, rows), ""]
    online = summary.get("online_correction")
    if online:
        split = online["split"]
        lines += [
            "## deixis with the online correction",
            "",
            f"Each target's deixis window confirmed with its truth after its hold; the pointer "
            f"learned per hand as it went. Mean error (cm) of the gestures pointed before the "
            f"{split}th confirmation of their hand and after it; beside it the same frames' "
            "unsmoothed hits without any correction.",
            "",
        ]
        header = ["hand", "confirmations", "before", "after", "uncorrected before", "after"]
        rows = [
            [
                f"{role} ({online[role]['side']})",
                online[role]["confirmations"],
                _cm(online[role]["mean_error_before_m"]),
                _cm(online[role]["mean_error_after_m"]),
                _cm(online[role]["uncorrected_error_before_m"]),
                _cm(online[role]["uncorrected_error_after_m"]),
            ]
            for role in roles
            if role in online
        ]
        lines += [md_table(header, rows), ""]
    if summary.get("rays"):
        from lab.evaluate.rays import rays_markdown

        lines += rays_markdown(summary["rays"])
    if not summary.get("complete", True):
        lines += [
            "Some targets have fewer samples than asked for (n/N above): the gesture ended, "
            "or the pipeline dropped frames, before N valid points arrived.",
            "",
        ]
    return "\n".join(lines)


def hand_stats(summary: Mapping[str, Any], mode: str, role: HandRole) -> ErrorStats | None:
    """A role's camera-frame statistics back from the JSON summary (for plots and text)."""
    st = summary.get(mode, {}).get(role)
    if st is None:
        return None
    return ErrorStats(
        st["samples"],
        st["mean_error_m"],
        st["median_error_m"],
        st["std_error_m"],
        st["p95_error_m"],
    )
