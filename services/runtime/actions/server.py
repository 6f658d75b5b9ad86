"""Action server: the `_action/...` queryables and publications of one action prefix.

A goal's handler is an async function of a `ServerGoal`. Returning a result ends it SUCCEEDED;
raising `GoalAborted` (or anything else) ends it ABORTED with the reason; a cancel request cancels
the handler's task (it may clean up in `finally`) and ends it CANCELED. Returning None is "no
terminal state" and ends ABORTED, as the protocol says.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from schemas import keys
from schemas.action import (
    CancelCode,
    CancelRequest,
    CancelResponse,
    GoalFeedback,
    GoalRequest,
    GoalResponse,
    GoalState,
    GoalStatus,
    GoalStatusArray,
    ResultRequest,
    ResultResponse,
)
from schemas.base import Message
from schemas.codec import DecodeError, decode, packb, unpackb
from services.runtime.actions.state import SERVER_TERMINAL, advance
from services.runtime.node import Node, QueryIn

G = TypeVar("G", bound=Message)
F = TypeVar("F", bound=Message)
R = TypeVar("R", bound=Message)

log = logging.getLogger(__name__)

#: Finished goals kept for `get_result` at most, besides their age limit: a client sending
#: goals faster than they age out must not grow the history (nor the status array) without end.
MAX_KEPT_RESULTS = 256


class GoalAborted(Exception):
    """Raise from a handler to end its goal ABORTED with this text as the reason."""


@dataclass
class _Goal:
    goal_id: str
    status: GoalState
    stamp: float
    done: asyncio.Event = field(default_factory=asyncio.Event)
    reason: str = ""
    result: dict[str, Any] | None = None
    task: asyncio.Task[None] | None = None
    finished: float | None = None  # monotonic time of the terminal state


class ServerGoal(Generic[G, F]):
    """What a handler sees: the validated goal, feedback, and whether a cancel was requested."""

    def __init__(self, server: ActionServer[G, Any, F], goal_id: str, goal: G) -> None:
        self._server = server
        self.goal_id = goal_id
        self.goal = goal
        self.accepted_at = time.time()

    def publish_feedback(self, feedback: F) -> None:
        self._server._feedback(self.goal_id, feedback)

    @property
    def status(self) -> GoalState:
        return self._server._goals[self.goal_id].status

    @property
    def canceling(self) -> bool:
        return self.status is GoalState.CANCELING


Handler = Callable[[ServerGoal[G, F]], Awaitable[R | None]]


class ActionServer(Generic[G, R, F]):
    """Serves one action prefix on a node. `start()` declares it; `close()` ends its goals."""

    def __init__(
        self,
        node: Node,
        prefix: str,
        goal_type: type[G],
        feedback_type: type[F],
        handler: Handler[G, F, R],
        *,
        keep_results_s: float = 60.0,
        status_interval_s: float = 1.0,
        max_result_wait_s: float = 60.0,
        max_kept_results: int = MAX_KEPT_RESULTS,
    ) -> None:
        self.node = node
        self.prefix = prefix
        self.goal_type = goal_type
        self.feedback_type = feedback_type
        self._handler = handler
        self.keep_results_s = keep_results_s
        self.status_interval_s = status_interval_s
        self.max_result_wait_s = max_result_wait_s
        self.max_kept_results = max_kept_results
        self.token_key = keys.action_alive(prefix, node.instance)
        self._goals: dict[str, _Goal] = {}
        self._closing = False
        self._housekeeping: asyncio.Task[None] | None = None

    # --- declaration ----------------------------------------------------------------------

    def start(self) -> None:
        n = self.node
        self._feedback_pub = n.publisher(keys.action_key(self.prefix, "feedback"))
        self._status_pub = n.publisher(keys.action_key(self.prefix, "status"))
        n.queryable(keys.action_key(self.prefix, "send_goal"), self._on_send_goal)
        n.queryable(keys.action_key(self.prefix, "cancel_goal"), self._on_cancel_goal)
        n.queryable(keys.action_key(self.prefix, "get_result"), self._on_get_result)
        n.liveliness_token(self.token_key)  # withdrawn with the node: clients then see LOST
        self._count()
        self._housekeeping = n.loop.create_task(self._keep_house())

    async def close(self, reason: str = "server stopping", timeout_s: float = 1.0) -> None:
        """Refuse new goals and end the running ones ABORTED with `reason` (bounded wait)."""
        self._closing = True
        running = [g for g in self._goals.values() if g.task is not None and not g.task.done()]
        for g in running:
            g.reason = reason
            assert g.task is not None
            g.task.cancel()
        if running:
            await asyncio.wait([g.task for g in running if g.task], timeout=timeout_s)
        if self._housekeeping is not None:
            self._housekeeping.cancel()
            await asyncio.gather(self._housekeeping, return_exceptions=True)
        self._publish_status()

    # --- local use ------------------------------------------------------------------------

    def submit(self, goal: G, goal_id: str) -> GoalResponse:
        """Accept a goal from this process (no Zenoh round trip), with the same rules."""
        return self._accept(goal_id, goal.model_dump(mode="json"))

    def status_of(self, goal_id: str) -> GoalState | None:
        g = self._goals.get(goal_id)
        return None if g is None else g.status

    def active(self) -> list[str]:
        return [gid for gid, g in self._goals.items() if g.status not in SERVER_TERMINAL]

    async def wait_done(self, goal_id: str, timeout_s: float) -> GoalState | None:
        g = self._goals.get(goal_id)
        if g is None:
            return None
        try:
            await asyncio.wait_for(g.done.wait(), timeout_s)
        except TimeoutError:
            pass
        return g.status

    def cancel(self, goal_id: str) -> CancelCode:
        """Request cancellation locally; the protocol's return code."""
        g = self._goals.get(goal_id)
        if g is None:
            return "UNKNOWN_GOAL_ID"
        if g.status in SERVER_TERMINAL:
            return "GOAL_TERMINATED"
        if g.status is not GoalState.CANCELING:
            self._set(g, GoalState.CANCELING)
            if g.task is not None:
                g.task.cancel()
        return "NONE"

    # --- queryables -----------------------------------------------------------------------

    async def _on_send_goal(self, q: QueryIn) -> GoalResponse:
        try:
            req = decode(q.payload, GoalRequest, q.encoding)
        except DecodeError as err:
            self.node.reject(q.key, err)
            return self._response(_goal_id_in(q.payload), False, f"{err.kind}: {err.detail}")
        return self._accept(req.goal_id, req.goal)

    def _accept(self, goal_id: str, raw_goal: dict[str, Any]) -> GoalResponse:
        if self._closing:
            return self._response(goal_id, False, "server stopping")
        if goal_id in self._goals:
            return self._response(goal_id, False, f"duplicate goal id {goal_id}")
        try:
            goal = decode(packb(raw_goal), self.goal_type)
        except DecodeError as err:
            self.node.reject_kind(keys.action_key(self.prefix, "send_goal"), err.kind, err.detail)
            return self._response(
                goal_id,
                False,
                f"goal is not a {self.goal_type.schema_id()}: {err.kind}: {err.detail}",
            )
        g = _Goal(goal_id, GoalState.ACCEPTED, time.time())
        self._goals[goal_id] = g
        handle = ServerGoal(self, goal_id, goal)
        g.task = self.node.loop.create_task(self._run(g, handle))
        g.task.add_done_callback(lambda _: self._ensure_finished(g))
        self._count()
        self._publish_status()
        return self._response(goal_id, True, "")

    def _response(self, goal_id: str, accepted: bool, reason: str) -> GoalResponse:
        return GoalResponse(
            goal_id=goal_id,
            accepted=accepted,
            reason=reason,
            server=self.token_key,
            stamp=time.time(),
        )

    async def _on_cancel_goal(self, q: QueryIn) -> CancelResponse:
        try:
            req = decode(q.payload, CancelRequest, q.encoding)
        except DecodeError as err:
            self.node.reject(q.key, err)
            return CancelResponse(goal_id=_goal_id_in(q.payload), return_code="REJECTED")
        code = self.cancel(req.goal_id)
        return CancelResponse(goal_id=req.goal_id, return_code=code)

    async def _on_get_result(self, q: QueryIn) -> ResultResponse:
        try:
            req = decode(q.payload, ResultRequest, q.encoding)
        except DecodeError as err:
            self.node.reject(q.key, err)
            return ResultResponse(
                goal_id=_goal_id_in(q.payload),
                status=GoalState.UNKNOWN,
                reason=f"{err.kind}: {err.detail}",
            )
        g = self._goals.get(req.goal_id)
        if g is None:
            return ResultResponse(
                goal_id=req.goal_id, status=GoalState.UNKNOWN, reason="unknown goal id"
            )
        if g.status not in SERVER_TERMINAL:
            try:
                await asyncio.wait_for(g.done.wait(), min(req.wait_s, self.max_result_wait_s))
            except TimeoutError:
                pass
        return ResultResponse(goal_id=g.goal_id, status=g.status, result=g.result, reason=g.reason)

    # --- execution ------------------------------------------------------------------------

    async def _run(self, g: _Goal, handle: ServerGoal[G, F]) -> None:
        try:
            if g.status is GoalState.ACCEPTED:
                self._set(g, GoalState.EXECUTING)
            result = await self._handler(handle)
        except asyncio.CancelledError:
            if g.status is GoalState.CANCELING:
                self._finish(g, GoalState.CANCELED, g.reason or "canceled on request")
            else:
                self._finish(g, GoalState.ABORTED, g.reason or "server stopping")
            return
        except GoalAborted as exc:
            self._finish(g, GoalState.ABORTED, str(exc) or "aborted")
            return
        except Exception as exc:
            log.exception("goal %s on %s failed", g.goal_id, self.prefix)
            self._finish(g, GoalState.ABORTED, f"{type(exc).__name__}: {exc}")
            return
        if result is None:
            if g.status is GoalState.CANCELING:
                self._finish(g, GoalState.CANCELED, g.reason or "canceled on request")
            else:
                self._finish(g, GoalState.ABORTED, "the handler ended without a result")
            return
        g.result = result.model_dump(mode="json")
        self._finish(g, GoalState.SUCCEEDED, "")

    def _ensure_finished(self, g: _Goal) -> None:
        """A task cancelled before its first step never ran `_run`: end its goal here."""
        if not g.done.is_set():
            if g.status is GoalState.CANCELING:
                self._finish(g, GoalState.CANCELED, g.reason or "canceled on request")
            else:
                self._finish(g, GoalState.ABORTED, g.reason or "server stopping")

    def _set(self, g: _Goal, state: GoalState) -> None:
        g.status = advance(g.status, state)
        g.stamp = time.time()
        self._publish_status()

    def _finish(self, g: _Goal, state: GoalState, reason: str) -> None:
        g.reason = reason
        g.finished = time.monotonic()
        self._set(g, state)
        g.done.set()
        self._forget(g.finished)

    def _forget(self, now: float) -> None:
        """Finished goals older than `keep_results_s`, then the oldest beyond `max_kept_results`."""
        finished = [(g.finished, gid) for gid, g in self._goals.items() if g.finished is not None]
        old = [gid for t, gid in finished if now - t > self.keep_results_s]
        excess = len(finished) - len(old) - self.max_kept_results
        if excess > 0:
            young = sorted((t, gid) for t, gid in finished if now - t <= self.keep_results_s)
            old += [gid for _, gid in young[:excess]]
        for gid in old:
            del self._goals[gid]
        self._count()

    def _count(self) -> None:
        """Open goals, and finished ones kept for get_result, in the node's status metrics."""
        name = self.prefix.rsplit("/", 1)[-1]
        open_goals = len(self.active())
        self.node.metrics[f"goals_open.{name}"] = float(open_goals)
        self.node.metrics[f"goals_kept.{name}"] = float(len(self._goals) - open_goals)

    def _feedback(self, goal_id: str, feedback: F) -> None:
        self._feedback_pub.put(
            GoalFeedback(
                goal_id=goal_id, feedback=feedback.model_dump(mode="json"), stamp=time.time()
            )
        )

    # --- status ---------------------------------------------------------------------------

    def _publish_status(self) -> None:
        statuses = [
            GoalStatus(goal_id=g.goal_id, status=g.status, stamp=g.stamp, reason=g.reason)
            for g in self._goals.values()
        ]
        try:
            self._status_pub.put(
                GoalStatusArray(server=self.prefix, statuses=statuses, stamp=time.time())
            )
        except Exception as exc:  # the session is closing: the last word is lost, not fatal
            log.debug("action status not published: %s", exc)

    async def _keep_house(self) -> None:
        """Periodic status, and forget results older than `keep_results_s`."""
        while True:
            await asyncio.sleep(self.status_interval_s)
            self._forget(time.monotonic())
            self._publish_status()


def _goal_id_in(payload: bytes) -> str:
    """The goal id of a request that failed validation, when one can be read at all."""
    try:
        data = unpackb(payload)
    except DecodeError:
        return ""
    value = data.get("goal_id") if isinstance(data, dict) else None
    return value if isinstance(value, str) else ""
