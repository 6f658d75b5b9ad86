"""A stand-in for camera + pose + pointer + detector in the test process: pointed points at a
chosen spot (30 Hz), detections of a chosen layout (5 Hz), the workspace queryable, and a record
of what the orchestrator and the strategies publish. Cheap enough to leave the CPU to the
services under test."""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass, field

from schemas import keys
from schemas.action import GoalState, GoalStatusArray
from schemas.base import Point3
from schemas.codec import decode
from schemas.interaction import Detection, Detections, RobotCommand, Say, Transcript
from schemas.pointer import PointedPoint
from schemas.workspace import Plane, WorkplaneFrame, Workspace
from services.runtime.bridge import RawSample
from services.runtime.node import Node, QueryIn

CELL = "demo"
CAM = "camera:cam0"
WP = "workplane"

#: The simulated cell's objects: (id, class, group, x, y).
STANDARD = [
    ("bolt_s1", "small bolt", "small_bolt", 0.31, 0.215),
    ("bolt_s2", "small bolt", "small_bolt", 0.49, 0.215),
    ("bolt_b1", "big bolt", "big_bolt", 0.26, 0.40),
    ("screwdriver", "screwdriver", "screwdriver", 0.56, 0.40),
]


def identity_workspace() -> Workspace:
    """Camera frame = workplane frame: wrists come out as given."""
    corners = [
        Point3(frame=CAM, x=0.0, y=0.0, z=0.0),
        Point3(frame=CAM, x=0.0, y=0.6, z=0.0),
        Point3(frame=CAM, x=0.8, y=0.6, z=0.0),
        Point3(frame=CAM, x=0.8, y=0.0, z=0.0),
    ]
    return Workspace(
        camera_id="cam0",
        corners=corners,
        plane=Plane(frame=CAM, normal=(0.0, 0.0, 1.0), d=0.0, residual_m=0.0),
        frame=WorkplaneFrame(parent=CAM, origin=(0.0, 0.0, 0.0), quaternion=(0.0, 0.0, 0.0, 1.0)),
        source="test",
        stamp=time.time(),
    )


@dataclass
class Record:
    says: list[str] = field(default_factory=list)
    commands: list[RobotCommand] = field(default_factory=list)
    statuses: dict[str, dict[str, list[GoalState]]] = field(default_factory=dict)

    def states(self, server: str) -> dict[str, list[GoalState]]:
        return self.statuses.get(server, {})


class FakeCell:
    def __init__(self, node: Node) -> None:
        self.node = node
        self.aim: tuple[float, float] | None = None
        self.wrist: tuple[float, float, float] = (0.40, 0.70, 0.25)
        self.layout = list(STANDARD)
        self.record = Record()
        self._point_pub = node.publisher(keys.pointer_hand(CELL, "cam0", "right"))
        self._det_pub = node.publisher(keys.detections(CELL))
        self._speech_pub = node.publisher(keys.transcript(CELL), block=True)
        self._seq = 0
        self._tasks: list[asyncio.Task[None]] = []

        async def workspace(_: QueryIn) -> Workspace:
            return identity_workspace()

        node.queryable(keys.workspace(CELL), workspace)
        node.subscribe_callback(keys.feedback_say(CELL), self._on_say)
        node.subscribe_callback(keys.robot_command(CELL), self._on_command)
        node.subscribe_callback(f"{keys.cell_prefix(CELL)}/**/_action/status", self._on_status)

    def _on_say(self, raw: RawSample) -> None:
        self.record.says.append(decode(raw.payload, Say, raw.encoding).text)

    def _on_command(self, raw: RawSample) -> None:
        self.record.commands.append(decode(raw.payload, RobotCommand, raw.encoding))

    def _on_status(self, raw: RawSample) -> None:
        msg = decode(raw.payload, GoalStatusArray, raw.encoding)
        goals = self.record.statuses.setdefault(msg.server.rsplit("/", 1)[-1], {})
        for st in msg.statuses:
            seen = goals.setdefault(st.goal_id, [])
            if not seen or seen[-1] is not st.status:
                seen.append(st.status)

    def start(self) -> None:
        self._tasks = [
            asyncio.create_task(self._points()),
            asyncio.create_task(self._detections()),
        ]

    async def stop(self) -> None:
        for t in self._tasks:
            t.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)

    def can_be_heard(self) -> bool:
        """Whether a transcript subscriber has matched this feed's publisher: a `say` before
        that is lost, as on any fresh Zenoh publisher."""
        return self._speech_pub.has_subscribers()

    def say(self, text: str, **kw: object) -> None:
        fields: dict[str, object] = {"text": text, "source": "test", "stamp": time.time()}
        fields.update(kw)
        self._speech_pub.put(Transcript.model_validate(fields))

    async def _points(self) -> None:
        while True:
            now = time.time()
            self._seq += 1
            wx, wy, wz = self.wrist
            wrist = Point3(frame=CAM, x=wx, y=wy, z=wz)
            if self.aim is None:
                msg = PointedPoint(
                    camera_id="cam0",
                    hand="right",
                    valid=False,
                    reason="ray away",
                    wrist=wrist,
                    frame_seq=self._seq,
                    frame_stamp=now,
                    stamp=now,
                )
            else:
                jitter = 0.002 * (1 if self._seq % 2 else -1)
                x, y = self.aim[0] + jitter, self.aim[1]
                msg = PointedPoint(
                    camera_id="cam0",
                    hand="right",
                    valid=True,
                    point=Point3(frame=CAM, x=x, y=y, z=0.0),
                    point_workplane=Point3(frame=WP, x=x, y=y, z=0.0),
                    wrist=wrist,
                    frame_seq=self._seq,
                    frame_stamp=now,
                    stamp=now,
                )
            self._point_pub.put(msg)
            await asyncio.sleep(1 / 30)

    async def _detections(self) -> None:
        while True:
            objects = [
                Detection(id=i, class_name=c, group=g, position=Point3(frame=WP, x=x, y=y, z=0.0))
                for i, c, g, x, y in self.layout
            ]
            self._det_pub.put(Detections(source="test", stamp=time.time(), objects=objects))
            await asyncio.sleep(0.2)
