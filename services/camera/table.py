"""The source's own table on `deixis/{cell}/workspace`, as a calibrator would publish it.

Only a source that knows its table (the simulated cell) has one, and only a cell with no
calibrated workspace (neither `workspace.file` nor `workspace.corners`) uses it. It is put once
at start and answered to queries (a pointer started later asks), until another publisher's
Workspace for this camera appears on the key: a calibrator's table supersedes the source's.
"""

from __future__ import annotations

import logging

from schemas import keys
from schemas.workspace import Workspace
from services.runtime.bridge import Policy
from services.runtime.node import Node, QueryIn

log = logging.getLogger(__name__)


class SourceTable:
    def __init__(self, node: Node, table: Workspace) -> None:
        self.node = node
        self.table: Workspace | None = table
        self._key = keys.workspace(node.cell)

    async def run(self) -> None:
        """Publish, then answer and watch until cancelled."""
        self.node.queryable(self._key, self._answer)
        sub = self.node.subscribe(self._key, Workspace, Policy.FIFO, maxsize=16)
        assert self.table is not None
        self.node.publisher(self._key).put(self.table)
        async for item in sub:
            if self.superseded_by(item.msg):
                log.info("a published workspace supersedes the source's own table")

    def superseded_by(self, msg: Workspace) -> bool:
        """True (once) when `msg` is another publisher's table for this camera."""
        mine = self.table
        if mine is None or msg.camera_id != mine.camera_id or msg.corners == mine.corners:
            return False
        self.table = None
        return True

    async def _answer(self, _: QueryIn) -> Workspace | None:
        return self.table
