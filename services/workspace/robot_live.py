"""The robot frame a running service uses: from `robot.file`, a publication or a late query.

Like `LiveWorkspace`: it answers `deixis/{cell}/robot/frame` (once it knows a frame), takes a
RobotFrame published there by `deixis calibrate robot`, and reloads `robot.file` when it
changes. At start it loads the file, else asks the cell once (a service that already has one
answers). Unusable input is counted as a rejection with the reason and logged; the frame in
use does not change. No frame at all is fine: robot-frame fields stay None.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from pathlib import Path

from schemas import keys
from schemas.robot import RobotFrame
from services.geometry import GeometryError
from services.runtime.bridge import Policy, Subscription
from services.runtime.node import Node, QueryIn
from services.workspace.robot_frame import RobotFrameFileError, RobotFrameModel, load_robot_frame

log = logging.getLogger(__name__)

Listener = Callable[[RobotFrameModel], None]
#: How long the start-up query waits for a service that already knows the frame.
QUERY_TIMEOUT_S = 1.0


class LiveRobotFrame:
    """Holds the current robot frame (or None); `run()` serves and updates it until cancelled."""

    def __init__(
        self,
        node: Node,
        file: str | Path | None = None,
        watch_s: float = 1.0,
        on_change: Listener | None = None,
    ) -> None:
        self.node = node
        self.file = Path(file) if file else None
        self.watch_s = watch_s
        self.on_change = on_change
        self.current: RobotFrameModel | None = None
        self.changes = 0
        self._key = keys.robot_frame(node.cell)
        self._msg: RobotFrame | None = None
        self._file_state = self._file_signature()
        if self.file is not None:
            try:
                self.accept(load_robot_frame(self.file), str(self.file))
            except RobotFrameFileError as exc:
                self.node.reject_kind(
                    str(self.file), "bad_robot_frame_file", f"refused, no robot frame yet: {exc}"
                )

    def accept(self, model: RobotFrameModel, origin: str) -> bool:
        """Use `model` from now on (False when it is the frame already in use)."""
        if model.same_as(self.current):
            return False
        self.current = model
        self._msg = model.to_message()
        self.changes += 1
        t = model.base.translation
        log.info(
            "robot frame from %s now in use (source %s, base at (%.3f, %.3f, %.3f) m in the "
            "workplane, rms %.1f mm)",
            origin,
            model.source,
            t[0],
            t[1],
            t[2],
            model.rms_m * 1000,
        )
        if self.on_change is not None:
            self.on_change(model)
        return True

    def offer_message(self, key: str, msg: RobotFrame) -> bool:
        try:
            model = RobotFrameModel.from_message(msg)
        except GeometryError as exc:
            self.node.reject_kind(key, "bad_robot_frame", f"refused, keeping the last good: {exc}")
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
            log.warning("robot frame file %s disappeared; keeping the frame in use", self.file)
            return False
        try:
            model = load_robot_frame(self.file)
        except RobotFrameFileError as exc:
            self.node.reject_kind(
                str(self.file), "bad_robot_frame_file", f"refused, keeping the last good: {exc}"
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

    async def _answer(self, _: QueryIn) -> RobotFrame | None:
        return self._msg

    async def run(self) -> None:
        """Serve, listen, ask once if nothing is known, and watch the file, until cancelled."""
        self.node.queryable(self._key, self._answer)
        sub = self.node.subscribe(self._key, RobotFrame, Policy.FIFO, maxsize=16)
        tasks = [asyncio.create_task(self._listen(sub))]
        if self.file is not None and self.watch_s > 0:
            tasks.append(asyncio.create_task(self._watch()))
        try:
            if self.current is None:
                answer = await self.node.get_message(
                    self._key, RobotFrame, timeout_s=QUERY_TIMEOUT_S
                )
                if answer is not None and self.current is None:
                    self.offer_message(self._key, answer)
            await asyncio.gather(*tasks)
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)

    async def _listen(self, sub: Subscription[RobotFrame]) -> None:
        async for item in sub:
            self.offer_message(item.key, item.msg)

    async def _watch(self) -> None:
        while True:
            await asyncio.sleep(self.watch_s)
            self.check_file()
