"""The ros2 service: a ROS 2 node on rmw_zenoh's keys, on the cell's own Zenoh session.

Out: each hand's pointed point (PointStamped in the camera, workplane and, once known, robot
frames), RViz markers (throttled to `ros2.markers_hz`, the rest counted dropped), /tf_static
(transient local), robot commands and their targets. In: a std_msgs/String transcript (becomes a
deixis Transcript) and a std_msgs/String task goal ('pick the red bolt', sent to the
orchestrator; its progress comes back as deixis_msgs/TaskStatus). It observes the pipeline only:
nothing in deixis waits on it.
"""

from __future__ import annotations

import asyncio
import logging
import struct
import threading
import time
from typing import Any

from schemas import keys
from schemas.action import TaskFeedback, TaskGoal, TaskResult
from schemas.base import BOTH_HANDS, Hand
from schemas.interaction import RobotCommand
from schemas.pointer import PointedPoint
from services.rmw.graph import RosPublisher
from services.rmw.names import DEFAULT_QOS, TF_STATIC_QOS, NodeName, resolve
from services.rmw.point_cdr import stamp_parts
from services.rmw.pointed import Frames
from services.ros2 import convert
from services.ros2 import types as t
from services.ros2.convert import RobotFrame
from services.ros2.graph import Received, RosGraph, publish
from services.runtime.actions import ActionClient
from services.runtime.bridge import Policy, call_soon
from services.runtime.bridge import Received as Sampled
from services.runtime.node import Node
from services.workspace.live import follow
from services.workspace.model import WorkspaceModel
from services.workspace.robot_live import LiveRobotFrame

log = logging.getLogger(__name__)

FRAMES = ("camera", "workplane", "robot")
COMMAND_QUEUE = 64


class Ros2Node:
    """The ROS side of one deixis cell; `close()` undeclares it before the session closes."""

    def __init__(self, node: Node) -> None:
        self.node = node
        s = node.settings
        self.r = s.ros2
        self.frames = Frames(
            s.camera.id, self.r.camera_frame, self.r.workplane_frame, self.r.robot_frame
        )
        self.graph = RosGraph(
            node.session,
            NodeName(
                self.r.domain_id,
                str(node.session.info.zid()),
                self.r.namespace,
                self.r.node_name,
                self.r.enclave,
            ),
        )
        self.workspace: WorkspaceModel | None = None
        self.robot: RobotFrame | None = None
        self._last_markers = 0.0
        self._markers_lock = threading.Lock()
        self._hands: dict[Hand, PointedPoint] = {}
        self._tasks: set[asyncio.Task[None]] = set()
        topics = self.r.topics
        #: Whether this node puts the pointed points on ROS 2; else the pointer does, itself.
        self.relays_points = not s.pointer_publishes_ros2
        self.pointed: dict[tuple[Hand, str], RosPublisher] = {}
        for hand in BOTH_HANDS if self.relays_points else ():
            for frame in ("camera", "workplane"):
                self.pointed[(hand, frame)] = self._publisher(
                    f"{topics.pointed}/{hand}/{frame}", t.POINT_STAMPED
                )
        self.markers = self._publisher(topics.markers, t.MARKER_ARRAY)
        self.tf_static = self.graph.typed_publisher(
            self.fq(topics.tf_static), t.TF_MESSAGE, TF_STATIC_QOS
        )
        self.command = self._publisher(topics.robot_command, t.ROBOT_COMMAND)
        self.selection = self._publisher(topics.selection, t.POINT_STAMPED)
        self.task_status = self._publisher(topics.task_status, t.TASK_STATUS)
        self.transcript_pub = node.publisher(keys.transcript(node.cell), block=True)
        self.tasks: ActionClient[TaskResult, TaskFeedback] = ActionClient(
            node, keys.orchestrator_action(node.cell), TaskResult, TaskFeedback
        )
        for topic, take in ((topics.transcript, self.on_transcript), (topics.task, self.on_task)):
            self.graph.subscription(
                self.fq(topic), t.STRING, DEFAULT_QOS, node.loop, take, self._refuse, self._received
            )
        log.info(
            "ROS 2 node %s in namespace %s, domain %d: %d liveliness tokens",
            self.r.node_name,
            self.r.namespace,
            self.r.domain_id,
            len(self.graph.tokens),
        )

    def fq(self, topic: str) -> str:
        return resolve(topic, self.r.namespace)

    def _publisher(self, topic: str, type_name: str) -> RosPublisher:
        return self.graph.typed_publisher(self.fq(topic), type_name, DEFAULT_QOS)

    def _published(self, pub: RosPublisher, message: Any, at: float | None = None) -> None:
        """Publish and count; safe on Zenoh's threads too (the count goes to the loop)."""
        publish(pub, message, None if at is None else int(at * 1e9))
        self.node.count_published(pub.key)

    def _refuse_off_loop(self, key: str, kind: str, detail: str) -> None:
        call_soon(self.node.loop, self.node.reject_kind, key, kind, detail)

    def _refuse(self, key: str, kind: str, detail: str) -> None:
        self.node.reject_kind(key, kind, detail)

    def _received(self, key: str) -> None:
        self.node.counters.received[key] += 1

    # --- frames ---------------------------------------------------------------------------------

    def set_robot_frame(self, robot: RobotFrame) -> None:
        """Use a workplane -> robot base transform from now on: robot-frame points and the
        robot base on /tf_static. The robot-frame publishers are declared the first time."""
        first = self.robot is None
        self.robot = robot
        if first and self.relays_points:
            for hand in BOTH_HANDS:
                self.pointed[(hand, "robot")] = self._publisher(
                    f"{self.r.topics.pointed}/{hand}/robot", t.POINT_STAMPED
                )
        self.publish_tf()

    def set_workspace(self, model: WorkspaceModel) -> None:
        self.workspace = model
        self.publish_tf()

    def publish_tf(self) -> None:
        """The whole static tree in one message: the cache keeps the last one for late joiners."""
        if self.workspace is None and self.robot is None:
            return
        self._published(
            self.tf_static, convert.tf_static(self.workspace, self.frames, self.robot, time.time())
        )

    # --- deixis -> ROS --------------------------------------------------------------------------

    def on_point(self, rx: Sampled[PointedPoint]) -> None:
        """On Zenoh's thread (the latency of this relay is its product): the frames and the
        robot frame are read as the loop last set them, whole objects swapped atomically."""
        pp = rx.msg
        workspace, robot = self.workspace, self.robot
        try:
            if self.relays_points:
                for frame, payload in convert.pointed_cdr_frames(pp, self.frames, robot):
                    pub = self.pointed[(pp.hand, frame)]
                    pub.publish_raw(payload, int(pp.frame_stamp * 1e9))
                    self.node.count_published(pub.key)
            else:  # the pointer put them already: only whether ROS time holds the stamp
                stamp_parts(pp.frame_stamp)
        except ValueError as exc:  # the stamp: raised before the first frame goes out
            self._refuse_off_loop(rx.key, "not_ros", str(exc))
            return
        self._hands[pp.hand] = pp
        self.publish_markers(rx.key, workspace)

    def publish_markers(self, key: str, workspace: WorkspaceModel | None) -> None:
        now = time.time()
        with self._markers_lock:  # both hands' threads come here
            if now - self._last_markers < 1.0 / self.r.markers_hz:
                call_soon(self.node.loop, self.node.drop, self.markers.key)
                return
            self._last_markers = now
        markers: list[Any] = []
        if workspace is not None:
            markers.append(convert.table_marker(workspace, self.frames, now))
        try:
            for pp in list(self._hands.values()):
                markers.extend(convert.hand_markers(pp, self.frames, now))
        except ValueError as exc:
            self._refuse_off_loop(key, "not_ros", str(exc))
            return
        self._published(self.markers, convert.marker_array(markers))

    def on_command(self, cmd: RobotCommand, key: str) -> None:
        """A value CDR cannot carry (a stamp past 2038, an integer over its field's width)
        is refused (`not_ros`) as a frame this node does not know is: counted, logged, the node
        serves on."""
        try:
            command = convert.robot_command(cmd, self.frames)
            target = convert.selection(cmd, self.frames)
            self._published(self.command, command)
            self._published(self.selection, target)
        except (ValueError, struct.error) as exc:
            self.node.reject_kind(key, "not_ros", str(exc))

    # --- ROS -> deixis --------------------------------------------------------------------------

    def on_transcript(self, rx: Received) -> None:
        self.transcript_pub.put(convert.transcript(rx.message.data, time.time()))

    def on_task(self, rx: Received) -> None:
        try:
            request = convert.task_request(rx.message.data)
        except ValueError as exc:
            self.node.reject_kind(rx.key, "task", str(exc))
            return
        task = self.node.loop.create_task(self.run_task(request))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def run_task(self, request: convert.TaskRequest) -> None:
        goal = TaskGoal(
            task=request.task, text=request.text, since=time.time(), timeout_s=self.r.task_timeout_s
        )
        g = await self.tasks.send_goal(goal)
        log.info("task %r from ROS 2: %s %s", request.text, g.goal_id, g.status.value)
        self._task_status(g.goal_id, request, g.status.value, g.reason)
        if g.done():
            return
        await g.wait(self.r.task_timeout_s + 5.0)
        result = g.result
        self._task_status(
            g.goal_id,
            request,
            g.status.value,
            g.reason,
            result.target_id if result else "",
            result.target_name if result else "",
            result.strategy if result else "",
            result.position if result else None,
        )

    def _task_status(
        self, goal_id: str, request: convert.TaskRequest, status: str, reason: str, *rest: Any
    ) -> None:
        try:
            message = convert.task_status(
                time.time(), self.frames, goal_id, request.task, request.text, status, reason, *rest
            )
        except ValueError as exc:
            self.node.reject_kind(self.task_status.key, "not_ros", str(exc))
            return
        self._published(self.task_status, message)

    # --- running --------------------------------------------------------------------------------

    def points(self, hand: Hand) -> None:
        key = keys.pointer_hand(self.node.cell, self.frames.camera_id, hand)
        self.node.subscribe_in_thread(key, PointedPoint, self.on_point)

    async def commands(self) -> None:
        key = keys.robot_command(self.node.cell)
        async for item in self.node.subscribe(key, RobotCommand, Policy.FIFO, COMMAND_QUEUE):
            self.on_command(item.msg, item.key)

    async def workspaces(self) -> None:
        """The table the pointer uses, followed live (file, publications, queryable)."""
        await follow(self.node, self.set_workspace)

    async def run(self) -> None:
        for hand in BOTH_HANDS:
            self.points(hand)
        await asyncio.gather(self.commands(), self.workspaces())

    async def close(self) -> None:
        for task in list(self._tasks):
            task.cancel()
        if self._tasks:
            await asyncio.wait(self._tasks, timeout=0.5)
        self.graph.close()


async def main(node: Node) -> None:
    ros = Ros2Node(node)
    s = node.settings
    robot = LiveRobotFrame(
        node,
        s.robot.file,
        s.robot.watch_s,
        lambda model: ros.set_robot_frame(RobotFrame.from_model(model)),
    )
    robot_task = asyncio.create_task(robot.run())
    try:
        await ros.run()
    finally:
        robot_task.cancel()
        await asyncio.gather(robot_task, return_exceptions=True)
        await ros.close()
