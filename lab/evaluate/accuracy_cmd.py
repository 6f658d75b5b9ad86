"""`deixis evaluate accuracy`: the reference's accuracy protocol on the simulated or a live cell.

Both pointer modes run on the same frames; each gestured point is compared with the target's
ground truth (simulated truth, or live the mean of N ArUco detections of the target's marker).
Progress goes to stderr; `--json` prints the summary as the last stdout line; `--out DIR`
writes results.json, results.md, samples.csv and the PNG plots. Exit 0 when the protocol ran
and the services stopped cleanly, 1 on a run that failed (a crashed service, nothing arrived),
2 on bad arguments.
"""

from __future__ import annotations

import argparse
import asyncio
import csv
import json
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lab.evaluate.accuracy import (
    Gesture,
    HandRole,
    Sample,
    SampleKey,
    SimSampler,
    check_rounds,
    check_samples,
    markdown,
    online_summary,
    parse_hands,
    parse_targets,
    plan,
    relevant_settings,
    results,
    script_steps,
    window_mean,
)
from lab.evaluate.cell import MODES, EvalCell, point_keys, pump_points
from lab.evaluate.correction_analysis import corrected_loo, fit_correction
from lab.evaluate.errors import EvaluationError, ProtocolError
from lab.evaluate.holds import hold_seconds, pipeline_rate_hz
from lab.evaluate.rays import rays_summary
from lab.evaluate.report import dumps, out_dir, write_json, write_markdown
from lab.evaluate.toml_literal import override
from schemas import keys
from schemas.base import WORKPLANE_FRAME, Point3
from schemas.pointer import PointingConfirmation
from schemas.sim import SimTruth
from schemas.status import ServiceStatus
from services.pointer.correction import CorrectionError
from services.runtime.bridge import Policy
from services.runtime.node import Node
from settings import Settings
from settings.base import Hand

#: Modes in the order the report puts them side by side: the published method first.
REPORT_MODES: tuple[str, ...] = ("reference", "deixis")
#: Services starting on a loaded machine (imports, model loading) before they say "running".
STARTUP_S = 90.0
#: From the camera's start: its first frame (process start, rendering set-up).
FIRST_TRUTH_S = 45.0
#: After the script's last frame: points still in flight through pose and pointer.
TAIL_S = 3.0
POLL_S = 0.25
#: --online-correction: a gesture that ended short of N points is confirmed on what it got once
#: the next one has begun, if it got this many (a selection rests on a window of a few points).
MIN_CONFIRM_SAMPLES = 3
PROGRESS_S = 10.0


@dataclass
class Options:
    source: str
    samples: int
    targets: list[str]
    roles: list[HandRole]
    dominant: Hand
    timeout_s: float
    out: Path | None
    hold_s: float | None = None
    rounds: int = 1
    online: bool = False


@dataclass
class Outcome:
    gestures: list[Gesture]
    samples: dict[SampleKey, list[Sample]]
    settings: Settings
    clean: bool
    interrupted: bool = False
    warnings: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)


def _say(text: str) -> None:
    print(f"deixis evaluate accuracy: {text}", file=sys.stderr, flush=True)


def options(settings: Settings, args: argparse.Namespace) -> Options:
    """Validate the arguments against the cell (raises ProtocolError with what to fix)."""
    samples = check_samples(int(args.samples))
    source = args.source
    board = settings.sim.board if source == "sim" else settings.workspace.board
    targets = parse_targets(args.targets, list(board.targets))
    roles = parse_hands(args.hands)
    handedness = settings.sim.operator.handedness
    dominant: Hand
    if source == "sim":
        if args.dominant is not None and args.dominant != handedness:
            raise ProtocolError(
                f"--dominant {args.dominant}: the simulated operator is {handedness}-handed; "
                f"use --set sim.operator.handedness={args.dominant} in sim mode"
            )
        dominant = handedness
    else:
        dominant = args.dominant or "right"
    timeout_s = float(args.timeout)
    if timeout_s <= 0:
        raise ProtocolError(f"--timeout {args.timeout}: must be positive seconds")
    if settings.zenoh.mode == "client":
        raise ProtocolError("zenoh.mode = client: the evaluation runs its own local cell")
    try:
        out = out_dir(args.out) if args.out else None
    except (NotADirectoryError, OSError) as exc:
        raise ProtocolError(f"--out {args.out}: {exc}") from exc
    hold_s = None if args.hold is None else float(args.hold)
    if hold_s is not None and not 0.0 < hold_s <= 60.0:
        raise ProtocolError(f"--hold {args.hold}: give seconds in 0..60")
    if hold_s is not None and source != "sim":
        raise ProtocolError("--hold: the simulated operator's hold; live collection waits for N")
    online = bool(getattr(args, "online_correction", False))
    if online and source != "sim":
        raise ProtocolError("--online-correction: sim only (live, confirm picks by grasp or yes)")
    if online and "evaluation" not in settings.pointer.online_correction.sources:
        raise ProtocolError(
            "--online-correction: add evaluation to pointer.online_correction.sources"
        )
    raw_rounds = getattr(args, "rounds", None)
    rounds = check_rounds(int(raw_rounds) if raw_rounds is not None else 3 if online else 1)
    if rounds > 1 and source != "sim":
        raise ProtocolError("--rounds: sim only (the live prompts go over the targets once)")
    return Options(
        source, samples, targets, roles, dominant, timeout_s, out, hold_s, rounds, online
    )


# --- running the cell ---------------------------------------------------------------------------


async def wait_running(
    node: Node,
    services: Sequence[str],
    timeout_s: float,
    crashed: Callable[[], list[str]],
    stop: asyncio.Event | None = None,
) -> None:
    """Until every service's status says "running" (its subscriptions are declared), or
    `stop` is set (the caller looks at it)."""
    running: set[str] = set()
    subs = [
        node.subscribe(keys.status(node.cell, name), ServiceStatus, Policy.LATEST, 4)
        for name in services
    ]

    async def watch(sub: Any) -> None:
        async for item in sub:
            if item.msg.state == "running":
                running.add(item.msg.service)

    tasks = [asyncio.create_task(watch(s)) for s in subs]
    deadline = time.monotonic() + timeout_s
    try:
        while not set(services) <= running:
            if stop is not None and stop.is_set():
                return
            dead = crashed()
            if dead:
                raise EvaluationError(f"{', '.join(dead)} exited early (its output is above)")
            if time.monotonic() > deadline:
                missing = sorted(set(services) - running)
                raise EvaluationError(
                    f"{', '.join(missing)} did not report running within {timeout_s:g} s"
                )
            await asyncio.sleep(POLL_S)
    finally:
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        for s in subs:
            s.close()


async def start_camera(cell: EvalCell, node: Node, stop: asyncio.Event) -> None:
    """The camera last, once pose and pointer listen: the simulated clock starts with it, so
    the first gesture (or, live, the first frames for the markers) is not lost to the others'
    start-up."""
    await wait_running(node, ["pose", "pointer"], STARTUP_S, cell.crashed, stop)
    if not stop.is_set():
        await cell.cell.start_instance("camera", "camera")


async def _collect_sim(
    cell: EvalCell,
    node: Node,
    gestures: list[Gesture],
    opts: Options,
    stop: asyncio.Event,
    confirmed: set[int],
) -> tuple[SimSampler, bool]:
    """Run the scripted session; (sampler, interrupted). Deadline from the script's length.
    With --online-correction each gesture's deixis window is confirmed once it is full (its
    index goes into `confirmed`)."""
    from services.sim.operator import OperatorModel

    s = cell.settings
    sampler = SimSampler(gestures, opts.samples, MODES)
    confirm_pub = (
        node.publisher(keys.pointer_confirm(s.cell, s.camera.id), block=True)
        if opts.online
        else None
    )

    def confirm(g: Gesture) -> None:
        """The deixis window of a held target, confirmed with its truth (source evaluation)."""
        assert confirm_pub is not None
        pair = window_mean(sampler.window("deixis", g.index))
        if pair is None:
            return
        (gx, gy), (tx, ty) = pair
        confirm_pub.put(
            PointingConfirmation(
                camera_id=s.camera.id,
                hand=g.side,
                gesture_point=Point3(frame=WORKPLANE_FRAME, x=float(gx), y=float(gy), z=0.0),
                target=Point3(frame=WORKPLANE_FRAME, x=float(tx), y=float(ty), z=0.0),
                source="evaluation",
                task_id=f"accuracy-{g.index}",
                stamp=time.time(),
            )
        )
        confirmed.add(g.index)

    async def truths() -> None:
        key = keys.sim_truth(s.cell, s.camera.id)
        async for item in node.subscribe(key, SimTruth, Policy.FIFO, maxsize=16384):
            sampler.add_truth(item.msg)

    sides = sorted({g.side for g in gestures})
    tasks = [asyncio.create_task(truths())] + [
        asyncio.create_task(pump_points(node, k, sampler.add_point)) for k in point_keys(s, sides)
    ]
    try:
        await start_camera(cell, node, stop)
        period = OperatorModel(s.sim).period
        started = time.monotonic()
        deadline = started + FIRST_TRUTH_S + period + TAIL_S
        _say(
            f"simulated session: {len(gestures)} gestures, {opts.samples} points each per mode, "
            f"script {period:.0f} s"
        )
        over_at: float | None = None
        reported: set[int] = set()
        next_progress = started + PROGRESS_S
        while not stop.is_set():
            await asyncio.sleep(POLL_S)
            now = time.monotonic()
            dead = cell.crashed()
            if dead:
                raise EvaluationError(f"{', '.join(dead)} exited early (its output is above)")
            begun = max((g.index for g in gestures if sampler.count("deixis", g.index)), default=-1)
            for g in gestures:
                held = sampler.count("deixis", g.index)
                if (
                    confirm_pub is not None
                    and g.index not in confirmed
                    and (held >= opts.samples or (held >= MIN_CONFIRM_SAMPLES and begun > g.index))
                ):
                    confirm(g)
                if g.index not in reported and all(
                    sampler.count(m, g.index) >= opts.samples for m in MODES
                ):
                    reported.add(g.index)
                    _say(f"{g.target} {g.side} ({g.role}): {opts.samples} points per mode")
            if sampler.complete():
                break
            if sampler.truths == 0 and now - started > FIRST_TRUTH_S:
                raise EvaluationError(
                    f"no simulated truth from the camera within {FIRST_TRUTH_S:g} s of its start"
                )
            if over_at is None and sampler.last_truth_seq >= period * s.camera.fps:
                over_at = now
            if over_at is not None and now - over_at > TAIL_S:
                break
            if now > deadline:
                _say(f"deadline passed ({deadline - started:.0f} s after the camera started)")
                break
            if now >= next_progress:
                next_progress = now + PROGRESS_S
                if sampler.truths == 0:
                    _say(f"waiting for the camera's first frame ({now - started:.0f} s)")
                    continue
                sim_t = min(sampler.last_truth_seq / s.camera.fps, period)
                got = ", ".join(
                    f"{m} {sum(sampler.count(m, g.index) for g in gestures)}" for m in MODES
                )
                _say(f"{sim_t:5.1f} s of {period:.0f} s of script; points so far: {got}")
        return sampler, stop.is_set()
    finally:
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)


async def _run(opts: Options, args: argparse.Namespace, settings: Settings) -> Outcome:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    warnings: list[str] = []
    extra: dict[str, Any] = {}
    confirmed: set[int] = set()
    if opts.source == "sim":
        gestures = plan(opts.targets, opts.roles, opts.dominant, opts.rounds)
        hold = opts.hold_s or hold_seconds(opts.samples, pipeline_rate_hz(settings))
        protocol = [
            override("sim.script.steps", script_steps(gestures, hold)),
            override("sim.script.loop", False),
        ]
        if opts.online:
            protocol.append(override("pointer.online_correction.enabled", True))
        extra["hold_s"] = hold
    else:
        gestures = plan(opts.targets, opts.roles, opts.dominant)
        protocol = []  # live: the cell file's camera and scene as they are
    # Every ray is scored on the same frames (lab/evaluate/rays.py), whichever one deixis casts.
    protocol.append(override("pointer.measure_every_ray", True))
    cell = EvalCell(args.cell, args.overrides, protocol, camera=False, log_level=args.log_level)
    samples: dict[SampleKey, list[Sample]] = {}
    interrupted = False
    try:
        node = await cell.start()
        if opts.source == "sim":
            sampler, interrupted = await _collect_sim(cell, node, gestures, opts, stop, confirmed)
            samples = sampler.samples()
            if opts.online:
                extra["online_correction"] = online_summary(gestures, samples, confirmed)
            extra["messages"] = {
                "truths": sampler.truths,
                "points": sampler.points,
                "valid_points": sampler.valid_points,
            }
            if sampler.valid_points == 0 and not interrupted:
                raise EvaluationError(
                    f"no valid pointed point arrived ({sampler.truths} truth frames, "
                    f"{sampler.points} points): is the operator in view of the camera?"
                )
        else:
            from lab.evaluate.live import collect_live

            await start_camera(cell, node, stop)
            await wait_running(node, ["camera"], STARTUP_S, cell.crashed, stop)
            if stop.is_set():
                return Outcome(gestures, {}, cell.settings, True, True)
            live = await collect_live(
                node, cell.settings, gestures, opts.samples, opts.timeout_s, stop, cell.crashed
            )
            samples = live.samples
            interrupted = live.interrupted
            warnings += live.warnings
            extra["truth"] = live.truth_json
            if not any(samples.values()) and not interrupted:
                raise EvaluationError("no gestured point was collected for any target")
    finally:
        clean = await cell.stop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)
    return Outcome(gestures, samples, cell.settings, clean, interrupted, warnings, extra)


# --- reporting ----------------------------------------------------------------------------------


def summary_of(opts: Options, outcome: Outcome, wall_s: float) -> dict[str, Any]:
    s = outcome.settings
    body = results(outcome.gestures, outcome.samples, opts.samples, REPORT_MODES)
    missing = [
        f"{g.target} {g.side} {m}: {len(outcome.samples.get((m, g.index), []))}/{opts.samples}"
        for g in outcome.gestures
        for m in REPORT_MODES
        if len(outcome.samples.get((m, g.index), [])) < opts.samples
    ]
    ref_means = {role: st.get("mean_error_m") for role, st in body["reference"].items()}
    summary: dict[str, Any] = {
        "reference": body["reference"],
        "deixis": body["deixis"],
        **{k: v for k, v in body.items() if k.startswith("ratio_")},
        "deixis_corrected": corrected_loo(outcome.gestures, outcome.samples, ref_means),
        "rays": rays_summary(
            outcome.gestures, outcome.samples, joint_depth_m=s.pointer.joint_depth_m.as_map()
        ),
        "protocol": "accuracy",
        "source": opts.source,
        "seed": s.sim.seed if s.camera.source == "synthetic" else None,
        "samples_per_target": opts.samples,
        "rounds": opts.rounds,
        "targets_evaluated": opts.targets,
        "hands": {g.role: g.side for g in outcome.gestures},
        "complete": body["complete"],
        "short": missing,
        "targets": body["targets"],
        **outcome.extra,
        "settings": relevant_settings(s, opts.source),
        "warnings": outcome.warnings,
        "services_clean": outcome.clean,
        "wall_time_s": round(wall_s, 1),
    }
    return summary


def write_correction(path: Path, opts: Options, outcome: Outcome) -> Path:
    """The per-hand table correction fitted on every target of this run (deixis mode)."""
    s = outcome.settings
    meta = {
        "fitted_by": "deixis evaluate accuracy",
        "source": opts.source,
        "seed": s.sim.seed if s.camera.source == "synthetic" else None,
        "samples_per_target": opts.samples,
        "camera_id": s.camera.id,
        "stamp": time.time(),
    }
    correction = fit_correction(outcome.gestures, outcome.samples, meta)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(correction.to_json(), indent=2) + "\n", encoding="utf-8")
    return path


def write_samples_csv(path: Path, outcome: Outcome) -> Path:
    """Every sample, for re-analysis: metres, camera and workplane frames."""
    by_index = {g.index: g for g in outcome.gestures}
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(
            ["mode", "gesture", "role", "hand", "target", "frame_seq"]
            + [
                f"{what}_{frame}_{a}"
                for what in ("point", "truth")
                for frame in ("camera", "workplane")
                for a in "xyz"
            ]
            + ["error_camera_m", "error_workplane_m"]
        )
        for (mode, index), got in sorted(
            outcome.samples.items(), key=lambda kv: (kv[0][1], kv[0][0])
        ):
            g = by_index[index]
            for smp in got:
                cells: list[object] = [mode, index, g.role, g.side, g.target, smp.frame_seq]
                for vec in (
                    smp.point_camera,
                    smp.point_workplane,
                    smp.truth_camera,
                    smp.truth_workplane,
                ):
                    cells += ["", "", ""] if vec is None else [f"{v:.6f}" for v in vec]
                wp = smp.error_workplane_m
                cells += [f"{smp.error_camera_m:.6f}", "" if wp is None else f"{wp:.6f}"]
                w.writerow(cells)
    return path


def _cm_text(value: float | None) -> str:
    return "-" if value is None else f"{value * 100:.2f} cm"


def human(summary: dict[str, Any]) -> str:
    lines = []
    for role in ("dominant", "non_dominant"):
        if role not in summary["reference"]:
            continue
        parts = []
        for mode in REPORT_MODES:
            st = summary[mode][role]
            mean = st["mean_error_m"]
            text = "-" if mean is None else f"{mean * 100:.2f} cm"
            parts.append(f"{mode} {text} (n={st['samples']})")
        ratio = summary.get(f"ratio_{role}")
        parts.append("ratio -" if ratio is None else f"ratio {ratio:.2f}")
        fixed = summary.get("deixis_corrected", {}).get(role, {}).get("mean_error_m")
        if fixed is not None:
            parts.append(f"deixis corrected (leave-one-target-out) {fixed * 100:.2f} cm")
        lines.append(f"{role} ({summary['hands'][role]}): " + ", ".join(parts))
        online = summary.get("online_correction", {}).get(role)
        if online is not None:
            split = summary["online_correction"]["split"]
            b, a = online["mean_error_before_m"], online["mean_error_after_m"]
            ub, ua = online["uncorrected_error_before_m"], online["uncorrected_error_after_m"]
            lines.append(
                f"  online correction, {online['confirmations']} confirmations: deixis "
                f"{_cm_text(b)} before the {split}th, {_cm_text(a)} after "
                f"({online['gestures_before']} / {online['gestures_after']} gestures; the same "
                f"frames uncorrected and unsmoothed {_cm_text(ub)} / {_cm_text(ua)})"
            )
    return "\n".join(lines)


def run_accuracy(settings: Settings, args: argparse.Namespace) -> int:
    try:
        opts = options(settings, args)
    except ProtocolError as exc:
        _say(str(exc))
        return 2
    started = time.monotonic()
    try:
        outcome = asyncio.run(_run(opts, args, settings))
    except (EvaluationError, ConnectionError) as exc:  # ConnectionError: the hub's port
        _say(f"failed: {exc}")
        return 1
    if outcome.interrupted:
        _say("interrupted")
        return 130
    summary = summary_of(opts, outcome, time.monotonic() - started)
    if opts.out is not None:
        from lab.evaluate.accuracy_plots import write_plots

        write_json(opts.out, summary)
        write_markdown(opts.out, markdown(summary, REPORT_MODES))
        write_samples_csv(opts.out / "samples.csv", outcome)
        s = outcome.settings
        board = s.sim.board if opts.source == "sim" else s.workspace.board
        plots = write_plots(
            opts.out, summary, board, outcome.gestures, outcome.samples, REPORT_MODES
        )
        for path in plots:
            _say(f"wrote {path}")
    if args.fit_correction:
        try:
            written = write_correction(Path(args.fit_correction), opts, outcome)
        except (CorrectionError, OSError) as exc:
            _say(f"--fit-correction {args.fit_correction}: {exc}")
            return 1
        _say(
            f"wrote {written}: use it with --set pointer.correction_file={written} "
            "(deixis mode; corrected leave-one-target-out figures are under deixis_corrected)"
        )
    for line in summary["short"]:
        _say(f"fewer samples than asked: {line}")
    if args.json:
        print(dumps(summary), flush=True)
    else:
        print(human(summary), flush=True)
    if not outcome.clean:
        _say("a service did not stop cleanly")
        return 1
    return 0
