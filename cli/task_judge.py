"""The tasks `deixis up --json` reports, judged against the simulated truth.

A task is correct when it SUCCEEDED and selected what the scripted step being performed at
selection time expects (`expect`, else the step's target). The step comes from the SimTruth of
that moment (gesture_index); the task name from the orchestrator's feedback and result.
"""

from __future__ import annotations

import asyncio
import bisect
from dataclasses import dataclass, field
from typing import Any

from schemas import keys
from schemas.action import (
    GoalFeedback,
    GoalState,
    GoalStatusArray,
    ResultRequest,
    ResultResponse,
    TaskFeedback,
    TaskResult,
)
from schemas.codec import DecodeError, decode
from schemas.sim import SimTruth
from services.runtime.actions import is_terminal
from services.runtime.bridge import Policy
from services.runtime.node import Node
from settings.sim import SimConfig

#: Truth samples further than this from the selection time do not judge it.
TRUTH_SLOP_S = 0.5


@dataclass
class _Task:
    goal_id: str
    first_seen: float
    task: str = ""
    status: GoalState = GoalState.ACCEPTED
    reason: str = ""
    result: TaskResult | None = None
    fetched: bool = False


@dataclass
class TaskJudge:
    sim: SimConfig
    _stamps: list[float] = field(default_factory=list)
    _steps: list[int] = field(default_factory=list)
    _tasks: dict[str, _Task] = field(default_factory=dict)

    def add_truth(self, truth: SimTruth) -> None:
        if self._stamps and truth.stamp < self._stamps[-1]:
            return
        self._stamps.append(truth.stamp)
        self._steps.append(truth.gesture_index)

    def _task(self, goal_id: str, stamp: float) -> _Task:
        t = self._tasks.get(goal_id)
        if t is None:
            t = self._tasks[goal_id] = _Task(goal_id, stamp)
        return t

    def add_feedback(self, fb: GoalFeedback) -> None:
        try:
            msg = TaskFeedback.model_validate(fb.feedback)
        except ValueError:
            return
        if msg.task is not None:
            self._task(fb.goal_id, fb.stamp).task = msg.task

    def add_status(self, st: GoalStatusArray) -> list[str]:
        """Goal ids that just became terminal and need their result fetched."""
        due = []
        for s in st.statuses:
            t = self._task(s.goal_id, s.stamp)
            if t.fetched:
                continue
            t.status, t.reason = s.status, s.reason
            if is_terminal(s.status):
                t.fetched = True
                due.append(s.goal_id)
        return due

    def add_result(self, resp: ResultResponse) -> None:
        t = self._tasks.get(resp.goal_id)
        if t is None:
            return
        t.status, t.reason = resp.status, resp.reason
        if resp.result is not None:
            try:
                t.result = TaskResult.model_validate(resp.result)
                t.task = t.result.task
            except ValueError:
                pass

    def expected_at(self, stamp: float) -> str | None:
        """What the script expects selected at this time, None between gestures."""
        i = bisect.bisect_right(self._stamps, stamp) - 1
        if i < 0 or stamp - self._stamps[i] > TRUTH_SLOP_S:
            return None
        index = self._steps[i]
        steps = self.sim.script.steps
        if not 0 <= index < len(steps):
            return None
        step = steps[index]
        return step.expect or step.target

    def summary(self) -> list[dict[str, Any]]:
        out = []
        for t in sorted(self._tasks.values(), key=lambda t: t.first_seen):
            r = t.result
            expected = None
            if r is not None and r.command is not None:
                expected = self.expected_at(r.command.stamp)
            out.append(
                {
                    "task": t.task,
                    "status": t.status.value,
                    "strategy": r.strategy if r else "",
                    "target": r.target_id if r else "",
                    "expected": expected,
                    "correct": bool(
                        r is not None
                        and t.status is GoalState.SUCCEEDED
                        and r.target_id == expected
                    ),
                    "time_to_select_s": round(r.time_to_select_s, 3) if r else None,
                    "reason": t.reason,
                }
            )
        return out


async def watch_tasks(node: Node, judge: TaskJudge) -> None:
    """Follow the orchestrator's feedback and status; fetch each result when it ends."""
    prefix = keys.orchestrator_action(node.cell)
    fetches: set[asyncio.Task[None]] = set()

    async def fetch(goal_id: str) -> None:
        resp = await node.get_message(
            keys.action_key(prefix, "get_result"),
            ResultResponse,
            ResultRequest(goal_id=goal_id, wait_s=0.0),
            timeout_s=2.0,
        )
        if resp is not None:
            judge.add_result(resp)

    feedback = node.subscribe_raw(keys.action_key(prefix, "feedback"), Policy.FIFO)
    status = node.subscribe(keys.action_key(prefix, "status"), GoalStatusArray, Policy.FIFO)

    async def pump_feedback() -> None:
        async for raw in feedback:
            try:
                judge.add_feedback(decode(raw.payload, GoalFeedback, raw.encoding))
            except DecodeError:
                continue

    pump = asyncio.create_task(pump_feedback())
    try:
        async for item in status:
            for goal_id in judge.add_status(item.msg):
                task = asyncio.create_task(fetch(goal_id))
                fetches.add(task)
                task.add_done_callback(fetches.discard)
    finally:
        pump.cancel()
        for task in list(fetches):
            task.cancel()
