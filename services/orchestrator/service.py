"""The orchestrator service: the task action server, spoken commands, robot commands, speech.

Tasks come as goals on `deixis/{cell}/orchestrator` (any client, `deixis task ...`) or from a
spoken command in a transcript, which becomes a local goal of the same server. While a task
runs, a command for the same task is evidence for it (the speech strategies hear it); a
command for another task supersedes it.
"""

from __future__ import annotations

import asyncio
import logging
import time

from schemas import keys
from schemas.action import TaskFeedback, TaskGoal, TaskResult
from schemas.interaction import Say, Transcript
from schemas.pointer import PointedPoint
from schemas.workspace import Workspace
from services.orchestrator.commands import parse_command
from services.orchestrator.confirm import Confirmer
from services.orchestrator.handover import WristTracker
from services.orchestrator.race import Strategies
from services.orchestrator.tasks import Outputs, TaskRunner
from services.runtime.actions import ActionServer, ServerGoal
from services.runtime.bridge import Policy
from services.runtime.node import Node, new_goal_id
from services.speech.gate import TranscriptGate
from services.workspace.live import follow
from services.workspace.model import WorkspaceModel
from services.workspace.robot_live import LiveRobotFrame
from settings import SettingsError

log = logging.getLogger(__name__)


class Orchestrator:
    def __init__(self, node: Node) -> None:
        self.node = node
        s = node.settings
        self.o = s.orchestrator
        for names in self.o.strategies.values():
            for name in [*names, self.o.group_strategy]:
                try:
                    keys.chunk(name, "strategy")
                except ValueError as exc:
                    raise SettingsError(f"orchestrator.strategies: {exc}") from exc
        self.wrists = WristTracker()
        self.workspace: Workspace | None = None
        self.gate = TranscriptGate(self.o.languages, self.o.min_confidence)
        self.command_pub = node.publisher(keys.robot_command(s.cell), block=True)
        self.say_pub = node.publisher(keys.feedback_say(s.cell), block=True)
        self.tasks: dict[str, str] = {}  # running goal id -> task name
        self.confirmer: Confirmer | None = None
        oc = s.pointer.online_correction
        if oc.enabled and {"grasp", "speech"} & set(oc.sources):
            confirm_pub = node.publisher(keys.pointer_confirm(s.cell, s.camera.id), block=True)
            self.confirmer = Confirmer(
                s.camera.id,
                oc.sources,
                self.o.confirm_words,
                self.o.confirm_window_s,
                confirm_pub.put,
            )
        self.robot = LiveRobotFrame(node, s.robot.file, s.robot.watch_s)
        strategies = Strategies(node)
        for name in {n for names in self.o.strategies.values() for n in names}:
            strategies.client(name)  # subscribed to feedback and status before the first task
        self.runner = TaskRunner(
            self.o,
            strategies,
            Outputs(self.command_pub.put, self.say),
            self.wrists,
            lambda: self.workspace,
            self.confirmer,
            lambda: self.robot.current,
        )
        self.server: ActionServer[TaskGoal, TaskResult, TaskFeedback] = ActionServer(
            node,
            keys.orchestrator_action(s.cell),
            TaskGoal,
            TaskFeedback,
            self.run,
            keep_results_s=self.o.keep_results_s,
            status_interval_s=s.status_interval_s,
        )

    async def run(self, goal: ServerGoal[TaskGoal, TaskFeedback]) -> TaskResult:
        """The task handler, remembering which task each running goal is."""
        self.tasks[goal.goal_id] = goal.goal.task
        try:
            return await self.runner.run(goal)
        finally:
            self.tasks.pop(goal.goal_id, None)

    def say(self, text: str, task_id: str | None) -> None:
        log.info("say: %s", text)
        self.say_pub.put(Say(text=text, task_id=task_id, stamp=time.time()))

    def on_transcript(self, t: Transcript, key: str) -> None:
        reason = self.gate.reason_to_ignore(t)
        if reason is not None:
            self.node.counters.dropped[f"transcript_{reason}"] += 1
            return
        if self.confirmer is not None and self.confirmer.heard(t.text, time.time()):
            return  # a yes for the last pick: a confirmation, not a command
        cmd = parse_command(t.text, self.o.commands)
        if cmd is None:
            return  # not a command: evidence for the speech strategies only
        active = list(self.tasks.items())
        if any(task == cmd.task for _, task in active):
            return  # the running task hears it through its speech strategies
        for gid, _ in active:
            log.info("task %s superseded by %r", gid, t.text)
            self.server.cancel(gid)
        goal_id = new_goal_id()
        resp = self.server.submit(
            TaskGoal(task=cmd.task, text=t.text, since=t.stamp, timeout_s=self.o.timeout_s),
            goal_id,
        )
        self.node.metrics["commands"] = self.node.metrics.get("commands", 0.0) + 1.0
        log.info("command %r -> %s task %s (%s)", t.text, cmd.task, goal_id, resp.reason or "ok")

    async def transcripts(self) -> None:
        async for item in self.node.subscribe(keys.transcript(self.node.cell), Transcript):
            self.on_transcript(item.msg, item.key)

    async def wrist_points(self, key: str) -> None:
        async for item in self.node.subscribe(key, PointedPoint, Policy.LATEST):
            self.wrists.add(item.msg)

    def set_workspace(self, model: WorkspaceModel) -> None:
        self.workspace = model.to_message()

    async def workspace_updates(self) -> None:
        """Hand-over works without a table (at the configured location) until one comes."""
        await follow(self.node, self.set_workspace)


async def main(node: Node) -> None:
    s = node.settings
    orch = Orchestrator(node)
    orch.server.start()
    tasks = [
        asyncio.create_task(orch.transcripts()),
        asyncio.create_task(orch.workspace_updates()),
        asyncio.create_task(orch.robot.run()),
    ] + [
        asyncio.create_task(orch.wrist_points(key))
        for key in keys.pointer_hands(s.cell, s.camera.id)
    ]
    log.info("orchestrator: tasks pick, place, give on %s", keys.orchestrator_action(s.cell))
    try:
        while True:
            node.metrics["tasks_active"] = float(len(orch.server.active()))
            await asyncio.sleep(1.0)
    finally:
        await orch.server.close()
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
