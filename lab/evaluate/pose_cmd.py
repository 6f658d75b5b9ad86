"""`deixis evaluate pose`: a pose backend against the simulation's keypoint truth, in process.

Frames of the cell's scripted session (`sim.script`, `--set` honoured) are rendered here by
`services.sim.SimulatedCell`, as the camera service renders them; the backend and the tracker
run on each one as the pose service runs them; `pose_scoring` scores the operator's person
against the truth. Every rendered frame is scored (`--every N` takes every Nth), none dropped
for lack of CPU, so a run is deterministic for its settings (up to the backend's own threads).

Exit codes: 0 done, 2 bad arguments or settings, 3 the backend cannot start (its model).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from lab.evaluate.pose_scoring import PHASES, FrameTruth, PoseScorer
from lab.evaluate.report import dumps, md_table, out_dir, pct_text, write_json, write_markdown
from schemas.pose import LAYOUTS
from services.pose.backends import NAMES, BackendError, PoseBackend, make_backend
from services.pose.tracker import Tracker
from settings import Settings, load_settings

DEFAULT_SECONDS = 60.0
DEFAULT_EVERY = 2
MAX_SECONDS = 3600.0


def _fail(message: str, code: int = 2) -> int:
    print(f"deixis evaluate pose: {message}", file=sys.stderr)
    return code


def _stats_ms(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"median": None, "p95": None}
    arr = np.asarray(values)
    return {
        "median": round(float(np.median(arr)), 3),
        "p95": round(float(np.percentile(arr, 95)), 3),
    }


def run_pose_eval(settings: Settings, args: argparse.Namespace) -> int:
    seconds = DEFAULT_SECONDS if args.seconds is None else args.seconds
    every = args.every
    if not 0.0 < seconds <= MAX_SECONDS:
        return _fail(f"--seconds: {seconds:g} is out of range, give 0..{MAX_SECONDS:g} s")
    if args.backend is not None:
        if args.backend not in NAMES:
            return _fail(
                f"--backend: unknown pose backend {args.backend!r}: choose one of "
                f"{', '.join(NAMES)}"
            )
        settings = load_settings(args.cell, [*args.overrides, f"pose.backend={args.backend}"])
    try:
        out = out_dir(args.out) if args.out else None
    except NotADirectoryError as exc:
        return _fail(str(exc))
    try:
        backend = make_backend(settings)
    except BackendError as exc:
        return _fail(str(exc), 3)
    t0 = time.monotonic()
    try:
        results = evaluate(settings, backend, seconds, every)
    except BackendError as exc:
        return _fail(str(exc), 3)
    results["wall_time_s"] = round(time.monotonic() - t0, 2)
    if out is not None:
        _write(out, results)
    print(_table(results), file=sys.stderr)
    if args.json:
        print(dumps(results), flush=True)
    return 0


def evaluate(
    settings: Settings, backend: PoseBackend, seconds: float, every: int
) -> dict[str, Any]:
    """Render, detect, track and score `seconds` of the session, every `every`th frame."""
    from services.sim.cell import SimulatedCell

    cam = settings.camera
    layout = LAYOUTS[backend.layout]
    cell = SimulatedCell(settings.sim, cam.width, cam.height, cam.fps)
    tracker = Tracker(settings.pose.tracker, layout) if settings.pose.tracker.enabled else None
    scorer = PoseScorer(layout)
    render_ms: list[float] = []
    infer_ms: list[float] = []
    count = max(1, round(seconds * cam.fps))
    warm = False
    for seq in range(0, count, every):
        r0 = time.perf_counter()
        frame = cell.render(seq)
        render_ms.append((time.perf_counter() - r0) * 1000.0)
        truth = frame.truth.to_message(cam.id, seq, seq / cam.fps)
        given = truth if backend.needs_truth else None
        if not warm:  # the first run at a new input size is slower: untimed, untracked
            backend.infer(frame.color, given)
            warm = True
        i0 = time.perf_counter()
        people = backend.infer(frame.color, given)
        infer_ms.append((time.perf_counter() - i0) * 1000.0)
        if tracker is not None:
            people = tracker.update(people)
        scorer.add(FrameTruth.of(truth), people)
    summary = scorer.summary()
    return {
        "backend": backend.name,
        "layout": backend.layout,
        "frames": summary.pop("frames"),
        **summary,
        "seconds": seconds,
        "every": every,
        "fps": cam.fps,
        "image": [cam.width, cam.height],
        "seed": settings.sim.seed,
        "inference_ms": _stats_ms(infer_ms),
        "render_ms": _stats_ms(render_ms),
    }


def _f(value: float | None, fmt: str = "{:.1f}") -> str:
    return "-" if value is None else fmt.format(value)


def _keypoint_rows(keypoints: dict[str, Any]) -> list[list[object]]:
    return [
        [
            name,
            k["frames"],
            pct_text(k["detected"]),
            _f(k["median_px"]),
            _f(k["p95_px"]),
            pct_text(k["swaps"]),
            pct_text(k["hidden_detected"]),
        ]
        for name, k in keypoints.items()
    ]


KEYPOINT_HEADER = ["keypoint", "frames", "detected", "median px", "p95 px", "swaps", "hidden det."]


def _table(results: dict[str, Any]) -> str:
    return md_table(KEYPOINT_HEADER, _keypoint_rows(results["keypoints"]))


def _phase_rows(results: dict[str, Any]) -> list[list[object]]:
    rows: list[list[object]] = []
    for phase in PHASES:
        p = results["phases"].get(phase)
        if p is None:
            continue
        rates = [k["detected"] for k in p["keypoints"].values() if k["detected"] is not None]
        medians = [k["median_px"] for k in p["keypoints"].values() if k["median_px"] is not None]
        rows.append(
            [
                phase,
                p["frames"],
                pct_text(p["operator_found"]),
                pct_text(float(np.mean(rates)) if rates else None),
                _f(float(np.median(medians)) if medians else None),
                pct_text(p["swaps"]),
            ]
        )
    return rows


def _role_rows(results: dict[str, Any]) -> list[list[object]]:
    rows: list[list[object]] = []
    for role, joints in results["roles"].items():
        for joint, k in joints.items():
            rows.append(
                [
                    f"{role} {joint}",
                    k["frames"],
                    pct_text(k["detected"]),
                    _f(k["median_px"]),
                    _f(k["p95_px"]),
                    pct_text(k["swaps"]),
                ]
            )
    return rows


def _write(out: Path, results: dict[str, Any]) -> None:
    from lab.evaluate.pose_plots import plot_keypoints, plot_phases

    write_json(out, results)
    plot_keypoints(out / "pose_keypoints.png", results)
    plot_phases(out / "pose_phases.png", results)
    unscored = ", ".join(
        f"{k} ({pct_text(v['present'])} of frames)" for k, v in results["not_scored"].items()
    )
    text = "\n\n".join(
        [
            f"# Pose backend `{results['backend']}` against the simulation's truth",
            f"{results['frames']} frames ({results['seconds']:g} s of the scripted session at "
            f"{results['fps']:g} fps, every {results['every']}), {results['image'][0]}x"
            f"{results['image'][1]}, seed {results['seed']}, layout `{results['layout']}`. "
            f"Operator found in {pct_text(results['operator_found'])} of frames; left/right "
            f"swaps {pct_text(results['swaps'])}; operator track switches "
            f"{results['track_switches']}. Inference {_f(results['inference_ms']['median'])} ms "
            f"median, render {_f(results['render_ms']['median'])} ms median; wall time "
            f"{results['wall_time_s']:.0f} s.",
            "Detected: share of frames where the truth has the keypoint in view and the "
            "operator's person has it. Errors in pixels over those. Swaps: a detected left_X "
            "nearer the true right_X than the true left_X, or the reverse. Hidden det.: "
            "detections while the truth has the keypoint occluded or out of view.",
            "## Per keypoint",
            _table(results),
            "## Per gesture phase",
            md_table(
                [
                    "phase",
                    "frames",
                    "operator found",
                    "mean detected",
                    "median of medians px",
                    "swaps",
                ],
                _phase_rows(results),
            ),
            "## Pointing arm and the other arm (frames where a hand points)",
            md_table(
                ["joint", "frames", "detected", "median px", "p95 px", "swaps"],
                _role_rows(results),
            )
            if results["roles"]
            else "No frame with a pointing hand.",
            f"Not scored (the truth has no such point): {unscored or 'none'}.",
            "![per keypoint](pose_keypoints.png)",
            "![per phase](pose_phases.png)",
        ]
    )
    write_markdown(out, text)
