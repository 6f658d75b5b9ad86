"""Hand a new workspace to the cell: the file for the next start, a publication for running services.

Both calibrators end here. The publication on `deixis/{cell}/workspace` is followed by a query
of the same key, so the calibrator can say how many running services now answer with the new
corners (0 when none is running, which is fine: they read the file when they start).
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np

from schemas import keys
from schemas.codec import DecodeError, decode
from schemas.workspace import Workspace
from services.runtime.node import Node
from services.workspace.model import WorkspaceModel
from settings import Settings
from settings.paths import default_file

DEFAULT_NAME = "workspace.json"


def workspace_path(settings: Settings, out: str | None, cell_file: str | None) -> Path:
    """--out, else `workspace.file` (what the services load), else beside the user's cell file
    or in the state directory (settings.paths); never the current directory."""
    if out or settings.workspace.file:
        return Path(out or settings.workspace.file or "")
    return default_file(DEFAULT_NAME, cell_file, settings.cell)


def load_hint(settings: Settings, path: Path) -> str | None:
    """What to set so the services load `path` at start, when the cell does not name it yet."""
    if settings.workspace.file and Path(settings.workspace.file).resolve() == path.resolve():
        return None
    return f'the services load it at start once the cell file says workspace.file = "{path}"'


async def publish_workspace(node: Node, model: WorkspaceModel, confirm_s: float = 1.5) -> int:
    """Publish and count the services that answer the workspace queryable with these corners."""
    pub = node.publisher(keys.workspace(node.cell), block=True)
    msg = model.to_message()
    pub.put(msg)
    deadline = asyncio.get_running_loop().time() + confirm_s
    accepted = 0
    while True:
        await asyncio.sleep(0.2)
        accepted = 0
        for raw in await node.get(keys.workspace(node.cell), timeout_s=0.5, every_reply=True):
            try:
                got = decode(raw.payload, Workspace, raw.encoding)
            except DecodeError:
                continue
            if got.camera_id == msg.camera_id and _same_corners(got, msg):
                accepted += 1
        if accepted or asyncio.get_running_loop().time() >= deadline:
            return accepted


def _same_corners(a: Workspace, b: Workspace) -> bool:
    ca = np.array([c.as_tuple() for c in a.corners])
    cb = np.array([c.as_tuple() for c in b.corners])
    return ca.shape == cb.shape and bool(np.allclose(ca, cb, atol=1e-9))
