"""The view service: Zenoh in, a Foxglove WebSocket server out (`deixis view`, `deixis run view`).

An observer. Every message is validated as it arrives and only remembered (`ViewState`); two
timers turn what is remembered into Foxglove messages at the viewer's rates (`view.scene_hz`,
`view.image_hz`) on a worker thread each, and only for channels a viewer subscribes to. A frame
the timer does not take is counted in `dropped`; a tick that finds the worker still busy
is skipped and counted (`metrics.busy_skips`). The Foxglove server buffers
`view.client_backlog` messages per viewer and drops the oldest for a slow one: nothing here
ever waits for a viewer, and nothing upstream ever waits for the view.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from functools import partial
from typing import Any

import foxglove

from schemas import keys
from schemas.action import GoalFeedback, GoalStatusArray, SelectionFeedback
from schemas.base import camera_frame
from schemas.camera import Frame
from schemas.codec import DecodeError
from schemas.interaction import Detections, RobotCommand, Say
from schemas.pointer import PointedPoint
from services.runtime.bridge import Policy, RawSample, Received
from services.runtime.images import ImageError
from services.runtime.lifecycle import ServiceFatal
from services.runtime.node import Node
from services.view import foxglove_out as out
from services.view.channels import Channels
from services.view.images import check_jpeg, color_jpeg, depth_jpeg
from services.view.state import Snapshot, ViewState, build_scene
from services.view.transforms import transforms
from services.workspace.live import follow
from services.workspace.model import WorkspaceModel
from services.workspace.robot_frame import RobotFrameModel
from services.workspace.robot_live import LiveRobotFrame

log = logging.getLogger(__name__)


class Worker:
    """One thread for one kind of output: a job while the last is still running is skipped
    (and counted), so a slow encoder sheds load instead of queueing it."""

    def __init__(self, name: str, node: Node, frame_key: str) -> None:
        self.node = node
        self.frame_key = frame_key
        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix=name)
        self.busy: Future[None] | None = None

    def submit(self, job: Callable[[], None]) -> bool:
        if self.busy is not None and not self.busy.done():
            self.node.metrics["busy_skips"] += 1
            return False
        self.busy = self.pool.submit(self._run, job)
        return True

    def _run(self, job: Callable[[], None]) -> None:
        try:
            job()
        except ImageError as exc:
            # A frame the decoder accepted that OpenCV cannot encode: a bad input, counted.
            self.node.loop.call_soon_threadsafe(
                self.node.reject_kind, self.frame_key, exc.kind, exc.detail
            )
        except Exception:
            log.exception("view: encoding failed")

    def close(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)


class View:
    """The state, the server and its channels, and the worker that encodes for them."""

    def __init__(self, node: Node) -> None:
        self.node = node
        s = node.settings
        self.v = s.view
        self.cam = s.camera.id
        self.frame_key = keys.camera_frame(s.cell, self.cam)
        self.projection_key = keys.pointer_projection(s.cell, self.cam)
        self.state = ViewState(s)
        self.context = foxglove.Context()
        self.channels = Channels.open(self.context, self.cam)
        try:
            self.server = foxglove.start_server(
                name=f"deixis {s.cell}",
                host=self.v.host,
                port=self.v.port,
                context=self.context,
                message_backlog_size=self.v.client_backlog,
            )
        except Exception as exc:  # the SDK raises its own error types for bind failures
            raise ServiceFatal(
                f"view: cannot serve on {self.v.host}:{self.v.port} ({exc}): choose another "
                "port with --port or view.port"
            ) from exc
        self.frame: Frame | None = None
        self.projection: RawSample | None = None
        self.workers = {
            name: Worker(name, node, self.frame_key) for name in ("view-scene", "view-images")
        }
        node.metrics.update(scene_updates=0.0, images=0.0, busy_skips=0.0)

    @property
    def url(self) -> str:
        return f"ws://{self.v.host}:{self.server.port}"

    # --- inputs ---------------------------------------------------------------------------------

    def set_robot_frame(self, model: RobotFrameModel) -> None:
        """The robot base joins the frame tree (`/tf`) from the next scene tick."""
        self.state.robot = model

    def set_workspace(self, model: WorkspaceModel) -> None:
        self.state.workspace = model

    async def workspace(self) -> None:
        """The table the pointer uses, followed live (file, publications, queryable)."""
        await follow(self.node, self.set_workspace)

    async def frames(self) -> None:
        async for item in self.node.subscribe(self.frame_key, Frame, Policy.LATEST):
            if self.frame is not None:
                self.node.drop(item.key)  # the image timer did not take the one before
            self.frame = item.msg
            self.state.info = item.msg.info

    async def projections(self) -> None:
        async for raw in self.node.subscribe_raw(self.projection_key, Policy.LATEST, maxsize=1):
            self.node.counters.received[raw.key] += 1
            problem = check_jpeg(raw.payload, raw.encoding)
            if problem is not None:
                self.node.reject_kind(raw.key, "bad_jpeg", problem)
                continue
            if self.projection is not None:
                self.node.drop(raw.key)
            self.projection = raw

    async def points(self, key: str) -> None:
        async for item in self.node.subscribe(key, PointedPoint, Policy.FIFO, maxsize=64):
            self.state.point(item.msg, item.received)

    async def detections(self) -> None:
        key = keys.detections(self.node.cell)
        async for item in self.node.subscribe(key, Detections, Policy.LATEST):
            self.state.detected(item.msg, item.received)

    async def task_status(self) -> None:
        key = keys.action_key(keys.orchestrator_action(self.node.cell), "status")
        async for item in self.node.subscribe(key, GoalStatusArray, Policy.FIFO, maxsize=16):
            self.state.tasks.status(item.msg)

    async def task_feedback(self) -> None:
        key = keys.action_key(keys.orchestrator_action(self.node.cell), "feedback")
        async for item in self.node.subscribe(key, GoalFeedback, Policy.FIFO, maxsize=64):
            self._guarded(item, self._on_task_feedback)

    def _on_task_feedback(self, item: Received[GoalFeedback]) -> None:
        self.state.tasks.feedback(item.msg)
        text = item.msg.feedback.get("text", "")
        self._log(f"{item.msg.feedback.get('stage', '')}: {text}", "orchestrator")

    async def strategy_feedback(self, strategy: str) -> None:
        key = keys.action_key(keys.snap_action(self.node.cell, strategy), "feedback")
        async for item in self.node.subscribe(key, GoalFeedback, Policy.FIFO, maxsize=64):
            self._guarded(item, self._on_strategy_feedback)

    def _on_strategy_feedback(self, item: Received[GoalFeedback]) -> None:
        try:
            fb = SelectionFeedback.model_validate(item.msg.feedback)
        except ValueError as exc:
            raise DecodeError("wrong_schema", f"not a SelectionFeedback: {exc}") from exc
        strategy = item.key.split("/")[-3]
        self._log(fb.text, f"snap/{strategy}")

    async def commands(self) -> None:
        key = keys.robot_command(self.node.cell)
        async for item in self.node.subscribe(key, RobotCommand, Policy.FIFO, maxsize=16):
            c = item.msg
            self.state.tasks.command(c, item.received)
            self._log(f"robot: {c.action} {c.target_name} ({c.target_id})", "robot")

    async def said(self) -> None:
        key = keys.feedback_say(self.node.cell)
        async for item in self.node.subscribe(key, Say, Policy.FIFO, maxsize=64):
            self.state.said = item.msg.text
            self._log(item.msg.text, "say", item.msg.stamp)

    def _guarded(self, item: Received[Any], handle: Callable[[Received[Any]], None]) -> None:
        """A goal envelope whose inner message does not validate: counted and dropped."""
        try:
            handle(item)
        except DecodeError as err:
            self.node.reject(item.key, err)

    def _log(self, text: str, source: str, stamp: float | None = None) -> None:
        if self.channels.feedback.has_sinks():
            self.channels.feedback.log(out.log_line(text, source, stamp or time.time()))

    # --- outputs --------------------------------------------------------------------------------

    async def scene_ticks(self) -> None:
        period = 1.0 / self.v.scene_hz
        while True:
            await asyncio.sleep(period)
            ch = self.channels
            if ch.scene.has_sinks() or ch.tf.has_sinks():
                snap = self.state.snapshot(time.time())
                if self.workers["view-scene"].submit(partial(self._send_scene, snap)):
                    self.node.metrics["scene_updates"] += 1

    def _send_scene(self, snap: Snapshot) -> None:
        settings = self.node.settings
        known = transforms(snap)
        if known:
            self.channels.tf.log(out.frame_transforms(known, snap.now))
        if self.channels.scene.has_sinks():
            self.channels.scene.log(out.scene_update(build_scene(snap, settings), snap.now))

    async def image_ticks(self) -> None:
        period = 1.0 / self.v.image_hz
        while True:
            await asyncio.sleep(period)
            frame, projection = self.frame, self.projection
            ch = self.channels
            wants_frame = ch.color.has_sinks() or ch.depth.has_sinks() or ch.calibration.has_sinks()
            wants_projection = projection is not None and ch.projection.has_sinks()
            if (frame is None or not wants_frame) and not wants_projection:
                continue
            job_frame = frame if wants_frame else None
            job_projection = projection if wants_projection else None
            if self.workers["view-images"].submit(
                partial(self._send_images, job_frame, job_projection)
            ):
                if job_frame is not None:
                    self.frame = None
                    self.node.metrics["images"] += 1
                if job_projection is not None:
                    self.projection = None

    def _send_images(self, frame: Frame | None, projection: RawSample | None) -> None:
        v, ch = self.v, self.channels
        if projection is not None:
            ch.projection.log(out.jpeg(projection.payload, camera_frame(self.cam), time.time()))
        if frame is None:
            return
        fid, t, info = camera_frame(frame.camera_id), frame.stamp, frame.info
        if ch.calibration.has_sinks():
            ch.calibration.log(out.calibration(info, fid, t))
        if ch.color.has_sinks():
            ch.color.log(out.jpeg(color_jpeg(frame.color, v.jpeg_quality), fid, t))
        if frame.depth is not None and ch.depth.has_sinks():
            data = depth_jpeg(
                frame.depth, info.depth_scale, v.depth_near_m, v.depth_far_m, v.jpeg_quality
            )
            ch.depth.log(out.jpeg(data, fid, t))

    def close(self) -> None:
        for worker in self.workers.values():
            worker.close()
        self.server.stop()
        self.channels.close()


async def main(node: Node) -> None:
    s = node.settings
    view = View(node)
    robot = LiveRobotFrame(node, s.robot.file, s.robot.watch_s, view.set_robot_frame)
    log.info("view: Foxglove WebSocket on %s (open it in Foxglove or Lichtblick)", view.url)
    node.detail = view.url
    tasks = [
        asyncio.create_task(coro)
        for coro in (
            view.workspace(),
            view.frames(),
            view.projections(),
            view.detections(),
            view.task_status(),
            view.task_feedback(),
            *(view.strategy_feedback(name) for name in s.snap.strategies),
            view.commands(),
            view.said(),
            view.scene_ticks(),
            robot.run(),
            view.image_ticks(),
            *(view.points(k) for k in keys.pointer_hands(s.cell, s.camera.id)),
        )
    ]
    try:
        await asyncio.gather(*tasks)
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        view.close()
