"""One instance per service name in a cell: a second one is refused, or warned about.

Each service holds the token `deixis/{cell}/@alive/{service}/{instance}` (instance = host-pid).
At start a service watches the tokens of its name, then asks which are alive; another one means
a leftover or a second start, and the newcomer stops naming both (or only warns under
`health.duplicates = "warn"`). With the watch first, a twin's token either predates the query
(found) or appears in the watch: two started at the same moment that both miss each other in
the query each see the other's token appear, and the one whose instance sorts last leaves, so
exactly one stays (a twin appearing after our own start window is a newcomer: it leaves, we stay). A query can miss a token when the router is slow to answer (a loaded host), so
after TWIN_GRACE_S the newcomer asks again: a token found then that the watch never saw appear
predates the watch, and the newcomer leaves. A restarted service is not refused: its
predecessor's token vanishes with its link.
"""

from __future__ import annotations

import asyncio
import logging
from dataclasses import dataclass

from schemas import keys
from services.runtime.node import Node

log = logging.getLogger(__name__)

#: How long a newly seen twin may live before the tie-break applies: a newcomer that saw us in
#: its start-up query refuses itself within this time.
TWIN_GRACE_S = 3.0
#: How long the start-up query waits for the router's replies (longer than any healthy answer).
QUERY_TIMEOUT_S = 3.0


@dataclass(frozen=True)
class Instance:
    """A service instance as its token names it."""

    host: str
    pid: str

    @classmethod
    def of(cls, instance: str) -> Instance:
        host, _, pid = instance.rpartition("-")
        return cls(host or instance, pid if host else "?")

    def __str__(self) -> str:
        return f"pid {self.pid} on {self.host}"


def instance_of(token_key: str) -> str:
    return token_key.rsplit("/", 1)[-1]


def duplicate_message(service: str, cell: str, mine: str, others: list[str]) -> str:
    theirs = ", ".join(str(Instance.of(o)) for o in sorted(others))
    return (
        f"another {service} is running in cell {cell} ({theirs}); this one is "
        f"{Instance.of(mine)}: stop the other, or give this one its own name "
        f'(deixis run SERVICE --name NAME), or set health.duplicates = "warn"'
    )


def leaves_on_tie(mine: str, other: str) -> bool:
    """Of two instances that started together, the one that sorts last leaves."""
    return mine > other


async def others_alive(node: Node) -> list[str]:
    """The instances of this service alive in the cell now, besides this one."""
    found = await node.alive(keys.alive_all(node.cell, node.service), QUERY_TIMEOUT_S)
    return sorted(i for i in map(instance_of, found) if i != node.instance)


class TwinWatch:
    """After start: a token of our name that appears and stays is a twin that raced us."""

    def __init__(self, node: Node, refuse: bool) -> None:
        self.node = node
        self.refuse = refuse
        self.conflict: asyncio.Future[str] = node.loop.create_future()
        self._pending: dict[str, asyncio.TimerHandle] = {}
        self._appeared: set[str] = set()
        self._started = node.loop.time()

    def start(self) -> None:
        self._started = self.node.loop.time()
        self.node.liveliness_watch(
            keys.alive_all(self.node.cell, self.node.service), self._changed, history=False
        )

    def _changed(self, key: str, alive: bool) -> None:
        other = instance_of(key)
        if other == self.node.instance:
            return
        if not alive:
            handle = self._pending.pop(other, None)
            if handle is not None:
                handle.cancel()
            return
        self._appeared.add(other)
        if other not in self._pending:
            raced = self.node.loop.time() - self._started < TWIN_GRACE_S
            self._pending[other] = self.node.loop.call_later(
                TWIN_GRACE_S, self._stayed, other, raced
            )

    async def recheck(self) -> None:
        """Ask again after the grace: a twin alive now that never appeared in the watch was
        there before it, so the start-up query missed it, and this newcomer leaves."""
        await asyncio.sleep(TWIN_GRACE_S)
        older = [o for o in await others_alive(self.node) if o not in self._appeared]
        if not older:
            return
        text = duplicate_message(self.node.service, self.node.cell, self.node.instance, older)
        if self.refuse:
            if not self.conflict.done():
                self.conflict.set_result(text)
        else:
            log.warning("%s", text)

    def _stayed(self, other: str, raced: bool) -> None:
        """A twin that appeared while we were starting too raced us: the tie-break applies. One
        that appeared later is a newcomer, which refuses itself; we only warn."""
        self._pending.pop(other, None)
        text = duplicate_message(self.node.service, self.node.cell, self.node.instance, [other])
        if self.refuse and raced and leaves_on_tie(self.node.instance, other):
            if not self.conflict.done():
                self.conflict.set_result(text)
        else:
            log.warning("%s", text)
