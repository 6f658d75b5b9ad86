"""A pointed point as PointStamped CDR per frame, and deixis frames as TF frame ids. Pure.

Shared by the two places a pointed point can leave as ROS 2: the pointer itself (the default,
no relay hop) and the ros2 node (`ros2.points_from = "node"`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

from schemas.base import WORKPLANE_FRAME, Point3, camera_frame
from schemas.pointer import PointedPoint
from services.rmw.point_cdr import point_stamped_cdr

#: The frames a pointed point is published in, each on `{pointed}/{hand}/{frame}`.
POINTED_FRAMES = ("camera", "workplane", "robot")


@dataclass(frozen=True)
class Frames:
    """The TF frame id of each deixis frame, for one camera."""

    camera_id: str
    camera: str
    workplane: str
    robot: str

    def ros(self, frame: str) -> str:
        """The TF frame of a deixis frame name; ValueError for one this node does not publish."""
        if frame == WORKPLANE_FRAME:
            return self.workplane
        if frame == camera_frame(self.camera_id):
            return self.camera
        raise ValueError(f"frame {frame!r} is not camera:{self.camera_id} or {WORKPLANE_FRAME}")


def pointed_cdr_frames(
    pp: PointedPoint, frames: Frames, to_robot: Callable[[Point3], Point3 | None] | None
) -> Iterator[tuple[str, bytes]]:
    """The hot path: each frame's CDR made only once the one before has gone out, the camera
    frame first; the robot frame when `to_robot` gives the workplane point there. Nothing for
    an invalid point. A stamp CDR cannot carry raises ValueError on the first."""
    if not pp.valid or pp.point is None:
        return
    at = pp.frame_stamp
    p = pp.point
    yield "camera", point_stamped_cdr(at, frames.ros(p.frame), p.x, p.y, p.z)
    if pp.point_workplane is not None:
        wp = pp.point_workplane
        yield "workplane", point_stamped_cdr(at, frames.ros(wp.frame), wp.x, wp.y, wp.z)
        r = to_robot(wp) if to_robot is not None else None
        if r is not None:
            yield "robot", point_stamped_cdr(at, frames.robot, r.x, r.y, r.z)
