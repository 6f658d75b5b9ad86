"""The accuracy protocol on a live cell: measure the targets, then prompt the operator.

The targets' ground truth is the mean of N ArUco detections of each target's marker, taken
first with the board clear (lab/evaluate/target_truth.py). Then, for every (hand,
target) in protocol order, the operator is told on stderr where to point; collection starts
on a stable gesture of that hand (the deixis mode's last `snap.window` valid points within
`snap.radius_m` of their mean: the reference's selection test), takes N points of each mode
from the same frames, and the next prompt waits until that hand's points go invalid (arm down).

`PromptedGesture` is the pure state machine; `collect_live` is its I/O around the Zenoh node.
"""

from __future__ import annotations

import asyncio
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from lab.evaluate.accuracy import (
    Gesture,
    Sample,
    SampleKey,
    first_n,
    sample_of,
)
from lab.evaluate.cell import point_keys, pump_points
from lab.evaluate.errors import EvaluationError
from schemas.pointer import PointedPoint
from services.runtime.node import Node
from services.snap.stability import Stability, check
from settings import Settings

POLL_S = 0.2
PROGRESS_S = 1.0
REMIND_S = 5.0


class Stage(Enum):
    WAIT = "waiting for a steady gesture"
    COLLECT = "collecting"
    LOWER = "waiting for the arm to come down"
    DONE = "done"


class PromptedGesture:
    """One prompt over the stream of pointed points (any hand, any mode; others are ignored).

    WAIT: the gate mode's last `window` valid points of the hand within `radius_m` of their
    mean. COLLECT: valid points of every mode with a frame after the gate's, until each mode
    has N, the gate mode has seen `span` frames (the other modes had their chance on the same
    frames), or the hand is lost for `lost_frames`. LOWER: until `down_frames` invalid points
    of the gate mode in a row.
    """

    def __init__(
        self,
        gesture: Gesture,
        truth_camera: np.ndarray,
        truth_workplane: np.ndarray | None,
        samples: int,
        modes: Sequence[str],
        *,
        gate_mode: str = "deixis",
        window: int = 15,
        radius_m: float = 0.05,
        lost_frames: int = 10,
        down_frames: int = 3,
        span_factor: float = 2.0,
    ) -> None:
        if gate_mode not in modes:
            raise ValueError(f"gate mode {gate_mode!r} is not among {list(modes)}")
        self.gesture = gesture
        self.truth_camera = np.asarray(truth_camera, dtype=float)
        self.truth_workplane = (
            None if truth_workplane is None else np.asarray(truth_workplane, dtype=float)
        )
        self.n = samples
        self.modes = list(modes)
        self.gate_mode = gate_mode
        self.window = window
        self.radius_m = radius_m
        self.lost_frames = lost_frames
        self.down_frames = down_frames
        self.span = max(samples, int(np.ceil(span_factor * samples)))
        self.stage = Stage.WAIT
        self.stability = Stability(False, 0, window)
        self.gate_seq: int | None = None
        self.ended_early = False
        self._xy: deque[tuple[float, float]] = deque(maxlen=window)
        self._recent: deque[PointedPoint] = deque(maxlen=8 * window)
        self._got: dict[str, list[Sample]] = {m: [] for m in self.modes}
        self._frames = 0
        self._misses = 0
        self._down = 0

    def counts(self) -> dict[str, int]:
        return {m: min(self.n, len(v)) for m, v in self._got.items()}

    def samples(self) -> dict[str, list[Sample]]:
        return {m: first_n(v, self.n) for m, v in self._got.items()}

    def _take(self, point: PointedPoint) -> None:
        assert self.gate_seq is not None
        if point.valid and point.frame_seq > self.gate_seq:
            self._got[point.mode].append(sample_of(point, self.truth_camera, self.truth_workplane))

    def feed(self, point: PointedPoint) -> None:
        if point.hand != self.gesture.side or point.mode not in self.modes:
            return
        gate = point.mode == self.gate_mode
        if self.stage is Stage.WAIT:
            if not gate:
                if point.valid:
                    self._recent.append(point)
                return
            wp = point.point_workplane
            if point.valid and wp is not None:
                self._xy.append((wp.x, wp.y))
            else:
                self._xy.clear()
            self.stability = check(list(self._xy), self.window, self.radius_m)
            if self.stability.stable:
                self.stage = Stage.COLLECT
                self.gate_seq = point.frame_seq
                for early in self._recent:  # other modes' points of later frames, already here
                    self._take(early)
                self._recent.clear()
            return
        if self.stage is Stage.COLLECT:
            self._take(point)
            if gate:
                self._frames += 1
                self._misses = 0 if point.valid else self._misses + 1
                if self._misses >= self.lost_frames:
                    self.ended_early = True
                    self.stage = Stage.LOWER
                    self._down = self._misses
            full = all(len(v) >= self.n for v in self._got.values())
            if full or self._frames >= self.span:
                self.stage = Stage.LOWER
        if self.stage is Stage.LOWER and gate:
            self._down = self._down + 1 if not point.valid else 0
            if self._down >= self.down_frames:
                self.stage = Stage.DONE


@dataclass
class LiveResult:
    samples: dict[SampleKey, list[Sample]]
    truth_json: dict[str, Any]
    warnings: list[str] = field(default_factory=list)
    interrupted: bool = False


def _say(text: str) -> None:
    print(f"deixis evaluate accuracy: {text}", file=sys.stderr, flush=True)


def _role_text(g: Gesture) -> str:
    return "dominant" if g.role == "dominant" else "non-dominant"


def _progress(p: PromptedGesture) -> str:
    c = p.counts()
    return ", ".join(f"{m} {c[m]}/{p.n}" for m in p.modes)


async def collect_live(
    node: Node,
    settings: Settings,
    gestures: Sequence[Gesture],
    samples: int,
    timeout_s: float,
    stop: asyncio.Event,
    crashed: Callable[[], list[str]],
    modes: Sequence[str] = ("deixis", "reference"),
) -> LiveResult:
    """Measure the targets, then prompt gesture by gesture; `timeout_s` bounds each wait."""
    from lab.evaluate.target_truth import measure_targets, stderr_progress

    names = list(dict.fromkeys(g.target for g in gestures))
    _say(
        f"measuring {', '.join(names)} from their ArUco markers "
        f"({samples} detections each): keep the board clear"
    )
    measuring = asyncio.ensure_future(
        measure_targets(
            node, settings, names, samples, timeout_s, stderr_progress(samples, "targets")
        )
    )
    stopping = asyncio.ensure_future(stop.wait())
    await asyncio.wait({measuring, stopping}, return_when=asyncio.FIRST_COMPLETED)
    stopping.cancel()
    if not measuring.done():
        measuring.cancel()
        await asyncio.gather(measuring, return_exceptions=True)
        return LiveResult({}, {}, interrupted=True)
    try:
        truths = measuring.result()
    except (TimeoutError, RuntimeError, ValueError) as exc:
        raise EvaluationError(f"measuring the targets failed: {exc}") from exc
    missing = [t for t in names if t not in truths]
    if missing:
        raise EvaluationError(
            f"no marker seen for {', '.join(missing)} within {timeout_s:g} s: is the board in view?"
        )
    truth_json = {
        name: {
            "camera_m": [float(v) for v in truths[name].camera],
            "workplane_m": [float(v) for v in truths[name].workplane],
            "detections": int(truths[name].detections),
            "std_m": float(truths[name].std_m),
        }
        for name in names
    }
    for name in names:
        t = truths[name]
        _say(
            f"{name}: {t.detections} detections, spread {t.std_m * 100:.2f} cm, workplane "
            f"({t.workplane[0] * 100:.1f}, {t.workplane[1] * 100:.1f}) cm"
        )

    queue: asyncio.Queue[PointedPoint] = asyncio.Queue()
    sides = sorted({g.side for g in gestures})
    tasks = [
        asyncio.create_task(pump_points(node, k, queue.put_nowait))
        for k in point_keys(settings, sides)
    ]
    out: dict[SampleKey, list[Sample]] = {}
    warnings: list[str] = []
    try:
        for number, g in enumerate(gestures, 1):
            t = truths[g.target]
            prompt = PromptedGesture(
                g,
                t.camera,
                t.workplane,
                samples,
                modes,
                window=settings.snap.window,
                radius_m=settings.snap.radius_m,
            )
            while not queue.empty():  # what came before the prompt is not an answer to it
                queue.get_nowait()
            _say(
                f"[{number}/{len(gestures)}] point at {g.target} with your {g.side} "
                f"({_role_text(g)}) hand and hold still"
            )
            stage = prompt.stage
            deadline = time.monotonic() + timeout_s
            next_progress = next_remind = time.monotonic()
            while prompt.stage is not Stage.DONE:
                if stop.is_set():
                    return LiveResult(out, truth_json, warnings, interrupted=True)
                dead = crashed()
                if dead:
                    raise EvaluationError(f"{', '.join(dead)} exited early (its output is above)")
                now = time.monotonic()
                if now > deadline:
                    text = {
                        Stage.WAIT: f"no steady gesture at {g.target} with the {g.side} hand "
                        f"within {timeout_s:g} s; skipped",
                        Stage.COLLECT: f"{g.target} {g.side}: no more points within "
                        f"{timeout_s:g} s ({_progress(prompt)})",
                        Stage.LOWER: f"the {g.side} hand still points after {timeout_s:g} s; "
                        "going on",
                    }.get(prompt.stage, "timed out")
                    warnings.append(text)
                    _say(text)
                    break
                try:
                    point = await asyncio.wait_for(queue.get(), POLL_S)
                except TimeoutError:
                    point = None
                if point is not None:
                    prompt.feed(point)
                if prompt.stage is not stage:
                    if stage is Stage.WAIT:
                        _say(f"{g.target} {g.side}: steady, collecting {samples} points")
                        next_progress = time.monotonic() + PROGRESS_S
                    if prompt.stage is Stage.LOWER:
                        done = f"{g.target} {g.side}: {_progress(prompt)}"
                        if prompt.ended_early:
                            done += " (the gesture ended early)"
                            warnings.append(f"{done}")
                        _say(f"{done}; lower your {g.side} arm")
                    stage = prompt.stage
                    deadline = time.monotonic() + timeout_s
                now = time.monotonic()
                if prompt.stage is Stage.COLLECT and now >= next_progress:
                    next_progress = now + PROGRESS_S
                    _say(f"{g.target} {g.side}: {_progress(prompt)}")
                if prompt.stage is Stage.WAIT and now >= next_remind + REMIND_S:
                    next_remind = now
                    _say(
                        f"still waiting for a steady gesture at {g.target} with the "
                        f"{g.side} hand: {prompt.stability.describe()}"
                    )
            for mode, got in prompt.samples().items():
                out[(mode, g.index)] = got
        return LiveResult(out, truth_json, warnings)
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
