"""Strategy goals in flight: start them, wait for the first to end, cancel the rest (bounded).

Python 3.11 has no TaskGroup.cancel, so the race is `asyncio.wait(FIRST_COMPLETED)` over the
goals' wait futures; losers are cancelled on their servers and awaited until they report a
terminal state or `cancel_wait_s` runs out.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Sequence

from schemas import keys
from schemas.action import GoalState, SelectionFeedback, SelectionGoal, SelectionResult
from services.runtime.actions import ActionClient, ClientGoal
from services.runtime.node import Node

StrategyGoal = ClientGoal[SelectionResult, SelectionFeedback]


#: Goal ids whose strategy name is remembered (the newest); older ones fall back on the prefix.
MAX_NAMES = 256


class Strategies:
    """One action client per strategy server, made on first use."""

    def __init__(self, node: Node, query_timeout_s: float = 2.0) -> None:
        self.node = node
        self.query_timeout_s = query_timeout_s
        self._clients: dict[str, ActionClient[SelectionResult, SelectionFeedback]] = {}
        self.names: dict[str, str] = {}  # goal id -> strategy name

    def client(self, name: str) -> ActionClient[SelectionResult, SelectionFeedback]:
        c = self._clients.get(name)
        if c is None:
            c = ActionClient(
                self.node,
                keys.snap_action(self.node.cell, name),
                SelectionResult,
                SelectionFeedback,
                query_timeout_s=self.query_timeout_s,
            )
            self._clients[name] = c
        return c

    async def start(
        self,
        name: str,
        goal: SelectionGoal,
        on_feedback: Callable[[str, SelectionFeedback], None] | None = None,
    ) -> StrategyGoal:
        g = await self.client(name).send_goal(goal)
        self.names[g.goal_id] = name
        while len(self.names) > MAX_NAMES:  # the oldest first: a name is needed while it runs
            del self.names[next(iter(self.names))]
        if on_feedback is not None:
            g.on_feedback(lambda fb: on_feedback(name, fb))
        return g

    def name_of(self, g: StrategyGoal) -> str:
        return self.names.get(g.goal_id, g.prefix.rsplit("/", 1)[-1])


async def start_all(
    strategies: Strategies,
    goals: Sequence[tuple[str, SelectionGoal]],
    on_feedback: Callable[[str, SelectionFeedback], None] | None = None,
) -> list[StrategyGoal]:
    """Send every goal at once (their send_goal queries overlap)."""
    return list(await asyncio.gather(*(strategies.start(n, g, on_feedback) for n, g in goals)))


async def wait_first(goals: Sequence[StrategyGoal], timeout_s: float) -> StrategyGoal | None:
    """The first goal to reach a terminal state, or None after `timeout_s`."""
    finished = [g for g in goals if g.done()]
    if finished:
        return min(finished, key=lambda g: g.finished_at or 0.0)
    if not goals or timeout_s <= 0:
        return None
    waits = {asyncio.ensure_future(g.wait()): g for g in goals}
    try:
        done, _ = await asyncio.wait(waits, timeout=timeout_s, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for w in waits:
            w.cancel()
    if not done:
        return None
    return min((waits[w] for w in done), key=lambda g: g.finished_at or 0.0)


async def wait_all(goals: Sequence[StrategyGoal], timeout_s: float) -> None:
    """Until every goal is terminal or `timeout_s` passed."""
    pending = [g for g in goals if not g.done()]
    if not pending or timeout_s <= 0:
        return
    waits = [asyncio.ensure_future(g.wait()) for g in pending]
    try:
        await asyncio.wait(waits, timeout=timeout_s)
    finally:
        for w in waits:
            w.cancel()


async def cancel_all(goals: Sequence[StrategyGoal], wait_s: float) -> dict[str, GoalState]:
    """Cancel every goal still running and wait (bounded) for terminal states; goal id -> state."""
    running = [g for g in goals if not g.done()]
    if running:
        await asyncio.gather(*(g.cancel(timeout_s=wait_s) for g in running), return_exceptions=True)
        await wait_all(running, wait_s)
    return {g.goal_id: g.status for g in goals}
