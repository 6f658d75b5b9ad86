"""The selection protocols' runner (pick and place, thesis 4.2): one fresh evaluation cell per
round, the simulated operator pointing at each target in turn, and for every gesture one goal
to each pointer mode's strategy server, scored against the simulation's truth.

A gesture's goals carry `since` = the stamp of the last rest frame before its raise, so no
earlier gesture's points can count, and a timeout that ends with the gesture's lowering, so no
later gesture's points can either. The script loops over the targets (consecutive gestures aim
at different targets); gestures are scored from the first one that starts after both servers
are up and both modes publish points, until every target has its selections.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Generic, Literal, TypeVar

from lab.evaluate.cell import MODES, EvalCell, snap_prefix, with_decision
from lab.evaluate.errors import EvaluationError
from lab.evaluate.holds import hold_seconds, pipeline_rate_hz
from lab.evaluate.report import dumps, out_dir, speed_table
from lab.evaluate.selection_scoring import Outcome
from lab.evaluate.toml_literal import override
from schemas import keys
from schemas.action import GoalState, SelectionFeedback, SelectionGoal, SelectionResult
from schemas.sim import SimTruth
from services.runtime.actions import ActionClient
from services.runtime.actions.client import ClientGoal
from services.runtime.bridge import Policy
from services.runtime.node import Node
from settings import Settings, load_settings

#: Gesture timing of these protocols (seconds): a shorter rest and lowering than the operator's
#: defaults (neither changes a selection: the rest still resets the moving averages, and the
#: answer comes before the lowering); the raise and settle stay the operator's, because the
#: stability window often closes while the hand is still settling.
PAUSE_S = 0.5
LOWER_S = 0.4
#: Budget for the services to start and both modes to publish points.
READY_TIMEOUT_S = 120.0
#: No simulation truth for this long: the camera is gone.
TRUTH_SILENCE_S = 30.0
#: A goal's answer may come this long after its deadline (queries, load).
ANSWER_GRACE_S = 10.0
#: Shortest goal timeout (a gesture first seen late still gets a chance).
MIN_GOAL_TIMEOUT_S = 0.5

_ACTIVE = ("raising", "settling", "holding", "lowering")

#: A protocol's layouts per key (bolt positions, place areas).
L = TypeVar("L")


@dataclass(frozen=True, slots=True)
class Timing:
    """The operator's gesture phases for a protocol run, and what they make per gesture."""

    pause_s: float
    raise_s: float
    settle_s: float
    hold_s: float
    lower_s: float

    @property
    def span_s(self) -> float:
        """From the raise start to the end of the lowering."""
        return self.raise_s + self.settle_s + self.hold_s + self.lower_s

    @property
    def length_s(self) -> float:
        return self.pause_s + self.span_s

    def overrides(self) -> list[str]:
        op = "sim.operator"
        return [
            override(f"{op}.pause_s", self.pause_s),
            override(f"{op}.raise_s", self.raise_s),
            override(f"{op}.settle_s", self.settle_s),
            override(f"{op}.hold_s", self.hold_s),
            override(f"{op}.lower_s", self.lower_s),
        ]

    def as_dict(self) -> dict[str, float]:
        return {**asdict(self), "gesture_s": self.length_s}


def protocol_timing(settings: Settings, hold_s: float | None = None) -> Timing:
    """The operator's raise and settle; a hold long enough for the stability window
    (`snap.window` samples at the pipeline's rate) plus margin, unless `hold_s` is given."""
    op = settings.sim.operator
    rate = pipeline_rate_hz(settings)
    hold = hold_s if hold_s is not None else hold_seconds(settings.snap.window, rate)
    return Timing(PAUSE_S, op.raise_s, op.settle_s, round(hold, 3), LOWER_S)


def script_overrides(targets: Sequence[str], hold_s: float) -> list[str]:
    """The targets once each with the dominant hand, looped."""
    steps = [{"target": t, "hand": "dominant", "hold_s": hold_s} for t in targets]
    return [override("sim.script.steps", steps), override("sim.script.loop", True)]


@dataclass(frozen=True, slots=True)
class Gesture:
    """One gesture the simulated operator began. `since` is None when its start was not seen
    (no rest frame before it), so it cannot be scored."""

    number: int
    script_index: int
    target: str
    hand: str
    since: float | None


class GestureTracker:
    """Turns the per-frame SimTruth stream into gesture starts (pure: no I/O)."""

    def __init__(self) -> None:
        self._last_rest: float | None = None
        self._active_index: int | None = None
        self.count = 0

    def add(self, truth: SimTruth) -> Gesture | None:
        active = truth.phase in _ACTIVE and truth.gesture_index >= 0
        if not active:
            self._last_rest = truth.stamp
            self._active_index = None
            return None
        if self._active_index == truth.gesture_index:
            return None
        since = self._last_rest
        if self._active_index is not None:
            since = None  # a new gesture without rest in between: its start is unknown
        self._active_index = truth.gesture_index
        self._last_rest = None
        number = self.count
        self.count += 1
        return Gesture(
            number, truth.gesture_index, truth.aimed_target or "", truth.hand or "", since
        )


@dataclass
class Round:
    """One fresh cell's gestures and answers."""

    key: str
    outcomes: list[Outcome] = field(default_factory=list)
    skipped: int = 0
    startup_s: float = math.nan
    wall_time_s: float = math.nan

    def info(self) -> dict[str, Any]:
        return {
            "gestures": len(self.outcomes) // len(MODES),
            "skipped_gestures": self.skipped,
            "startup_s": self.startup_s,
            "wall_time_s": self.wall_time_s,
        }


@dataclass(frozen=True, slots=True)
class RoundSpec:
    """What one round asks: `strategy` goals (`task`) on `targets`, `selections` each."""

    key: str
    label: str  # for progress lines, e.g. "pick l=40 cm"
    strategy: str
    task: Literal["pick", "place"]
    targets: tuple[str, ...]
    selections: int
    timing: Timing
    protocol_overrides: tuple[str, ...]
    allow_ambiguous: bool = True


def round_overrides(spec: RoundSpec) -> list[str]:
    """The round's scenario as `--set` overrides (after the user's: the protocol needs them).
    The pointer's JPEG projection stream is off: nobody watches it and it costs CPU."""
    return [
        *spec.protocol_overrides,
        *spec.timing.overrides(),
        *script_overrides(spec.targets, spec.timing.hold_s),
        override("snap.strategies", [spec.strategy]),
        override("pointer.projection_fps", 0.0),
    ]


def check_round(cell_file: str | None, user_overrides: Sequence[str], spec: RoundSpec) -> None:
    """Load the round's settings now, so a bad scenario fails before any cell starts."""
    load_settings(cell_file, [*user_overrides, *round_overrides(spec)])


def outcome_of(
    mode: str, key: str, gesture: Gesture, goal: ClientGoal[SelectionResult, SelectionFeedback]
) -> Outcome:
    """The scored form of one goal's end."""
    if not goal.done():
        return Outcome(mode, key, gesture.target, "NO_ANSWER", "no terminal state in time")
    res = goal.result
    if goal.status is not GoalState.SUCCEEDED:
        return Outcome(mode, key, gesture.target, goal.status.value, goal.reason)
    if res is None:
        return Outcome(mode, key, gesture.target, "NO_RESULT", "succeeded without a valid result")
    point = None if res.gesture_point is None else (res.gesture_point.x, res.gesture_point.y)
    since = gesture.since if gesture.since is not None else goal.sent_at
    return Outcome(
        mode,
        key,
        gesture.target,
        "SUCCEEDED",
        selected=res.target_id,
        gesture_point=point,
        ambiguous=res.ambiguous,
        time_to_select_s=res.stamp - since,
        decision=res.decision,
    )


async def _wait_ready(
    node: Node,
    settings: Settings,
    cell: EvalCell,
    clients: dict[str, ActionClient[SelectionResult, SelectionFeedback]],
) -> None:
    """Both strategy servers alive and both pointer modes publishing (valid or not)."""
    cam, hands = settings.camera.id, settings.pointer.hands
    subs = {
        mode: [
            node.subscribe_raw(keys.pointer_hand_mode(settings.cell, cam, h, mode), Policy.LATEST)
            for h in hands
        ]
        for mode in MODES
    }
    seen: set[str] = set()

    async def watch(mode: str, sub: Any) -> None:
        await anext(aiter(sub))
        seen.add(mode)

    watchers = [asyncio.create_task(watch(m, s)) for m, ss in subs.items() for s in ss]
    deadline = time.monotonic() + READY_TIMEOUT_S
    try:
        while True:
            if crashed := cell.crashed():
                raise EvaluationError(f"services exited early: {', '.join(crashed)}")
            alive = [await c.server_alive(0.5) for c in clients.values()]
            if all(alive) and seen >= set(MODES):
                return
            if time.monotonic() > deadline:
                missing = [m for m, a in zip(clients, alive, strict=True) if not a]
                quiet = sorted(set(MODES) - seen)
                raise EvaluationError(
                    f"not ready after {READY_TIMEOUT_S:g} s: strategy servers down {missing}, "
                    f"pointer modes silent {quiet}"
                )
            await asyncio.sleep(0.3)
    finally:
        for w in watchers:
            w.cancel()
        await asyncio.gather(*watchers, return_exceptions=True)
        for ss in subs.values():
            for s in ss:
                s.close()


async def _score_gesture(
    spec: RoundSpec,
    gesture: Gesture,
    clients: dict[str, ActionClient[SelectionResult, SelectionFeedback]],
) -> list[Outcome]:
    """One goal per mode, sent together; each ends when the gesture's lowering ends."""
    assert gesture.since is not None
    end = gesture.since + spec.timing.span_s
    timeout = round(max(MIN_GOAL_TIMEOUT_S, end - time.time()), 2)
    goal = SelectionGoal(
        task=spec.task,
        timeout_s=timeout,
        since=gesture.since,
        allow_ambiguous=spec.allow_ambiguous,
    )

    async def one(mode: str) -> Outcome:
        g = await clients[mode].send_goal(goal)
        await g.wait(timeout + ANSWER_GRACE_S)
        return outcome_of(mode, spec.key, gesture, g)

    return list(await asyncio.gather(*(one(m) for m in MODES)))


def _progress(spec: RoundSpec, done: int, total: int, gesture: Gesture, rows: list[Outcome]) -> str:
    def word(o: Outcome) -> str:
        if o.status == "SUCCEEDED":
            return o.selected or "?"
        return o.status.lower()

    parts = ", ".join(f"{o.mode} {word(o)}" for o in rows)
    return f"[{spec.label}] {done}/{total} {gesture.target}: {parts}"


async def run_round(
    cell_file: str | None,
    user_overrides: Sequence[str],
    spec: RoundSpec,
    *,
    log_level: str | None = None,
    quiet: bool = False,
) -> Round:
    """Start a fresh cell with the round's scenario, score its gestures, stop the cell."""
    t0 = time.monotonic()
    cell = EvalCell(
        cell_file, user_overrides, round_overrides(spec), snap=True, log_level=log_level
    )
    settings = cell.settings
    rnd = Round(spec.key)
    want = Counter({t: spec.selections for t in spec.targets})
    total = sum(want.values())
    tasks: list[asyncio.Task[list[Outcome]]] = []
    try:
        node = await cell.start()
        truth = node.subscribe(
            keys.sim_truth(settings.cell, settings.camera.id), SimTruth, Policy.FIFO, maxsize=512
        )
        clients = {
            mode: ActionClient(
                node,
                snap_prefix(settings, mode, spec.strategy),
                SelectionResult,
                SelectionFeedback,
            )
            for mode in MODES
        }
        await _wait_ready(node, settings, cell, clients)
        ready_at = time.time()
        rnd.startup_s = time.monotonic() - t0
        tracker = GestureTracker()
        budget = READY_TIMEOUT_S + (total + 2 * len(spec.targets) + 4) * spec.timing.length_s * 2
        it = aiter(truth)
        launched = 0
        while launched < total:
            if crashed := cell.crashed():
                raise EvaluationError(f"services exited early: {', '.join(crashed)}")
            if time.monotonic() - t0 > budget:
                raise EvaluationError(
                    f"{spec.label}: only {launched} of {total} gestures in {budget:.0f} s"
                )
            try:
                item = await asyncio.wait_for(anext(it), TRUTH_SILENCE_S)
            except TimeoutError:
                raise EvaluationError(f"no simulation truth for {TRUTH_SILENCE_S:g} s") from None
            gesture = tracker.add(item.msg)
            if gesture is None:
                continue
            usable = (
                gesture.since is not None and gesture.since >= ready_at and want[gesture.target] > 0
            )
            if not usable:
                rnd.skipped += 1
                continue
            want[gesture.target] -= 1
            launched += 1
            task = asyncio.create_task(_score_gesture(spec, gesture, clients))
            if not quiet:
                task.add_done_callback(
                    _printer(spec, launched, total, gesture)  # progress on stderr
                )
            tasks.append(task)
        truth.close()
        for rows in await asyncio.gather(*tasks):
            rnd.outcomes.extend(rows)
    finally:
        for task in tasks:
            if not task.done():
                task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        await cell.stop()
    rnd.wall_time_s = time.monotonic() - t0
    return rnd


def _printer(
    spec: RoundSpec, done: int, total: int, gesture: Gesture
) -> Callable[[asyncio.Task[list[Outcome]]], None]:
    def show(task: asyncio.Task[list[Outcome]]) -> None:
        if task.cancelled() or task.exception() is not None:
            return
        print(_progress(spec, done, total, gesture, task.result()), file=sys.stderr, flush=True)

    return show


@dataclass(frozen=True, slots=True)
class SelectionPlan(Generic[L]):
    """One run of a protocol as one cell's settings make it: its rounds, the layouts they place
    (`layouts`, per key), and how their outcomes become the summary. The sweep builds one per
    scenario, from the scenario's settings, exactly as a single run builds its own."""

    protocol: Literal["pick", "place"]
    unit: str  # "l" or "s", for progress lines
    specs: tuple[RoundSpec, ...]
    layouts: L
    results: Callable[[list[Round]], dict[str, Any]]

    @property
    def keys(self) -> list[str]:
        return [spec.key for spec in self.specs]

    def check(self, cell_file: str | None, user_overrides: Sequence[str]) -> None:
        """Every round's settings load (SettingsError otherwise), before any cell starts."""
        for spec in self.specs:
            check_round(cell_file, user_overrides, spec)


async def run_rounds(
    cell_file: str | None,
    user_overrides: Sequence[str],
    plan: SelectionPlan[Any],
    log_level: str | None = None,
) -> list[Round]:
    """Every round in turn, a line on stderr as each ends; EvaluationError when one fails."""
    rounds = []
    for spec in plan.specs:
        rnd = await run_round(cell_file, user_overrides, spec, log_level=log_level)
        print(
            f"deixis evaluate {plan.protocol}: {plan.unit}={spec.key} cm done in "
            f"{rnd.wall_time_s:.0f} s",
            file=sys.stderr,
            flush=True,
        )
        rounds.append(rnd)
    return rounds


def decided(settings: Settings, args: argparse.Namespace) -> tuple[Settings, list[str]]:
    """The cell's settings and the user's overrides, with `--decision` (deixis's snap.decision)
    after the user's `--set`s."""
    overrides = with_decision(args.overrides, getattr(args, "decision", None))
    if overrides != args.overrides:
        settings = load_settings(args.cell, overrides)
    return settings, overrides


def play_plan(
    cell_file: str | None,
    user_overrides: Sequence[str],
    plan: SelectionPlan[Any],
    log_level: str | None = None,
) -> tuple[dict[str, Any], list[Round]]:
    """Check every round's settings (SettingsError), run them (EvaluationError when one fails),
    and summarise: (the summary with its wall time, the rounds)."""
    plan.check(cell_file, user_overrides)
    t0 = time.monotonic()
    rounds = asyncio.run(run_rounds(cell_file, user_overrides, plan, log_level))
    results = plan.results(rounds)
    results["wall_time_s"] = time.monotonic() - t0
    return results, rounds


def say(protocol: str, text: str) -> None:
    print(f"deixis evaluate {protocol}: {text}", file=sys.stderr, flush=True)


def prepare(
    settings: Settings,
    args: argparse.Namespace,
    build: Callable[[Settings, argparse.Namespace], SelectionPlan[L]],
) -> tuple[SelectionPlan[L], list[str], Path | None]:
    """(the plan `build` makes of the arguments, the user's overrides with `--decision`, the
    `--out` directory); ValueError or NotADirectoryError saying what to fix."""
    settings, overrides = decided(settings, args)
    plan = build(settings, args)
    return plan, overrides, out_dir(args.out) if args.out else None


def run_single(
    settings: Settings,
    args: argparse.Namespace,
    build: Callable[[Settings, argparse.Namespace], SelectionPlan[L]],
    write: Callable[[Path, dict[str, Any], list[Round], L], None],
    table: Callable[[dict[str, Any]], str],
) -> int:
    """A single run as `deixis evaluate pick|place` makes it: the tables on stderr, `--json`
    on stdout, `--out` written by `write`; 2 on bad arguments, 1 (said why) when a round
    fails."""
    try:
        plan, overrides, out = prepare(settings, args, build)
    except (ValueError, NotADirectoryError) as exc:
        say(args.evaluate, str(exc))
        return 2
    try:
        results, rounds = play_plan(args.cell, overrides, plan, args.log_level)
    except EvaluationError as exc:
        say(plan.protocol, str(exc))
        return 1
    if out is not None:
        write(out, results, rounds, plan.layouts)
    print(table(results), file=sys.stderr)
    print(speed_table(results, MODES), file=sys.stderr)
    if args.json:
        print(dumps(results), flush=True)
    return 0
