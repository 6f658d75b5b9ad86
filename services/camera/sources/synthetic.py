"""The simulated cell as a camera source: frames rendered on demand, truth alongside."""

from __future__ import annotations

import time

from schemas.camera import CameraInfo, DistortionModel
from schemas.sim import SimTruth
from schemas.workspace import Workspace
from services.camera.sources.base import Capture
from services.sim.cell import SimFrame, SimulatedCell
from services.sim.scene import board_corners_camera
from services.workspace.model import WorkspaceModel
from settings.sim import SimConfig


class SyntheticSource:
    """Renders frame `seq` of the simulated cell; the camera service paces it to the fps."""

    paced = False

    def __init__(
        self, config: SimConfig, camera_id: str, width: int, height: int, fps: float
    ) -> None:
        self._camera_id = camera_id
        self._config = config
        self._fps = fps
        self.cell = SimulatedCell(config, width, height, fps)
        self._seq = 0

    def open(self) -> CameraInfo:
        intr = self.cell.intrinsics
        return CameraInfo(
            camera_id=self._camera_id,
            width=intr.width,
            height=intr.height,
            fx=intr.fx,
            fy=intr.fy,
            ppx=intr.ppx,
            ppy=intr.ppy,
            model=DistortionModel(intr.model),
            coeffs=intr.coeffs,
            depth_scale=self.cell.depth_scale,
            fps=self._fps,
            source="synthetic",
            stamp=time.time(),
        )

    def seek(self, seq: int) -> None:
        """Next read renders this seq (the service keeps simulated time on the wall clock)."""
        self._seq = seq

    def read(self) -> Capture:
        frame = self.cell.render(self._seq)
        self._seq += 1
        # Stamped when rendered, as a device stamps at exposure: latency excludes render time.
        return Capture(frame.color, frame.depth, time.time(), {"sim": frame})

    def workspace(self) -> Workspace:
        """The simulated board's corners as the camera sees them: the sim's own calibration."""
        corners = board_corners_camera(self._config)
        return WorkspaceModel.from_corners(self._camera_id, corners, "sim").to_message()

    def close(self) -> None:
        return None


def truth_message(frame: SimFrame, camera_id: str, stamp: float) -> SimTruth:
    """The wire form of a frame's truth, stamped like the frame."""
    return frame.truth.to_message(camera_id, frame.seq, stamp)
