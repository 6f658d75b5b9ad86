"""LiveWorkspace without Zenoh: published and edited workspaces replace the one in use, bad
ones are refused with the reason and the last good one stays."""

from __future__ import annotations

import os
from pathlib import Path
from typing import cast

import numpy as np

from services.runtime.node import Node
from services.workspace.file import save_workspace
from services.workspace.live import LiveWorkspace
from services.workspace.model import WorkspaceModel

CORNERS = np.array([[-0.4, 0.3, 1.2], [-0.4, -0.3, 1.2], [0.4, -0.3, 1.2], [0.4, 0.3, 1.2]])


class FakeNode:
    cell = "demo"

    def __init__(self) -> None:
        self.rejected: list[tuple[str, str, str]] = []

    def reject_kind(self, key: str, kind: str, detail: str) -> None:
        self.rejected.append((key, kind, detail))


def _live(tmp_path: Path) -> tuple[LiveWorkspace, FakeNode, list[WorkspaceModel], Path]:
    node = FakeNode()
    seen: list[WorkspaceModel] = []
    path = tmp_path / "ws.json"
    first = WorkspaceModel.from_corners("cam0", CORNERS, "sim")
    save_workspace(path, first)
    live = LiveWorkspace(cast(Node, node), first, path, 1.0, seen.append)
    return live, node, seen, path


def _touch_later(path: Path) -> None:
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10_000_000))


def test_a_published_workspace_replaces_the_current_one(tmp_path: Path) -> None:
    live, node, seen, _ = _live(tmp_path)
    moved = WorkspaceModel.from_corners("cam0", CORNERS + np.array([0.0, 0.0, 0.1]), "aruco")
    assert live.offer_message("deixis/demo/workspace", moved.to_message())
    assert live.current is seen[-1] and live.current.source == "aruco"
    assert not live.offer_message("k", moved.to_message())  # same corners: no change
    other_cam = WorkspaceModel.from_corners("cam1", CORNERS, "aruco").to_message()
    assert not live.offer_message("k", other_cam) and not node.rejected  # not ours, not bad


def test_collinear_published_corners_are_refused_and_the_last_good_kept(tmp_path: Path) -> None:
    live, node, seen, _ = _live(tmp_path)
    msg = WorkspaceModel.from_corners("cam0", CORNERS).to_message()
    for i, c in enumerate(msg.corners):
        c.x, c.y, c.z = 0.1 * i, 0.0, 1.0
    assert not live.offer_message("deixis/demo/workspace", msg)
    assert node.rejected[0][1] == "bad_workspace" and "collinear" in node.rejected[0][2]
    assert np.allclose(live.current.corners, CORNERS) and not seen


def test_the_file_is_reloaded_when_it_changes_and_a_bad_one_refused(tmp_path: Path) -> None:
    live, node, seen, path = _live(tmp_path)
    assert not live.check_file()  # unchanged since start
    path.write_text('{"workspace": {"camera_id": "cam0", "corners": [[0,0,1], [0,0,1]]}}')
    _touch_later(path)
    assert not live.check_file()
    assert node.rejected[-1][1] == "bad_workspace_file"
    assert "expected 3 or 4 corners" in node.rejected[-1][2]
    assert np.allclose(live.current.corners, CORNERS)
    save_workspace(path, WorkspaceModel.from_corners("cam0", CORNERS * 1.1, "web"))
    _touch_later(path)
    assert live.check_file()
    assert live.current.source == "web" and np.allclose(live.current.corners, CORNERS * 1.1)
    path.unlink()
    assert not live.check_file() and live.current.source == "web"  # gone: keep using it
    assert len(seen) == 1
