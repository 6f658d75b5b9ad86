"""A calibration a running service follows live: from its file, a publication or a late query.

The workspace and the robot frame are followed the same way, so one class does it and each
says only what differs (key, message, how a file loads, what makes two the same). The follower
answers its key as a queryable once it knows a value, takes one published there by a calibrator,
and reloads the file when its mtime or size changes. Unusable input (a malformed file, collinear
corners, another camera's table) is refused with the reason, counted as a rejection in the
service status and logged; the value in use does not change.
"""

from __future__ import annotations

import asyncio
import logging
from abc import ABC, abstractmethod
from collections.abc import Callable
from pathlib import Path
from typing import Generic, TypeVar

from schemas.base import Message
from services.geometry import GeometryError
from services.runtime.bridge import Policy, Subscription
from services.runtime.node import Node, QueryIn

log = logging.getLogger(__name__)

ModelT = TypeVar("ModelT")
MsgT = TypeVar("MsgT", bound=Message)

#: How long the start-up query waits for a service that already knows the value.
QUERY_TIMEOUT_S = 1.0


def file_signature(file: Path | None) -> tuple[int, int] | None:
    """What says a file changed: its mtime and size (None when it is not there)."""
    if file is None:
        return None
    try:
        st = file.stat()
    except OSError:
        return None
    return (st.st_mtime_ns, st.st_size)


class Follower(ABC, Generic[ModelT, MsgT]):
    """Holds the current value (None until one is known); `run()` serves and updates it until
    cancelled. A subclass names what it follows and how to load, convert and compare it."""

    #: In log lines and rejection reasons: "workspace", "robot frame".
    what: str
    #: The message on the key.
    message: type[MsgT]
    #: Rejection kinds for a bad publication and a bad file.
    bad_message_kind: str
    bad_file_kind: str

    def __init__(
        self,
        node: Node,
        key: str,
        current: ModelT | None,
        file: str | Path | None,
        watch_s: float,
        on_change: Callable[[ModelT], None] | None,
    ) -> None:
        self.node = node
        self.key = key
        self.current: ModelT | None = current
        self.file = Path(file) if file else None
        self.watch_s = watch_s
        self.on_change = on_change
        self.changes = 0
        self._msg: MsgT | None = None if current is None else self.to_message(current)
        self._file_state = file_signature(self.file)

    # --- what a subclass says -----------------------------------------------------------------

    @abstractmethod
    def load(self, file: Path) -> ModelT:
        """The value in `file`; raises ValueError (or a subclass) saying what is wrong."""

    @abstractmethod
    def from_message(self, msg: MsgT) -> ModelT | None:
        """The value a message carries, None when it is not ours; GeometryError when unusable."""

    @abstractmethod
    def to_message(self, model: ModelT) -> MsgT: ...

    @abstractmethod
    def same(self, a: ModelT, b: ModelT) -> bool: ...

    @abstractmethod
    def describe(self, model: ModelT) -> str:
        """What the log line says of a value taken into use."""

    # --- the following ------------------------------------------------------------------------

    def accept(self, model: ModelT, origin: str) -> bool:
        """Use `model` from now on (False when it is the value already in use)."""
        if self.current is not None and self.same(model, self.current):
            return False
        self.current = model
        self._msg = self.to_message(model)
        self.changes += 1
        log.info("%s from %s now in use (%s)", self.what, origin, self.describe(model))
        if self.on_change is not None:
            self.on_change(model)
        return True

    def offer_message(self, key: str, msg: MsgT) -> bool:
        """A published value: accepted, or refused with the reason (last good kept)."""
        try:
            model = self.from_message(msg)
        except GeometryError as exc:
            self.node.reject_kind(
                key, self.bad_message_kind, f"refused, keeping the last good one: {exc}"
            )
            return False
        if model is None:
            return False
        return self.accept(model, key)

    def load_file(self, why: str) -> bool:
        """Load the file now; a bad one is refused (`why` says what is kept)."""
        assert self.file is not None
        try:
            model = self.load(self.file)
        except ValueError as exc:
            self.node.reject_kind(str(self.file), self.bad_file_kind, f"refused, {why}: {exc}")
            return False
        return self.accept(model, str(self.file))

    def check_file(self) -> bool:
        """Reload the file if it changed since last looked at; refuse a bad one."""
        if self.file is None:
            return False
        state = file_signature(self.file)
        if state == self._file_state:
            return False
        self._file_state = state
        if state is None:
            log.warning("%s file %s disappeared; keeping the one in use", self.what, self.file)
            return False
        return self.load_file("keeping the last good one")

    async def _answer(self, _: QueryIn) -> MsgT | None:
        return self._msg

    async def run(self) -> None:
        """Serve, listen, ask the cell once if nothing is known, watch the file; until cancelled."""
        self.node.queryable(self.key, self._answer)
        sub = self.node.subscribe(self.key, self.message, Policy.FIFO, maxsize=16)
        tasks = [asyncio.create_task(self._listen(sub))]
        if self.file is not None and self.watch_s > 0:
            tasks.append(asyncio.create_task(self._watch()))
        try:
            if self.current is None:
                answer = await self.node.get_message(
                    self.key, self.message, timeout_s=QUERY_TIMEOUT_S
                )
                if answer is not None and self.current is None:
                    self.offer_message(self.key, answer)
            await asyncio.gather(*tasks)
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)

    async def _listen(self, sub: Subscription[MsgT]) -> None:
        async for item in sub:
            self.offer_message(item.key, item.msg)

    async def _watch(self) -> None:
        while True:
            await asyncio.sleep(self.watch_s)
            self.check_file()
