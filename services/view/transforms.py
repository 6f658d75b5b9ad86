"""The frame tree the viewer draws the scene in, one function per transform.

Each source takes what the view knows of the cell (its `Snapshot`) and returns one transform,
or None while it cannot say (no workspace yet). Today the tree is the camera and the
workplane on it; a robot base joins as one more function in `SOURCES` once the cell knows
where the robot stands (parent `workplane`, child the robot's base frame).
Pure: no Zenoh, no Foxglove.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from schemas.base import WORKPLANE_FRAME, camera_frame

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


Source = Callable[["Snapshot"], Transform | None]
#: Every transform the view publishes, in tree order.
SOURCES: tuple[Source, ...] = (workplane_in_camera,)


def transforms(snap: Snapshot, sources: tuple[Source, ...] = SOURCES) -> list[Transform]:
    """The transforms known now."""
    return [t for t in (source(snap) for source in sources) if t is not None]
