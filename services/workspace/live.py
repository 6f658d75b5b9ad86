"""The workspace a running service uses: replaced by published or edited ones, last good kept.

A service (pointer, snap) builds one `LiveWorkspace` and runs it beside its work; one that works
without a table until one comes (orchestrator, view, ros2) runs `follow`. It answers
`deixis/{cell}/workspace` as a queryable, accepts a new Workspace published on that key by a
calibrator, and reloads the workspace file when it changes (services/workspace/follower.py). Anything unusable (another
camera, collinear corners, a malformed file) is refused with the reason, counted as a
rejection in the service status and logged; the workspace in use does not change.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from schemas import keys
from schemas.workspace import Workspace
from services.runtime.lifecycle import ServiceFatal
from services.runtime.node import Node
from services.workspace.file import load_workspace
from services.workspace.follower import Follower
from services.workspace.model import WorkspaceModel
from services.workspace.startup import configured_workspace, published_workspace

log = logging.getLogger(__name__)

Listener = Callable[[WorkspaceModel], None]


class LiveWorkspace(Follower[WorkspaceModel, Workspace]):
    """Holds the current workspace (never None: a service starts with one); `run()` serves
    and updates it until cancelled."""

    what = "workspace"
    message = Workspace
    bad_message_kind = "bad_workspace"
    bad_file_kind = "bad_workspace_file"
    current: WorkspaceModel

    def __init__(
        self,
        node: Node,
        initial: WorkspaceModel,
        file: str | Path | None = None,
        watch_s: float = 1.0,
        on_change: Listener | None = None,
    ) -> None:
        super().__init__(node, keys.workspace(node.cell), initial, file, watch_s, on_change)

    def load(self, file: Path) -> WorkspaceModel:
        return load_workspace(file, self.current.camera_id)

    def from_message(self, msg: Workspace) -> WorkspaceModel | None:
        if msg.camera_id != self.current.camera_id:
            return None  # another camera's table on the shared key: not an error, not ours
        return WorkspaceModel.from_message(msg)

    def to_message(self, model: WorkspaceModel) -> Workspace:
        return model.to_message()

    def same(self, a: WorkspaceModel, b: WorkspaceModel) -> bool:
        return a.corners.shape == b.corners.shape and bool(
            np.allclose(a.corners, b.corners, atol=1e-9)
        )

    def describe(self, model: WorkspaceModel) -> str:
        return f"source {model.source}"


async def follow(node: Node, on_change: Listener) -> None:
    """For a service that works without a table until one comes (the orchestrator, the view, the
    ROS 2 node): the configured workspace or else the first published one, then every new one,
    answering the workspace queryable as the pointer does, so a calibrator counts it among the
    services that took its table. Runs until cancelled."""
    s = node.settings
    try:
        model = configured_workspace(s)
    except ServiceFatal as exc:  # the service serves on without a table; one may be published
        log.error("%s; waiting for a published workspace", exc)
        model = None
    if model is None:
        model = await published_workspace(node, s.camera.id)
    on_change(model)
    await LiveWorkspace(node, model, s.workspace.file, s.workspace.watch_s, on_change).run()
