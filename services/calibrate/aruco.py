"""ArUco calibration as pure computation: frames in, a workspace and its report out.

`ArucoCalibration.add_frame` measures the board's corner markers in each frame until every
marker has ``samples`` poses; `result()` averages them (median-based outlier rejection),
builds the workspace from the marker centres in the reference order (100 lower-left = the
workplane origin, 101 upper-left = its y direction, 102, 103) and checks the board's shape.
No Zenoh and no files, so the simulated cell can drive it directly in tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from services.calibrate.averaging import MarkerEstimate, combine
from services.calibrate.checks import CORNER_NAMES, BoardReport, check_board, check_marker_size
from services.calibrate.markers import MarkerDetector, MarkerObservation, observe
from services.geometry import Intrinsics
from services.workspace.model import WorkspaceModel
from settings.board import BoardConfig


class CalibrationError(RuntimeError):
    """The calibration cannot finish; the message names what is missing and what to check."""


def marker_label(board: BoardConfig, marker_id: int) -> str:
    """'100 (lower-left)': the id and where on the board it belongs."""
    return f"{marker_id} ({CORNER_NAMES[board.marker_ids.index(marker_id)]})"


def missing_marker_advice(board: BoardConfig) -> str:
    return (
        "check the lighting (no glare or deep shadow on the marker), that the marker is in "
        "the camera's view and not covered (occlusion: arms, objects, the board's edge), and "
        f"the size and dictionary settings: workspace.board.marker_size_m = "
        f"{board.marker_size_m:g} m, workspace.board.dictionary = {board.dictionary}, ids "
        f"{list(board.marker_ids)} (print the board with `deixis board`)"
    )


@dataclass
class CalibrationResult:
    """Averaged markers (corner order), the workspace they make and what looks wrong."""

    estimates: list[MarkerEstimate]
    workspace: WorkspaceModel
    report: BoardReport
    board: BoardConfig
    warnings: list[str] = field(default_factory=list)

    def corners(self) -> dict[int, NDArray[np.float64]]:
        return {e.marker_id: e.position for e in self.estimates}

    def as_json(self) -> dict[str, Any]:
        """The issue's JSON shape: corners, plane, frame (+ markers, board, warnings)."""
        ws = self.workspace
        return {
            "corners": {str(e.marker_id): [float(v) for v in e.position] for e in self.estimates},
            "plane": {
                "normal": [float(v) for v in ws.plane.normal],
                "d": float(ws.plane.d),
                "residual_m": float(ws.plane.residual_m),
            },
            "frame": {
                "origin": [float(v) for v in ws.frame.origin],
                "quaternion": [float(v) for v in ws.frame.quaternion],
            },
            "markers": {
                str(e.marker_id): {
                    "samples": e.samples,
                    "used": e.used,
                    "rejected": e.rejected,
                    "method": e.method,
                    "spread_m": e.spread_m,
                    "quaternion": [float(v) for v in e.quaternion],
                    "pnp_position": [float(v) for v in e.pnp_position],
                    "size_m": e.size_m,
                }
                for e in self.estimates
            },
            "board": self.report.as_json(),
            "warnings": list(self.warnings),
        }


class ArucoCalibration:
    """Collects marker observations frame by frame; one instance per calibration run."""

    def __init__(
        self,
        board: BoardConfig,
        samples: int = 20,
        outlier_k: float = 3.0,
        min_depth_pixels: int = 30,
    ) -> None:
        self.board = board
        self.samples = samples
        self.outlier_k = outlier_k
        self.min_depth_pixels = min_depth_pixels
        self.detector = MarkerDetector(board.dictionary)
        self.observations: dict[int, list[MarkerObservation]] = {m: [] for m in board.marker_ids}
        self.frames = 0

    def add_frame(
        self,
        rgb: NDArray[np.uint8],
        depth: NDArray[np.uint16] | None,
        depth_scale: float,
        intr: Intrinsics,
    ) -> set[int]:
        """Measure one frame; returns the ids that got a new sample."""
        self.frames += 1
        wanted = tuple(m for m in self.board.marker_ids if len(self.observations[m]) < self.samples)
        if not wanted:
            return set()
        seen = observe(
            rgb,
            depth,
            depth_scale,
            intr,
            self.detector,
            wanted,
            self.board.marker_size_m,
            self.min_depth_pixels,
        )
        for mid, obs in seen.items():
            self.observations[mid].append(obs)
        return set(seen)

    def counts(self) -> dict[int, int]:
        return {m: len(v) for m, v in self.observations.items()}

    def done(self) -> bool:
        return all(n >= self.samples for n in self.counts().values())

    def missing(self) -> list[int]:
        """Markers never seen so far."""
        return [m for m, n in self.counts().items() if n == 0]

    def result(self, camera_id: str) -> CalibrationResult:
        """Average and check; every marker needs at least one sample."""
        missing = self.missing()
        if missing:
            names = ", ".join(marker_label(self.board, m) for m in missing)
            raise CalibrationError(
                f"marker{'s' if len(missing) > 1 else ''} {names} not seen in "
                f"{self.frames} frames: {missing_marker_advice(self.board)}"
            )
        estimates = [combine(self.observations[m], self.outlier_k) for m in self.board.marker_ids]
        corners = np.array([e.position for e in estimates])
        workspace = WorkspaceModel.from_corners(camera_id, corners, "aruco")
        labels = [marker_label(self.board, m) for m in self.board.marker_ids]
        report = check_board(corners, labels, (self.board.width_m, self.board.height_m))
        warnings = list(report.warnings)
        for e in estimates:
            if e.samples < self.samples:
                warnings.append(
                    f"marker {marker_label(self.board, e.marker_id)}: only {e.samples} of "
                    f"{self.samples} samples"
                )
            if e.method == "pnp":
                warnings.append(
                    f"marker {marker_label(self.board, e.marker_id)}: no usable depth under it, "
                    "its position is the PnP pose alone (centimetres off in range)"
                )
            size = check_marker_size(e.size_m, self.board.marker_size_m, str(e.marker_id))
            if size:
                warnings.append(size)
        return CalibrationResult(estimates, workspace, report, self.board, warnings)
