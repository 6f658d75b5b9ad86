"""deixis messages as ROS 2 messages and back. Pure: no Zenoh, no clock.

Frames: a deixis point names its frame (`camera:{cam}`, `workplane`); ROS names TF frames
(`ros2.camera_frame`, `ros2.workplane_frame`, `ros2.robot_frame`). The TF tree is
robot base -> workplane -> camera, the way a robot's tree grows from its base: the camera is a
child of the table it was calibrated on, and the table of the robot once that transform is known.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from schemas.base import Point3
from schemas.interaction import RobotCommand, TaskName, Transcript
from schemas.pointer import PointedPoint
from services.geometry import matrix_to_quat, quat_to_matrix
from services.rmw import pointed as rmw_pointed
from services.rmw.point_cdr import stamp_parts
from services.rmw.pointed import Frames
from services.ros2 import types as t
from services.workspace.model import WorkspaceModel
from services.workspace.robot_frame import RobotFrameModel

FloatArray = NDArray[np.float64]
TASKS: tuple[TaskName, ...] = ("pick", "place", "give")


@dataclass(frozen=True)
class RobotFrame:
    """The workplane -> robot base transform: `p_robot = rotation @ p_workplane + translation`
    (metres). As a TF it is the workplane's pose in the robot base frame."""

    rotation: FloatArray
    translation: FloatArray

    @classmethod
    def from_model(cls, model: RobotFrameModel) -> RobotFrame:
        """From the frame services use (the robot base in the workplane), inverted."""
        to_robot = model.base.inverse()
        return cls(np.array(to_robot.rotation), np.array(to_robot.translation))

    @classmethod
    def of(cls, quaternion_xyzw: ArrayLike, translation: ArrayLike) -> RobotFrame:
        return cls(
            quat_to_matrix(np.asarray(quaternion_xyzw, dtype=np.float64)),
            np.asarray(translation, dtype=np.float64).reshape(3),
        )

    def apply(self, point_workplane: Point3, frame: str) -> Point3:
        p = self.rotation @ np.asarray(point_workplane.as_tuple()) + self.translation
        return Point3.of(frame, p)


def stamp(seconds: float) -> Any:
    """builtin_interfaces/Time from Unix seconds."""
    sec, nanosec = stamp_parts(seconds)
    return t.new("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec)


def seconds(ros_time: Any) -> float:
    return float(ros_time.sec) + float(ros_time.nanosec) * 1e-9


def header(at: float, frame_id: str) -> Any:
    return t.new("std_msgs/msg/Header", stamp=stamp(at), frame_id=frame_id)


def point(p: Point3 | tuple[float, float, float]) -> Any:
    x, y, z = p.as_tuple() if isinstance(p, Point3) else p
    return t.new("geometry_msgs/msg/Point", x=float(x), y=float(y), z=float(z))


def point_stamped(p: Point3, at: float, frame_id: str) -> Any:
    return t.new(t.POINT_STAMPED, header=header(at, frame_id), point=point(p))


def pointed(pp: PointedPoint, frames: Frames, robot: RobotFrame | None) -> dict[str, Any]:
    """A valid point as PointStamped per frame ('camera', 'workplane', 'robot' when known),
    stamped with its camera frame's time; nothing for an invalid one."""
    if not pp.valid or pp.point is None:
        return {}
    out = {"camera": point_stamped(pp.point, pp.frame_stamp, frames.ros(pp.point.frame))}
    if pp.point_workplane is not None:
        wp = pp.point_workplane
        out["workplane"] = point_stamped(wp, pp.frame_stamp, frames.ros(wp.frame))
        if robot is not None:
            out["robot"] = point_stamped(robot.apply(wp, "robot"), pp.frame_stamp, frames.robot)
    return out


def pointed_cdr(pp: PointedPoint, frames: Frames, robot: RobotFrame | None) -> dict[str, bytes]:
    """`pointed` as CDR bytes, straight (services/rmw/point_cdr.py), by frame."""
    return dict(pointed_cdr_frames(pp, frames, robot))


def pointed_cdr_frames(
    pp: PointedPoint, frames: Frames, robot: RobotFrame | None
) -> Iterator[tuple[str, bytes]]:
    """The node's hot path (`services/rmw/pointed.py`), the robot frame from its transform."""
    return rmw_pointed.pointed_cdr_frames(
        pp, frames, None if robot is None else lambda wp: robot.apply(wp, "robot")
    )


def _quaternion(rotation: FloatArray) -> Any:
    x, y, z, w = (float(v) for v in matrix_to_quat(rotation))
    return t.new("geometry_msgs/msg/Quaternion", x=x, y=y, z=z, w=w)


def transform(
    parent: str, child: str, rotation: FloatArray, translation: ArrayLike, at: float
) -> Any:
    """geometry_msgs/TransformStamped: `child`'s pose in `parent` (p_parent = R p_child + t)."""
    tx, ty, tz = (float(v) for v in np.asarray(translation, dtype=np.float64).reshape(3))
    return t.new(
        "geometry_msgs/msg/TransformStamped",
        header=header(at, parent),
        child_frame_id=child,
        transform=t.new(
            "geometry_msgs/msg/Transform",
            translation=t.new("geometry_msgs/msg/Vector3", x=tx, y=ty, z=tz),
            rotation=_quaternion(rotation),
        ),
    )


def tf_static(
    workspace: WorkspaceModel | None, frames: Frames, robot: RobotFrame | None, at: float
) -> Any:
    """TFMessage: workplane -> camera (the inverse of the workspace's frame), robot -> workplane."""
    transforms = []
    if workspace is not None:
        r = workspace.frame.rotation  # p_camera = origin + r @ p_workplane
        transforms.append(
            transform(frames.workplane, frames.camera, r.T, -r.T @ workspace.frame.origin, at)
        )
    if robot is not None:
        transforms.append(
            transform(frames.robot, frames.workplane, robot.rotation, robot.translation, at)
        )
    return t.new(t.TF_MESSAGE, transforms=transforms)


# --- RViz markers ----------------------------------------------------------------------------

_MARKER = "visualization_msgs/msg/Marker"
_HAND_IDS = {"right": 1, "left": 2}
_COLOURS = {"table": (0.6, 0.6, 0.6), "right": (0.1, 0.5, 1.0), "left": (1.0, 0.5, 0.1)}
MARKER_LIFETIME_S = 1.0


def _colour(name: str, alpha: float = 1.0) -> Any:
    r, g, b = _COLOURS[name]
    return t.new("std_msgs/msg/ColorRGBA", r=r, g=g, b=b, a=alpha)


def _marker(
    ns: str,
    mid: int,
    kind: int,
    at: float,
    frame_id: str,
    scale: tuple[float, float, float],
    colour: str,
    points: list[Any] | None = None,
    position: Any = None,
    lifetime_s: float = 0.0,
    action: int = 0,
) -> Any:
    life_ns = int(lifetime_s * 1e9)
    return t.new(
        _MARKER,
        header=header(at, frame_id),
        ns=ns,
        id=mid,
        type=kind,
        action=action,
        pose=t.new(
            "geometry_msgs/msg/Pose",
            position=position if position is not None else point((0.0, 0.0, 0.0)),
            orientation=t.new("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=0.0, w=1.0),
        ),
        scale=t.new("geometry_msgs/msg/Vector3", x=scale[0], y=scale[1], z=scale[2]),
        color=_colour(colour),
        lifetime=t.new(
            "builtin_interfaces/msg/Duration",
            sec=life_ns // 1_000_000_000,
            nanosec=life_ns % 1_000_000_000,
        ),
        frame_locked=False,
        points=points or [],
        colors=[],
        texture_resource="",
        texture=t.new(
            "sensor_msgs/msg/CompressedImage",
            header=header(0.0, ""),
            format="",
            data=np.zeros(0, dtype=np.uint8),
        ),
        uv_coordinates=[],
        text="",
        mesh_resource="",
        mesh_file=t.new(
            "visualization_msgs/msg/MeshFile", filename="", data=np.zeros(0, dtype=np.uint8)
        ),
        mesh_use_embedded_materials=False,
    )


def table_marker(workspace: WorkspaceModel, frames: Frames, at: float) -> Any:
    """The table's outline, closed, in the workplane frame (z = 0)."""
    corners = [point((float(x), float(y), 0.0)) for x, y in workspace.polygon_xy.tolist()]
    return _marker(
        "table", 0, 4, at, frames.workplane, (0.005, 0.0, 0.0), "table", corners + corners[:1]
    )


def hand_markers(pp: PointedPoint, frames: Frames, at: float) -> list[Any]:
    """The ray (shoulder -> point, an arrow) and the point (a sphere) of one hand, camera frame;
    DELETE for both while the hand points nowhere."""
    mid = _HAND_IDS[pp.hand]
    frame = frames.camera
    if not pp.valid or pp.point is None or pp.shoulder is None:
        return [
            _marker(ns, mid, kind, at, frame, (0.01, 0.01, 0.01), pp.hand, action=2)
            for ns, kind in (("ray", 0), ("point", 2))
        ]
    frames.ros(pp.point.frame)  # a point in another camera's frame is refused here
    life = MARKER_LIFETIME_S
    return [
        _marker(
            "ray",
            mid,
            0,
            at,
            frame,
            (0.01, 0.02, 0.03),
            pp.hand,
            [point(pp.shoulder), point(pp.point)],
            lifetime_s=life,
        ),
        _marker(
            "point",
            mid,
            2,
            at,
            frame,
            (0.03, 0.03, 0.03),
            pp.hand,
            position=point(pp.point),
            lifetime_s=life,
        ),
    ]


def marker_array(markers: list[Any]) -> Any:
    return t.new(t.MARKER_ARRAY, markers=markers)


# --- robot commands and tasks ------------------------------------------------------------------


def robot_command(cmd: RobotCommand, frames: Frames) -> Any:
    """deixis_msgs/RobotCommand; positions in the workplane frame, as deixis commands them."""
    frame = frames.ros(cmd.position.frame)
    handover = cmd.handover
    if handover is not None:
        frames.ros(handover.frame)
    return t.new(
        t.ROBOT_COMMAND,
        header=header(cmd.stamp, frame),
        task_id=cmd.task_id,
        action=cmd.action,
        target_id=cmd.target_id,
        target_name=cmd.target_name,
        strategy=cmd.strategy,
        position=point(cmd.position),
        has_handover=handover is not None,
        handover=point(handover if handover is not None else (0.0, 0.0, 0.0)),
    )


def selection(cmd: RobotCommand, frames: Frames) -> Any:
    """The commanded target as a PointStamped (what RViz shows)."""
    return point_stamped(cmd.position, cmd.stamp, frames.ros(cmd.position.frame))


def task_status(
    at: float,
    frames: Frames,
    goal_id: str,
    task: str,
    text: str,
    status: str,
    reason: str = "",
    target_id: str = "",
    target_name: str = "",
    strategy: str = "",
    position: Point3 | None = None,
) -> Any:
    frame = frames.workplane if position is None else frames.ros(position.frame)
    return t.new(
        t.TASK_STATUS,
        header=header(at, frame),
        goal_id=goal_id,
        task=task,
        text=text,
        status=status,
        reason=reason,
        target_id=target_id,
        target_name=target_name,
        strategy=strategy,
        has_position=position is not None,
        position=point(position if position is not None else (0.0, 0.0, 0.0)),
    )


# --- inbound -----------------------------------------------------------------------------------


def transcript(text: str, at: float) -> Transcript:
    """A std_msgs/String from ROS as a final transcript (the speech strategies hear it)."""
    return Transcript(text=text, is_final=True, confidence=1.0, source="ros2", stamp=at)


@dataclass(frozen=True)
class TaskRequest:
    task: TaskName
    text: str


def task_request(text: str) -> TaskRequest:
    """'pick the red bolt' -> task pick with that text; ValueError saying what is expected."""
    words = text.strip().split()
    first = words[0].lower() if words else ""
    for task in TASKS:
        if first == task:
            return TaskRequest(task, " ".join(words))
    raise ValueError(
        f"a task goal starts with {', '.join(TASKS)} (e.g. 'pick the red bolt'), got {text!r}"
    )
