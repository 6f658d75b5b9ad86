"""Time to select: a gesture-pick goal to the real snap server for every stable gesture.

The simulated operator points at the cell's objects in turn (a script given to the camera as
`--set` overrides). When a frame's SimTruth first says phase "holding" for a gesture, the
benchmark sends a gesture-pick goal with `since` = that frame's capture stamp, so only points
of frames captured from then on count, and follows it to its result. Time to select is
measured from that stamp to the snap's decision (SelectionResult.stamp) and to the result's
arrival here; the least possible is the N-point window at the camera's rate.
"""

from __future__ import annotations

import asyncio
import math

from lab.bench.stats import Selection
from lab.evaluate.toml_literal import override
from schemas import keys
from schemas.action import SelectionFeedback, SelectionGoal, SelectionResult
from schemas.sim import SimTruth
from services.runtime.actions import ActionClient
from services.runtime.bridge import Policy
from services.runtime.node import Node
from settings import Settings, SettingsError

STRATEGY = "gesture-pick"
#: Extra wait for a result beyond the goal's own timeout (the long poll's answer).
RESULT_SLACK_S = 3.0


def script_overrides(settings: Settings, hold_s: float) -> list[str]:
    """The operator points at every object of the cell in turn with the dominant hand, looping."""
    if settings.camera.source != "synthetic":
        raise SettingsError(
            "deixis bench: time to select needs the simulated camera (camera.source=synthetic): "
            "its SimTruth says when a gesture is stable"
        )
    objects = [o.id for o in settings.sim.objects]
    if not objects:
        raise SettingsError("deixis bench: sim.objects is empty: nothing to point at")
    steps = [{"target": o, "hand": "dominant", "hold_s": hold_s} for o in objects]
    return [override("sim.script.steps", steps), "sim.script.loop=true"]


class SelectProbe:
    """Watches SimTruth for holding onsets inside [t0, t_end] and sends one goal for each."""

    def __init__(self, settings: Settings, node: Node, hold_s: float) -> None:
        self.settings = settings
        self.node = node
        self.client: ActionClient[SelectionResult, SelectionFeedback] = ActionClient(
            node,
            keys.snap_action(settings.cell, STRATEGY, settings.snap.variant),
            SelectionResult,
            SelectionFeedback,
        )
        # The goal may only succeed while the arm is still: the hold, then the lowering.
        self.goal_timeout_s = hold_s + settings.sim.operator.lower_s
        self.objects = {o.id for o in settings.sim.objects}
        self.t0 = math.inf
        self.t_end = math.inf
        self.gestures = 0
        self.selections: list[Selection] = []
        self._pending: set[asyncio.Task[None]] = set()

    async def wait_server(self, timeout_s: float) -> bool:
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while loop.time() < deadline:
            if await self.client.server_alive(0.5):
                return True
            await asyncio.sleep(0.2)
        return False

    async def watch(self) -> None:
        s = self.settings
        key = keys.sim_truth(s.cell, s.camera.id)
        phase: str | None = None
        async for item in self.node.subscribe(key, SimTruth, Policy.FIFO, maxsize=4096):
            truth = item.msg
            onset = truth.phase == "holding" and phase != "holding"
            phase = truth.phase
            if not onset:
                continue
            self.gestures += 1
            if self.t0 <= truth.stamp <= self.t_end and truth.aimed_target in self.objects:
                task = asyncio.create_task(self._select(self.gestures, truth))
                self._pending.add(task)
                task.add_done_callback(self._pending.discard)

    async def _select(self, number: int, truth: SimTruth) -> None:
        assert truth.aimed_target is not None
        goal = SelectionGoal(task="pick", since=truth.stamp, timeout_s=self.goal_timeout_s)
        g = await self.client.send_goal(goal)
        await g.wait(self.goal_timeout_s + RESULT_SLACK_S)
        result = g.result
        self.selections.append(
            Selection(
                gesture=number,
                target=truth.aimed_target,
                holding_stamp=truth.stamp,
                status=g.status.value if g.done() else "NO_RESULT",
                selected=result.target_id if result else None,
                decided_stamp=result.stamp if result else None,
                delivered_at=g.finished_at if result else None,
            )
        )

    async def drain(self) -> None:
        """Wait for the goals still running (each is bounded by its own timeout)."""
        if self._pending:
            await asyncio.wait(set(self._pending), timeout=self.goal_timeout_s + 2 * RESULT_SLACK_S)
