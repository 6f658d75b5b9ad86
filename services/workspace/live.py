"""The workspace a running service uses: replaced by published or edited ones, last good kept.

A service (pointer, snap) builds one `LiveWorkspace` and runs it beside its work; one that works
without a table until one comes (orchestrator, view, ros2) runs `follow`. It answers
`deixis/{cell}/workspace` as a queryable, accepts a new Workspace published on that key by a
calibrator, and reloads the workspace file when it changes. Anything unusable (another
camera, collinear corners, a malformed file) is refused with the reason, counted as a
rejection in the service status and logged; the workspace in use does not change.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from schemas import keys
from schemas.workspace import Workspace
from services.geometry import GeometryError
from services.runtime.bridge import Policy, Subscription
from services.runtime.lifecycle import ServiceFatal
from services.runtime.node import Node, QueryIn
from services.workspace.file import WorkspaceFileError, load_workspace
from services.workspace.model import WorkspaceModel
from services.workspace.startup import configured_workspace, published_workspace

log = logging.getLogger(__name__)

Listener = Callable[[WorkspaceModel], None]


def _same(a: WorkspaceModel, b: WorkspaceModel) -> bool:
    return a.corners.shape == b.corners.shape and bool(np.allclose(a.corners, b.corners, atol=1e-9))


class LiveWorkspace:
    """Holds the current workspace; `run()` serves and updates it until cancelled."""

    def __init__(
        self,
        node: Node,
        initial: WorkspaceModel,
        file: str | Path | None = None,
        watch_s: float = 1.0,
        on_change: Listener | None = None,
    ) -> None:
        self.node = node
        self.current = initial
        self.file = Path(file) if file else None
        self.watch_s = watch_s
        self.on_change = on_change
        self.changes = 0
        self._key = keys.workspace(node.cell)
        self._stamp = self.current.to_message()
        self._file_state = self._file_signature()

    def accept(self, model: WorkspaceModel, origin: str) -> bool:
        """Use `model` from now on (False when it is the workspace already in use)."""
        if _same(model, self.current):
            return False
        self.current = model
        self._stamp = model.to_message()
        self.changes += 1
        log.info("workspace from %s now in use (source %s)", origin, model.source)
        if self.on_change is not None:
            self.on_change(model)
        return True

    def offer_message(self, key: str, msg: Workspace) -> bool:
        """A published Workspace: accepted, or refused with the reason (last good kept)."""
        cam = self.current.camera_id
        if msg.camera_id != cam:
            # Another camera's table on the shared key: not an error, not ours either.
            return False
        try:
            model = WorkspaceModel.from_message(msg)
        except GeometryError as exc:
            self.node.reject_kind(
                key, "bad_workspace", f"refused, keeping the last good one: {exc}"
            )
            return False
        return self.accept(model, key)

    def check_file(self) -> bool:
        """Reload the file if it changed since last looked at; refuse a bad one."""
        if self.file is None:
            return False
        state = self._file_signature()
        if state == self._file_state:
            return False
        self._file_state = state
        if state is None:
            log.warning("workspace file %s disappeared; keeping the workspace in use", self.file)
            return False
        try:
            model = load_workspace(self.file, self.current.camera_id)
        except WorkspaceFileError as exc:
            self.node.reject_kind(
                str(self.file), "bad_workspace_file", f"refused, keeping the last good one: {exc}"
            )
            return False
        return self.accept(model, str(self.file))

    def _file_signature(self) -> tuple[int, int] | None:
        if self.file is None:
            return None
        try:
            st = self.file.stat()
        except OSError:
            return None
        return (st.st_mtime_ns, st.st_size)

    async def _answer(self, _: QueryIn) -> Workspace:
        return self._stamp

    async def run(self) -> None:
        """Serve the queryable, take published workspaces and watch the file, until cancelled."""
        self.node.queryable(self._key, self._answer)
        sub = self.node.subscribe(self._key, Workspace, Policy.FIFO, maxsize=16)
        tasks = [asyncio.create_task(self._listen(sub))]
        if self.file is not None and self.watch_s > 0:
            tasks.append(asyncio.create_task(self._watch()))
        try:
            await asyncio.gather(*tasks)
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)

    async def _listen(self, sub: Subscription[Workspace]) -> None:
        async for item in sub:
            self.offer_message(item.key, item.msg)

    async def _watch(self) -> None:
        while True:
            await asyncio.sleep(self.watch_s)
            self.check_file()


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
