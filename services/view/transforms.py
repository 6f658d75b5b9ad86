"""The frame tree the viewer draws the scene in, one function per transform.

Each source takes what the view knows of the cell (its `Snapshot`) and returns one transform,
or None while it cannot say (no workspace yet). The tree is the camera, the workplane on it,
and the robot base on the workplane once `deixis calibrate robot` has stored where it stands.
Pure: no Zenoh, no Foxglove.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from schemas.base import ROBOT_BASE_FRAME, WORKPLANE_FRAME, camera_frame
from services.geometry import matrix_to_quat

if TYPE_CHECKING:
    from services.view.state import Snapshot

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class Transform:
    """The child frame's pose in the parent: p_parent = rotation * p_child + translation;
    rotation as a unit quaternion (x, y, z, w)."""

    parent: str
    child: str
    translation: Vec3
    rotation: Quat


def workplane_in_camera(snap: Snapshot) -> Transform | None:
    """camera:{cam} -> workplane, from the workspace in use."""
    ws = snap.workspace
    if ws is None:
        return None
    o, q = ws.frame.origin, ws.frame.quaternion
    return Transform(
        camera_frame(ws.camera_id),
        WORKPLANE_FRAME,
        (float(o[0]), float(o[1]), float(o[2])),
        (float(q[0]), float(q[1]), float(q[2]), float(q[3])),
    )


def robot_base_in_workplane(snap: Snapshot) -> Transform | None:
    """workplane -> robot_base, from the robot frame in use (None until one is known)."""
    if snap.robot is None:
        return None
    base = snap.robot.base  # p_workplane = R p_robot_base + t
    t = base.translation
    x, y, z, w = (float(v) for v in matrix_to_quat(base.rotation))
    return Transform(
        WORKPLANE_FRAME, ROBOT_BASE_FRAME, (float(t[0]), float(t[1]), float(t[2])), (x, y, z, w)
    )


Source = Callable[["Snapshot"], Transform | None]
#: Every transform the view publishes, in tree order.
SOURCES: tuple[Source, ...] = (workplane_in_camera, robot_base_in_workplane)


def transforms(snap: Snapshot, sources: tuple[Source, ...] = SOURCES) -> list[Transform]:
    """The transforms known now."""
    return [t for t in (source(snap) for source in sources) if t is not None]
