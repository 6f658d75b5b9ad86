"""The pointer's own points on their ROS 2 topics: the pointer as a ROS 2 node on rmw_zenoh.

When the cell runs the ros2 service (`Settings.pointer_publishes_ros2`), the PointStamped of each
hand and frame leaves the process that made the point, right after its PointedPoint: a ROS user
then gets it as soon as a deixis subscriber does, with no relay's decode and hop in between. The
topics, QoS and frame ids are the ros2 node's (`[ros2]`); the node is `ros2.pointer_node_name`
in `ros2.namespace`. No rosbags: the CDR is written straight (services/rmw/point_cdr.py).
"""

from __future__ import annotations

import zenoh

from schemas.base import Hand, Point3
from schemas.pointer import PointedPoint
from services.rmw.graph import RmwNode, RosPublisher
from services.rmw.names import DEFAULT_QOS, NodeName, resolve
from services.rmw.pointed import POINTED_FRAMES, Frames, pointed_cdr_frames
from services.rmw.rostype import POINT_STAMPED
from settings import Settings


class RosPoints:
    """Publishers `{pointed}/{hand}/{frame}` for the pointer's hands; the robot frame's are
    declared with the first point that has a robot-frame position. `close()` before the
    session closes."""

    def __init__(self, session: zenoh.Session, s: Settings) -> None:
        r = s.ros2
        self.namespace = r.namespace
        self.topic = r.topics.pointed
        self.frames = Frames(s.camera.id, r.camera_frame, r.workplane_frame, r.robot_frame)
        self.graph = RmwNode(
            session,
            NodeName(
                r.domain_id, str(session.info.zid()), r.namespace, r.pointer_node_name, r.enclave
            ),
        )
        self.publishers: dict[tuple[Hand, str], RosPublisher] = {}
        for hand in s.pointer.hands:
            for frame in POINTED_FRAMES[:2]:
                self._declare(hand, frame)

    def _declare(self, hand: Hand, frame: str) -> RosPublisher:
        fq = resolve(f"{self.topic}/{hand}/{frame}", self.namespace)
        pub = self.graph.publisher(fq, POINT_STAMPED, DEFAULT_QOS)
        self.publishers[(hand, frame)] = pub
        return pub

    def publish(self, pp: PointedPoint) -> list[str]:
        """Put a valid point in each frame it has; returns the keys it put on. ValueError for a
        stamp builtin_interfaces/Time cannot hold (before anything went out)."""
        robot = pp.point_robot

        def to_robot(_workplane: Point3) -> Point3 | None:
            return robot

        keys = []
        for frame, payload in pointed_cdr_frames(pp, self.frames, to_robot):
            stamp_ns = int(pp.frame_stamp * 1e9)  # once the first CDR has checked the stamp
            pub = self.publishers.get((pp.hand, frame)) or self._declare(pp.hand, frame)
            pub.publish_raw(payload, stamp_ns)
            keys.append(pub.key)
        return keys

    def close(self) -> None:
        self.graph.close()
