"""Action client: send goals, follow them to a terminal state, cancel them, never wait forever.

REJECTED and LOST exist only here: REJECTED when no server answered `send_goal` in time or it
refused the goal; LOST when the server's liveliness token (named in its GoalResponse) vanishes
or its get_result stops answering while the token is gone.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable, Mapping
from typing import Any, Generic, TypeVar

from pydantic import ValidationError

from schemas import keys
from schemas.action import (
    CancelCode,
    CancelRequest,
    CancelResponse,
    GoalFeedback,
    GoalRequest,
    GoalResponse,
    GoalState,
    GoalStatusArray,
    ResultRequest,
    ResultResponse,
)
from schemas.base import Message
from schemas.codec import DecodeError, decode
from services.runtime.actions.state import is_terminal
from services.runtime.bridge import RawSample
from services.runtime.node import Node, new_goal_id

R = TypeVar("R", bound=Message)
F = TypeVar("F", bound=Message)

log = logging.getLogger(__name__)

#: Finished goals are remembered this long (their feedback may still arrive, late).
KEEP_FINISHED_S = 60.0
#: Pause after a get_result that came back with no answer, so a vanished server is not spun on.
_RETRY_S = 0.2


class ClientGoal(Generic[R, F]):
    """One goal as the client sees it; `await goal.wait(t)` until terminal or t elapsed."""

    def __init__(self, client: ActionClient[R, F], goal_id: str) -> None:
        self._client = client
        self.goal_id = goal_id
        self.status = GoalState.UNKNOWN
        self.reason = ""
        self.result: R | None = None
        self.feedback: F | None = None
        self.server = ""
        self.sent_at = time.time()
        self.finished_at: float | None = None
        self._done = asyncio.Event()
        self._listeners: list[Callable[[F], None]] = []
        self._poll: asyncio.Task[None] | None = None

    @property
    def prefix(self) -> str:
        return self._client.prefix

    def done(self) -> bool:
        return self._done.is_set()

    def on_feedback(self, callback: Callable[[F], None]) -> None:
        self._listeners.append(callback)

    async def wait(self, timeout_s: float | None = None) -> ClientGoal[R, F]:
        """Return when the goal is terminal or after `timeout_s` (then check `done()`)."""
        try:
            await asyncio.wait_for(self._done.wait(), timeout_s)
        except TimeoutError:
            pass
        return self

    async def cancel(self, timeout_s: float = 2.0) -> CancelCode | None:
        """Ask the server to cancel; None when it did not answer."""
        return await self._client.cancel(self.goal_id, timeout_s)

    def _finish(self, status: GoalState, reason: str = "", result: R | None = None) -> None:
        if self._done.is_set():
            return
        self.status = status
        self.reason = reason
        self.result = result
        self.finished_at = time.time()
        self._done.set()
        if self._poll is not None and self._poll is not asyncio.current_task():
            self._poll.cancel()

    def _feed(self, feedback: F) -> None:
        self.feedback = feedback
        for listener in list(self._listeners):
            try:
                listener(feedback)
            except Exception:
                log.exception("feedback listener of goal %s failed", self.goal_id)


class ActionClient(Generic[R, F]):
    """Client of one action prefix. Create on a node inside its event loop."""

    def __init__(
        self,
        node: Node,
        prefix: str,
        result_type: type[R],
        feedback_type: type[F],
        *,
        poll_s: float = 5.0,
        query_timeout_s: float = 2.0,
    ) -> None:
        self.node = node
        self.prefix = prefix
        self.result_type = result_type
        self.feedback_type = feedback_type
        self.poll_s = poll_s
        self.query_timeout_s = query_timeout_s
        self._goals: dict[str, ClientGoal[R, F]] = {}
        self._watched: set[str] = set()
        self.last_status: GoalStatusArray | None = None
        node.subscribe_callback(keys.action_key(prefix, "feedback"), self._on_feedback)
        node.subscribe_callback(keys.action_key(prefix, "status"), self._on_status)

    async def server_alive(self, timeout_s: float = 1.0) -> bool:
        """Whether any server holds a liveliness token on this prefix now."""
        found = await self.node.alive(f"{self.prefix}/_action/alive/*", timeout_s)
        return bool(found)

    async def send_goal(
        self,
        goal: Message | Mapping[str, Any],
        *,
        goal_id: str | None = None,
        timeout_s: float | None = None,
    ) -> ClientGoal[R, F]:
        """Send a goal; the returned goal is ACCEPTED (being followed) or already REJECTED."""
        gid = goal_id or new_goal_id()
        g: ClientGoal[R, F] = ClientGoal(self, gid)
        existing = self._goals.get(gid)
        if existing is None or existing.done():
            # Registered before the query: feedback may beat the response. A duplicate of a
            # goal still running never replaces it here; the server refuses it anyway.
            self._goals[gid] = g
        body = goal.model_dump(mode="json") if isinstance(goal, Message) else dict(goal)
        wait = self.query_timeout_s if timeout_s is None else timeout_s
        resp = await self.node.get_message(
            keys.action_key(self.prefix, "send_goal"),
            GoalResponse,
            GoalRequest(goal_id=gid, goal=body),
            timeout_s=wait,
        )
        if resp is None:
            g._finish(
                GoalState.REJECTED, f"no action server on {self.prefix} answered in {wait:g} s"
            )
        elif not resp.accepted:
            g.server = resp.server
            g._finish(GoalState.REJECTED, resp.reason or "rejected")
        else:
            g.server = resp.server
            g.status = GoalState.ACCEPTED
            if resp.server:
                self._watch(resp.server)
            g._poll = self.node.loop.create_task(self._follow(g))
        self._forget_old()
        return g

    async def cancel(self, goal_id: str, timeout_s: float = 2.0) -> CancelCode | None:
        resp = await self.node.get_message(
            keys.action_key(self.prefix, "cancel_goal"),
            CancelResponse,
            CancelRequest(goal_id=goal_id),
            timeout_s=timeout_s,
        )
        return None if resp is None else resp.return_code

    async def result_of(self, goal_id: str, wait_s: float = 0.0) -> ResultResponse | None:
        """One get_result query (any goal id, e.g. someone else's); None when nobody answered."""
        return await self.node.get_message(
            keys.action_key(self.prefix, "get_result"),
            ResultResponse,
            ResultRequest(goal_id=goal_id, wait_s=wait_s),
            timeout_s=wait_s + self.query_timeout_s,
        )

    # --- following a goal -----------------------------------------------------------------

    async def _follow(self, g: ClientGoal[R, F]) -> None:
        """Long-poll get_result until terminal; LOST when the server is gone."""
        while not g.done():
            resp = await self.result_of(g.goal_id, self.poll_s)
            if g.done():
                return
            if resp is None:
                if not await self._alive(g.server):
                    g._finish(GoalState.LOST, f"action server {g.server or self.prefix} vanished")
                    return
                await asyncio.sleep(_RETRY_S)
                continue
            if resp.status is GoalState.UNKNOWN:
                g._finish(GoalState.LOST, f"the server no longer knows the goal: {resp.reason}")
                return
            if is_terminal(resp.status):
                g._finish(resp.status, resp.reason, self._result(g, resp))
                return
            g.status = resp.status

    def _result(self, g: ClientGoal[R, F], resp: ResultResponse) -> R | None:
        if resp.result is None:
            return None
        try:
            return self.result_type.model_validate(resp.result)
        except ValidationError as exc:
            self.node.reject_kind(
                keys.action_key(self.prefix, "get_result"), "invalid", f"result: {exc}"[:300]
            )
            return None

    async def _alive(self, token: str) -> bool:
        key = token or f"{self.prefix}/_action/alive/*"
        try:
            return bool(await self.node.alive(key, timeout_s=1.0))
        except TimeoutError:
            return False

    def _watch(self, token: str) -> None:
        if token in self._watched:
            return
        self._watched.add(token)
        self.node.liveliness_watch(token, self._on_liveliness, history=False)

    def _on_liveliness(self, key: str, alive: bool) -> None:
        if alive:
            return
        for g in list(self._goals.values()):
            if g.server == key and not g.done():
                g._finish(GoalState.LOST, f"action server {key} vanished")

    def _forget_old(self, keep: int = 256, max_age_s: float = KEEP_FINISHED_S) -> None:
        """Forget finished goals older than `max_age_s`, then the oldest beyond `keep`: a
        client that sends a few goals a minute must not hold hours of them."""
        now = time.time()
        for gid in [
            gid
            for gid, g in self._goals.items()
            if g.finished_at is not None and now - g.finished_at > max_age_s
        ]:
            del self._goals[gid]
        if len(self._goals) <= keep:
            return
        for gid in [gid for gid, g in self._goals.items() if g.done()][: len(self._goals) - keep]:
            del self._goals[gid]

    # --- publications ---------------------------------------------------------------------

    def _on_feedback(self, raw: RawSample) -> None:
        try:
            msg = decode(raw.payload, GoalFeedback, raw.encoding)
        except DecodeError as err:
            self.node.reject(raw.key, err)
            return
        g = self._goals.get(msg.goal_id)
        if g is None:
            return
        try:
            fb = self.feedback_type.model_validate(msg.feedback)
        except ValidationError as exc:
            self.node.reject_kind(raw.key, "invalid", f"feedback: {exc}"[:300])
            return
        g._feed(fb)

    def _on_status(self, raw: RawSample) -> None:
        try:
            msg = decode(raw.payload, GoalStatusArray, raw.encoding)
        except DecodeError as err:
            self.node.reject(raw.key, err)
            return
        self.last_status = msg
        for st in msg.statuses:
            g = self._goals.get(st.goal_id)
            if g is not None and not g.done() and not is_terminal(st.status):
                g.status = st.status
