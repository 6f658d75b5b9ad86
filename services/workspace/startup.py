"""Which workspace a service starts with: the calibrated file, else the cell's corners, else the sim.

A file that is set but unusable is refused with the reason and the next source is used; with
no usable source at all the service cannot point at anything and stops (`ServiceFatal`).
"""

from __future__ import annotations

import logging

from services.geometry import GeometryError
from services.runtime.lifecycle import ServiceFatal
from services.workspace.file import WorkspaceFileError, load_workspace
from services.workspace.model import WorkspaceModel
from settings import Settings

log = logging.getLogger(__name__)


def initial_workspace(settings: Settings) -> WorkspaceModel:
    """The first usable of: `workspace.file`, `workspace.corners`, the simulated cell's board."""
    cam = settings.camera.id
    ws = settings.workspace
    refused = ""
    if ws.file:
        try:
            model = load_workspace(ws.file, cam)
            log.info("workspace from %s (source %s)", ws.file, model.source)
            return model
        except WorkspaceFileError as exc:
            refused = f"workspace file refused: {exc}"
            log.error("%s; falling back to the next source", refused)
    if ws.corners:
        try:
            return WorkspaceModel.from_corners(cam, ws.corners, "cell")
        except GeometryError as exc:
            raise ServiceFatal(f"workspace.corners cannot be used: {exc}") from exc
    if settings.camera.source == "synthetic":
        from services.sim.scene import board_corners_camera

        return WorkspaceModel.from_corners(cam, board_corners_camera(settings.sim), "sim")
    raise ServiceFatal(
        (f"{refused}; " if refused else "")
        + "no workspace: run `deixis calibrate aruco` or `deixis calibrate web` and set "
        "workspace.file, or set workspace.corners in the cell file (4 corners, camera frame, "
        "metres: lower-left, upper-left, upper-right, lower-right)"
    )
