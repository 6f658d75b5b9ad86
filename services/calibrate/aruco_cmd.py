"""`deixis calibrate aruco`: the running camera's frames -> workspace file, CSV and publication.

Progress per marker goes to stderr as samples arrive; with `--json` the last stdout line is
the result (corners, plane, frame, per-marker details, warnings, and on the simulated cell the
errors against its truth). Exit 0 on success (warnings included), 1 when a marker or the
camera is missing, no router or peer is reachable (said within a second), or the files cannot
be written. Without --out or `workspace.file` the files go beside the user's cell file or to
the state directory (settings.paths), and the command says where.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from pathlib import Path
from typing import Any

from schemas import keys
from schemas.camera import Frame
from schemas.jsonview import dumps
from services.calibrate.aruco import (
    ArucoCalibration,
    CalibrationError,
    CalibrationResult,
    marker_label,
    missing_marker_advice,
)
from services.calibrate.frames import marker_frames
from services.calibrate.publish import load_hint, publish_workspace, workspace_path
from services.calibrate.reference_csv import write_reference_csv
from services.calibrate.truth import truth_errors
from services.runtime.node import Node
from services.runtime.session import unreachable, wait_linked
from services.workspace.file import save_workspace
from settings import Settings

PROGRESS_INTERVAL_S = 0.5


class _Progress:
    """One stderr line per change of the per-marker counts, at most every half second."""

    def __init__(self, cal: ArucoCalibration) -> None:
        self.cal = cal
        self._last = 0.0
        self._shown: dict[int, int] = {}

    def show(self, force: bool = False) -> None:
        counts = self.cal.counts()
        now = time.monotonic()
        if not force and (counts == self._shown or now - self._last < PROGRESS_INTERVAL_S):
            return
        self._last, self._shown = now, dict(counts)
        parts = [
            f"{marker_label(self.cal.board, m)} {n}/{self.cal.samples}" for m, n in counts.items()
        ]
        print("calibrate aruco: " + "  ".join(parts), file=sys.stderr, flush=True)


async def _collect(node: Node, cal: ArucoCalibration, timeout_s: float) -> Frame | None:
    """Feed frames to the calibration until done or the timeout; returns the last frame.

    The timeout is for seeing the markers, so it starts with the first frame (a camera that
    is still starting does not eat it); the first frame itself is waited for as long.
    """
    progress = _Progress(cal)
    last: Frame | None = None
    frames = marker_frames(node, timeout_s, cal.done)
    try:
        async for f in frames:
            last = f.frame
            await asyncio.to_thread(cal.add_frame, f.rgb, f.depth, f.frame.info.depth_scale, f.intr)
            progress.show()
    finally:
        await frames.aclose()
    progress.show(force=True)
    return last


def _check_complete(cal: ArucoCalibration, key: str, timeout_s: float, frames: int) -> None:
    """Raise with a message naming what is missing; a marker with few samples is fine (warned)."""
    if frames == 0:
        raise CalibrationError(
            f"no camera frames on {key} within {timeout_s:g} s: is the camera running "
            "(`deixis up`, or `deixis run camera`) with the same cell and zenoh settings?"
        )
    minimum = max(1, cal.samples // 4)
    short = [m for m, n in cal.counts().items() if n < minimum]
    if short:
        names = ", ".join(
            f"{marker_label(cal.board, m)} ({cal.counts()[m]} of {cal.samples} samples)"
            for m in short
        )
        raise CalibrationError(
            f"marker{'s' if len(short) > 1 else ''} {names} not seen enough within "
            f"{timeout_s:g} s ({frames} frames): {missing_marker_advice(cal.board)}"
        )


def _human(result: CalibrationResult, extra: dict[str, Any]) -> str:
    lines = ["calibrate aruco: workspace (camera frame, metres)"]
    for e in result.estimates:
        x, y, z = (float(v) for v in e.position)
        lines.append(
            f"  {marker_label(result.board, e.marker_id):18s} "
            f"({x:+.4f}, {y:+.4f}, {z:+.4f})  {e.used}/{e.samples} samples, "
            f"spread {e.spread_m * 1000:.1f} mm, {e.method}"
        )
    rep = result.report
    lines.append(
        f"  plane residual {result.workspace.plane.residual_m * 1000:.2f} mm; size "
        f"{rep.width_m * 100:.1f} x {rep.height_m * 100:.1f} cm; angles "
        + ", ".join(f"{a:.2f}" for a in rep.angles_deg)
    )
    if "truth_error_m" in extra:
        errs = ", ".join(f"{k}: {v * 1000:.1f}" for k, v in extra["truth_error_m"].items())
        lines.append(
            f"  vs the simulated truth: corners (mm) {errs}; axes {extra['axes_error_deg']:.3f} deg"
        )
    for w in result.warnings:
        lines.append(f"  WARNING: {w}")
    lines.append(f"  wrote {extra['file']} and {extra['csv']}")
    if extra.get("hint"):
        lines.append(f"  {extra['hint']}")
    lines.append(
        f"  published on {extra['published']['key']}: "
        f"{extra['published']['accepted_by']} running service(s) now use it"
    )
    return "\n".join(lines)


async def calibrate_aruco(settings: Settings, args: argparse.Namespace) -> int:
    board = settings.workspace.board
    opts = settings.calibrate.aruco
    samples = args.samples if args.samples is not None else opts.samples
    timeout_s = args.timeout if args.timeout is not None else opts.timeout_s
    if samples < 1 or not timeout_s > 0:
        print("calibrate aruco: --samples must be >= 1 and --timeout > 0", file=sys.stderr)
        return 2
    cal = ArucoCalibration(board, samples, opts.outlier_k, opts.min_depth_pixels)
    node = Node("calibrate", settings, announce=False)
    key = keys.camera_frame(settings.cell, settings.camera.id)
    try:
        if not await wait_linked(node.session):
            print(f"calibrate aruco: {unreachable(settings.zenoh)}", file=sys.stderr, flush=True)
            return 1
        print(
            f"calibrate aruco: waiting for markers {list(board.marker_ids)} "
            f"({board.marker_size_m * 100:g} cm, {board.dictionary}) on {key}, "
            f"{samples} samples each, up to {timeout_s:g} s",
            file=sys.stderr,
            flush=True,
        )
        last = await _collect(node, cal, timeout_s)
        try:
            _check_complete(cal, key, timeout_s, cal.frames)
            result = cal.result(settings.camera.id)
        except CalibrationError as exc:
            print(f"calibrate aruco: {exc}", file=sys.stderr, flush=True)
            return 1
        extra: dict[str, Any] = {}
        if last is not None and last.info.source == "synthetic":
            extra.update(truth_errors(result.corners(), result.workspace.frame, settings.sim))
            if settings.sim.board != board:
                result.warnings.append(
                    "the simulated cell renders sim.board but workspace.board differs: the "
                    "truth errors compare different boards"
                )
        path = workspace_path(settings, args.out, args.cell)
        csv_path = Path(args.csv) if args.csv else path.with_suffix(".csv")
        out = result.as_json()
        calibration = {
            "method": "aruco",
            "stamp": time.time(),
            "frames": cal.frames,
            "samples": samples,
            **{k: out[k] for k in ("markers", "board", "warnings")},
            **extra,
        }
        try:
            save_workspace(path, result.workspace, calibration)
            write_reference_csv(csv_path, result.estimates, settings.camera.id)
        except OSError as exc:
            print(
                f"calibrate aruco: cannot write the workspace ({exc}): pass --out FILE "
                "in a writable directory, or set workspace.file",
                file=sys.stderr,
            )
            return 1
        accepted = await publish_workspace(node, result.workspace)
        extra.update(
            file=str(path),
            csv=str(csv_path),
            published={"key": keys.workspace(settings.cell), "accepted_by": accepted},
        )
        hint = load_hint(settings, path)
        if hint:
            extra["hint"] = hint
        print(_human(result, extra), file=sys.stderr if args.json else sys.stdout, flush=True)
        if args.json:
            print(dumps({**out, **extra}), flush=True)
        return 0
    finally:
        await node.close()


def run_calibrate_aruco(settings: Settings, args: argparse.Namespace) -> int:
    return asyncio.run(calibrate_aruco(settings, args))
