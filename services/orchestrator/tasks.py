"""One task from goal to robot command: select (by the task's criterion), check the selection
is usable, find the hand-over point for `give`, command the robot and say what happens."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

from schemas.action import SelectionResult, TaskFeedback, TaskGoal, TaskResult
from schemas.base import WORKPLANE_FRAME, Point3
from schemas.interaction import RobotCommand
from schemas.workspace import Workspace
from services.orchestrator import phrases
from services.orchestrator.confirm import Confirmer
from services.orchestrator.context import Selection, SelectionFailed, TaskContext
from services.orchestrator.fusion import select_fusion
from services.orchestrator.handover import WristTracker
from services.orchestrator.race import Strategies
from services.orchestrator.speed import select_speed
from services.runtime.actions import GoalAborted, ServerGoal
from services.workspace.robot_frame import RobotFrameModel
from settings.orchestrator import OrchestratorSettings

log = logging.getLogger(__name__)


def unusable(result: SelectionResult, now: float, max_age_s: float) -> str | None:
    """Why a selection must not become a robot command (None: it may)."""
    if result.ambiguous:
        return f"ambiguous selection of {result.target_id}"
    if result.kind == "group":
        return f"{result.target_id} is a group, not one target"
    if result.position is None:
        return f"selection of {result.target_id} has no position"
    age = now - result.stamp
    if age > max_age_s:
        return f"selection of {result.target_id} is stale ({age:.1f} s old)"
    if result.evidence_stamp is not None and result.kind in ("object", "area"):
        evidence_age = now - result.evidence_stamp
        if result.gesture_point is not None and evidence_age > max_age_s:
            return f"the gesture behind {result.target_id} is stale ({evidence_age:.1f} s old)"
    return None


def in_robot_frame(robot: RobotFrameModel | None, point: Point3 | None) -> Point3 | None:
    """A workplane point in the robot base frame; None without a robot frame or such a point."""
    if robot is None or point is None or point.frame != WORKPLANE_FRAME:
        return None
    return robot.point_robot(point)


@dataclass
class Outputs:
    """Where a task's effects go (publishers in the service, lists in tests)."""

    command: Callable[[RobotCommand], None]
    say: Callable[[str, str | None], None]  # (text, task id)


class TaskRunner:
    def __init__(
        self,
        settings: OrchestratorSettings,
        strategies: Strategies,
        outputs: Outputs,
        wrists: WristTracker,
        workspace: Callable[[], Workspace | None],
        confirmer: Confirmer | None = None,
        robot_frame: Callable[[], RobotFrameModel | None] = lambda: None,
    ) -> None:
        self.settings = settings
        self.strategies = strategies
        self.outputs = outputs
        self.wrists = wrists
        self.workspace = workspace
        self.confirmer = confirmer
        self.robot_frame = robot_frame
        #: When the last task succeeded: evidence before it was used up and never counts again.
        self.consumed_until = 0.0

    async def run(self, goal: ServerGoal[TaskGoal, TaskFeedback]) -> TaskResult:
        g = goal.goal
        s = self.settings
        started = g.since if g.since is not None else goal.accepted_at

        def feedback(stage: str, text: str) -> None:
            goal.publish_feedback(TaskFeedback(stage=stage, text=text, task=g.task))

        def say(text: str) -> None:
            self.outputs.say(text, goal.goal_id)

        ctx = TaskContext(
            goal_id=goal.goal_id,
            task=g.task,
            since=max(started - s.lookback_s, self.consumed_until),
            deadline=time.monotonic() + g.timeout_s,
            settings=s,
            strategies=self.strategies,
            feedback=feedback,
            say=say,
            text=g.object or g.text,
        )
        criterion = g.criterion or s.criterion.get(g.task, "speed")
        names = list(s.strategies.get(g.task, []))
        feedback("started", f"{g.task} by {criterion}: {', '.join(names)}")
        try:
            if not names:
                raise SelectionFailed(
                    f"no strategies configured for {g.task}", phrases.unavailable()
                )
            if criterion == "fusion":
                selection = await select_fusion(ctx, names)
            else:
                selection = await select_speed(ctx, names)
        except SelectionFailed as exc:
            say(exc.say)
            raise GoalAborted(exc.reason) from None
        return self._command(goal.goal_id, g, selection, started, feedback, say)

    def _command(
        self,
        task_id: str,
        g: TaskGoal,
        selection: Selection,
        started: float,
        feedback: Callable[[str, str], None],
        say: Callable[[str], None],
    ) -> TaskResult:
        r = selection.result
        now = time.time()
        why = unusable(r, now, self.settings.max_selection_age_s)
        if why is not None:
            say(phrases.not_caught())
            raise GoalAborted(f"not commanding: {why}")
        assert r.position is not None
        handover = self._handover(feedback) if g.task == "give" else None
        robot = self.robot_frame()
        command = RobotCommand(
            task_id=task_id,
            action=g.task,
            target_id=r.target_id,
            target_name=r.target_name,
            position=r.position,
            strategy=r.strategy,
            handover=handover,
            position_robot=in_robot_frame(robot, r.position),
            handover_robot=in_robot_frame(robot, handover),
            stamp=now,
        )
        self.outputs.command(command)
        self.consumed_until = now
        if self.confirmer is not None:
            self.confirmer.selected(task_id, g.task, r, now)
        say(phrases.doing(g.task, r.target_name))
        feedback("commanded", f"{g.task} {r.target_id} ({r.strategy})")
        return TaskResult(
            task=g.task,
            target_id=r.target_id,
            target_name=r.target_name,
            strategy=r.strategy,
            position=r.position,
            time_to_select_s=max(0.0, r.stamp - started),
            command=command,
            handover=handover,
            strategies=selection.used,
        )

    def _handover(self, feedback: Callable[[str, str], None]) -> Point3:
        s = self.settings
        fallback = Point3(
            frame=WORKPLANE_FRAME,
            x=s.handover_location[0],
            y=s.handover_location[1],
            z=s.handover_location[2],
        )
        if s.handover == "location":
            return fallback
        ws = self.workspace()
        if ws is None or ws.frame is None:
            feedback("handover", "no workspace yet: handing over at the configured location")
            return fallback
        found = self.wrists.hand_position(ws, time.time(), s.wrist_max_age_s, s.handover_hand)
        if found is None:
            feedback("handover", "hand not seen: handing over at the configured location")
            return fallback
        hand, (x, y, z) = found
        feedback("handover", f"at the {hand} wrist ({x:.2f}, {y:.2f}, {z:.2f}) m")
        return Point3(frame=WORKPLANE_FRAME, x=x, y=y, z=z)
