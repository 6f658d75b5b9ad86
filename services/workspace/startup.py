"""Which workspace a service starts with: the calibrated file, else the cell's corners, else the
Workspace someone publishes (a calibrator, or a camera source that knows its table, such as the
simulated cell's).

A file that is set but unusable is refused with the reason and the next source is used. With
neither file nor corners the service waits for a published Workspace of its camera, saying
every `WAIT_LOG_S` (first after `FIRST_LOG_S`) what it waits for and how to give it one.
"""

from __future__ import annotations

import asyncio
import logging
import time

from schemas import keys
from schemas.workspace import Workspace
from services.geometry import GeometryError
from services.runtime.bridge import Policy
from services.runtime.lifecycle import ServiceFatal
from services.runtime.node import Node
from services.workspace.file import WorkspaceFileError, load_workspace
from services.workspace.model import WorkspaceModel
from settings import Settings

log = logging.getLogger(__name__)

#: How often to ask the network for a workspace while none has come; when to say so first,
#: and how often after that.
QUERY_EVERY_S = 1.0
FIRST_LOG_S = 3.0
WAIT_LOG_S = 10.0
HINT = (
    "run `deixis calibrate aruco` or `deixis calibrate web` and set workspace.file, or set "
    "workspace.corners in the cell file (4 corners, camera frame, metres: lower-left, "
    "upper-left, upper-right, lower-right)"
)


def configured_workspace(settings: Settings) -> WorkspaceModel | None:
    """The first usable of `workspace.file` and `workspace.corners`; None when neither is set.

    A file that is set but refused falls back to the corners; with no corners either the cell
    asked for a table it cannot have, and the service stops with the reason (`ServiceFatal`).
    """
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
    if refused:
        raise ServiceFatal(f"{refused}; no workspace: {HINT}")
    return None


def usable(msg: Workspace, camera_id: str) -> WorkspaceModel | None:
    if msg.camera_id != camera_id:
        return None
    try:
        return WorkspaceModel.from_message(msg)
    except GeometryError as exc:
        log.warning("a published workspace was refused: %s", exc)
        return None


async def published_workspace(node: Node, camera_id: str) -> WorkspaceModel:
    """Wait for a Workspace of `camera_id`: published on the key, or answered to a query."""
    key = keys.workspace(node.cell)
    sub = node.subscribe(key, Workspace, Policy.FIFO, maxsize=16)

    async def first_published() -> WorkspaceModel:
        while True:
            model = usable((await sub.receive()).msg, camera_id)
            if model is not None:
                return model

    listener = asyncio.create_task(first_published())
    started = time.monotonic()
    next_log = FIRST_LOG_S
    try:
        while True:
            answer = await node.get_message(key, Workspace, timeout_s=QUERY_EVERY_S)
            model = usable(answer, camera_id) if answer is not None else None
            if model is None:
                done, _ = await asyncio.wait({listener}, timeout=QUERY_EVERY_S)
                model = listener.result() if done else None
            if model is not None:
                log.info("workspace published on %s (source %s)", key, model.source)
                return model
            waited = time.monotonic() - started
            if waited >= next_log:
                next_log += WAIT_LOG_S
                log.warning("no workspace for camera %s after %.0f s: %s", camera_id, waited, HINT)
    finally:
        listener.cancel()
        await asyncio.gather(listener, return_exceptions=True)
        sub.close()


async def initial_workspace(node: Node) -> WorkspaceModel:
    """The configured workspace, else the first published one."""
    return configured_workspace(node.settings) or await published_workspace(
        node, node.settings.camera.id
    )
