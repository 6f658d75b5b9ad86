"""Where the board's targets really are: the mean of many ArUco detections of their markers.

On a live cell the accuracy protocol's ground truth is not a number in a config file but the
printed board as the camera sees it (the reference: ten ArUco targets on the table, each the
mean over N = 100 samples). Every target carries a marker centred on it
(`BoardConfig.target_marker_ids`), measured exactly as the calibration measures the corner
markers (services/calibrate/markers.py: IPPE_SQUARE, then the ray through the marker's image
centre met with the depth plane under it) and averaged with the same outlier rejection
(services/calibrate/averaging.py).

The pure part (`detect_targets`, `TargetSampler`, `target_truths`) takes frames and gives
points; `measure_targets` feeds it the running camera's frames over Zenoh.
"""

from __future__ import annotations

import asyncio
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from schemas import keys
from schemas.workspace import Workspace
from services.calibrate.averaging import combine
from services.calibrate.frames import marker_frames
from services.calibrate.markers import MarkerDetector, MarkerObservation, observe
from services.geometry import GeometryError, Intrinsics
from services.runtime.node import Node
from services.workspace.model import WorkspaceModel
from settings import Settings
from settings.board import BoardConfig

F64 = NDArray[np.float64]
#: Called with the detections so far per target name (board order).
Progress = Callable[[Mapping[str, int]], None]

PROGRESS_INTERVAL_S = 0.5
#: How much longer than the frames the workspace query may take.
WORKSPACE_GRACE_S = 3.0


class TargetTruthError(RuntimeError):
    """The targets cannot be measured; the message names which and what to check."""


@dataclass(frozen=True)
class TargetTruth:
    """One target's measured position: the robust mean of its marker's centre over frames."""

    camera: F64  # (3,) camera frame, metres
    workplane: F64  # (3,) workplane frame (through the workspace in use), metres
    detections: int  # frames in which the marker was measured with depth
    std_m: float  # RMS distance of the kept detections from their mean (3D), metres
    rejected: int = 0  # detections dropped as outliers


def target_marker_ids(board: BoardConfig, names: Sequence[str]) -> dict[str, int]:
    """Each wanted target's marker id; a target that is unknown or has no marker is an error."""
    unknown = [n for n in names if n not in board.targets]
    if unknown:
        raise TargetTruthError(
            f"unknown targets {unknown}: the board (workspace.board.targets) has "
            f"{list(board.targets)}"
        )
    unmarked = [n for n in names if n not in board.target_marker_ids]
    if unmarked:
        raise TargetTruthError(
            f"targets {unmarked} carry no ArUco marker (workspace.board.target_marker_ids), so "
            "their position cannot be measured"
        )
    return {n: board.target_marker_ids[n] for n in names}


def detect_targets(
    rgb: NDArray[np.uint8],
    depth: NDArray[np.uint16] | None,
    depth_scale: float,
    intr: Intrinsics,
    board: BoardConfig,
    names: Sequence[str],
    detector: MarkerDetector | None = None,
    min_depth_pixels: int = 30,
) -> dict[str, MarkerObservation]:
    """The wanted targets' markers measurable in one frame, by target name (camera frame)."""
    ids = target_marker_ids(board, names)
    by_id = {mid: name for name, mid in ids.items()}
    seen = observe(
        rgb,
        depth,
        depth_scale,
        intr,
        detector or MarkerDetector(board.dictionary),
        tuple(by_id),
        board.target_marker_size_m,
        min_depth_pixels,
    )
    return {by_id[mid]: obs for mid, obs in seen.items()}


def missing_target_advice(board: BoardConfig) -> str:
    return (
        "check that the target is in the camera's view and not covered (an object on the board, "
        "the operator's arm or hand: stand back while the targets are measured), the lighting "
        "(no glare or deep shadow), and the board settings: workspace.board.target_marker_size_m "
        f"= {board.target_marker_size_m:g} m, workspace.board.dictionary = {board.dictionary}, "
        "workspace.board.target_marker_ids (print the board with `deixis board`)"
    )


class TargetSampler:
    """Collects target-marker observations frame by frame; one instance per measurement.

    Only depth-corrected observations count: a small marker's PnP pose alone is centimetres
    off along the viewing ray, far too coarse for a ground truth.
    """

    def __init__(
        self,
        board: BoardConfig,
        names: Sequence[str],
        samples: int,
        outlier_k: float = 3.0,
        min_depth_pixels: int = 30,
    ) -> None:
        if samples < 1:
            raise ValueError(f"samples must be >= 1, got {samples}")
        self.board = board
        self.ids = target_marker_ids(board, names)
        self.samples = samples
        self.outlier_k = outlier_k
        self.min_depth_pixels = min_depth_pixels
        self.detector = MarkerDetector(board.dictionary)
        self.observations: dict[str, list[MarkerObservation]] = {n: [] for n in self.ids}
        self.without_depth: dict[str, int] = {n: 0 for n in self.ids}
        self.frames = 0

    def add_frame(
        self,
        rgb: NDArray[np.uint8],
        depth: NDArray[np.uint16] | None,
        depth_scale: float,
        intr: Intrinsics,
    ) -> set[str]:
        """Measure one frame; returns the targets that got a new sample."""
        self.frames += 1
        wanted = [n for n, obs in self.observations.items() if len(obs) < self.samples]
        if not wanted:
            return set()
        seen = detect_targets(
            rgb,
            depth,
            depth_scale,
            intr,
            self.board,
            wanted,
            self.detector,
            self.min_depth_pixels,
        )
        got: set[str] = set()
        for name, obs in seen.items():
            if obs.method != "depth":
                self.without_depth[name] += 1
                continue
            self.observations[name].append(obs)
            got.add(name)
        return got

    def counts(self) -> dict[str, int]:
        return {n: len(v) for n, v in self.observations.items()}

    def done(self) -> bool:
        return all(n >= self.samples for n in self.counts().values())

    def missing(self) -> list[str]:
        """Targets with no usable detection so far."""
        return [n for n, c in self.counts().items() if c == 0]

    def label(self, name: str) -> str:
        return f"{name} (marker {self.ids[name]})"

    def result(self, workspace: WorkspaceModel) -> dict[str, TargetTruth]:
        """Average every target; each needs at least one depth-corrected detection."""
        missing = self.missing()
        if missing:
            raise TargetTruthError(self._missing_message(missing))
        return {
            name: target_truth(obs, workspace, self.outlier_k)
            for name, obs in self.observations.items()
        }

    def _missing_message(self, missing: Sequence[str]) -> str:
        blind = [n for n in missing if self.without_depth[n] > 0]
        unseen = [n for n in missing if self.without_depth[n] == 0]
        parts = []
        if unseen:
            names = ", ".join(self.label(n) for n in unseen)
            parts.append(
                f"target marker{'s' if len(unseen) > 1 else ''} {names} not seen in "
                f"{self.frames} frames: {missing_target_advice(self.board)}"
            )
        if blind:
            names = ", ".join(f"{self.label(n)} ({self.without_depth[n]}x)" for n in blind)
            parts.append(
                f"target marker{'s' if len(blind) > 1 else ''} {names} seen but never with "
                f"{self.min_depth_pixels} valid depth pixels under it: is the depth stream on and "
                "aligned to colour, and the marker within the depth range?"
            )
        return "; ".join(parts)


def target_truth(
    observations: Sequence[MarkerObservation], workspace: WorkspaceModel, outlier_k: float = 3.0
) -> TargetTruth:
    """One target from its marker's observations: robust mean, spread, workplane position."""
    est = combine(observations, outlier_k)
    camera = np.asarray(est.position, dtype=np.float64)
    workplane = np.asarray(workspace.to_workplane(camera[None, :])[0], dtype=np.float64)
    return TargetTruth(camera, workplane, est.samples, est.spread_m, est.rejected)


def stderr_progress(samples: int, prefix: str = "targets") -> Progress:
    """A progress callback: one stderr line per change of the counts, at most every 0.5 s."""
    last = [0.0]
    shown: list[dict[str, int]] = [{}]

    def show(counts: Mapping[str, int]) -> None:
        now = time.monotonic()
        done = all(c >= samples for c in counts.values())
        if dict(counts) == shown[0] or (not done and now - last[0] < PROGRESS_INTERVAL_S):
            return
        last[0], shown[0] = now, dict(counts)
        parts = "  ".join(f"{n} {c}/{samples}" for n, c in counts.items())
        print(f"{prefix}: {parts}", file=sys.stderr, flush=True)

    return show


async def _workspace_in_use(node: Node, settings: Settings, timeout_s: float) -> WorkspaceModel:
    """The workspace the running services use, asked until one answers or the time is up (a
    session just opened does not see the others' queryables at once)."""
    key = keys.workspace(settings.cell)
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    msg = None
    while msg is None and loop.time() < deadline:
        msg = await node.get_message(key, Workspace, timeout_s=1.0)
        if msg is None:
            await asyncio.sleep(0.2)
    if msg is None:
        raise TargetTruthError(
            f"no workspace answered on {key} within {timeout_s:g} s: the workplane positions need "
            "the workspace in use (is the pointer running, with a calibrated table: "
            "`deixis calibrate aruco`?)"
        )
    if msg.camera_id != settings.camera.id:
        raise TargetTruthError(
            f"the workspace on {key} is camera {msg.camera_id!r}'s, not {settings.camera.id!r}'s"
        )
    try:
        return WorkspaceModel.from_message(msg)
    except GeometryError as exc:
        raise TargetTruthError(f"the workspace on {key} is unusable: {exc}") from exc


async def measure_targets(
    node: Node,
    settings: Settings,
    names: list[str],
    samples: int,
    timeout_s: float,
    progress: Progress | None = None,
) -> dict[str, TargetTruth]:
    """Every named target's position from ``samples`` detections of its marker on the camera.

    Reads frames until each target has ``samples`` depth-corrected detections or ``timeout_s``
    passes (counted from the first frame, so a camera still starting does not eat it; the first
    frame is waited for as long). A target with fewer detections is averaged over what it got;
    one never found raises `TargetTruthError` naming it and what to check. The board is
    ``settings.workspace.board`` (what was printed), the workplane the workspace in use.
    """
    if samples < 1 or not timeout_s > 0:
        raise ValueError(f"need samples >= 1 and timeout_s > 0, got {samples} and {timeout_s}")
    opts = settings.calibrate.aruco
    sampler = TargetSampler(
        settings.workspace.board, names, samples, opts.outlier_k, opts.min_depth_pixels
    )
    # Asked beside the frames; as long as they may take (first frame, then the timeout).
    asking = asyncio.create_task(
        _workspace_in_use(node, settings, 2 * timeout_s + WORKSPACE_GRACE_S)
    )
    key = keys.camera_frame(settings.cell, settings.camera.id)

    def finished() -> bool:
        # No usable workspace: said below, no point in more frames.
        return sampler.done() or (asking.done() and asking.exception() is not None)

    frames = marker_frames(node, timeout_s, finished)
    try:
        async for f in frames:
            await asyncio.to_thread(
                sampler.add_frame, f.rgb, f.depth, f.frame.info.depth_scale, f.intr
            )
            if progress is not None:
                progress(sampler.counts())
        failed = asking.done() and asking.exception() is not None
        if sampler.frames == 0 and not failed:
            raise TargetTruthError(
                f"no camera frames on {key} within {timeout_s:g} s: is the camera running "
                "(`deixis up`, or `deixis run camera`) with the same cell and zenoh settings?"
            )
        workspace = await asking
    finally:
        await frames.aclose()
        asking.cancel()
    try:
        return sampler.result(workspace)
    except TargetTruthError as exc:
        raise TargetTruthError(f"after {timeout_s:g} s: {exc}") from None
