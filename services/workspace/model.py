"""The table as the pointer uses it: plane, workplane frame and polygon, built from its corners."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from schemas.base import Point3, camera_frame
from schemas.workspace import Plane as PlaneMsg
from schemas.workspace import WorkplaneFrame as FrameMsg
from schemas.workspace import Workspace
from services.geometry import (
    GeometryError,
    Plane,
    WorkplaneFrame,
    camera_to_workplane,
    contains,
    fit_plane,
    frame_from_axes,
    quat_to_matrix,
)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class WorkspaceModel:
    """Corners (camera frame, reference order), their least-squares plane, frame and polygon."""

    camera_id: str
    corners: FloatArray  # (N, 3), N >= 3
    plane: Plane
    frame: WorkplaneFrame
    polygon_xy: FloatArray  # (N, 2) corners in workplane x, y
    source: str = "cell"

    @classmethod
    def from_corners(
        cls, camera_id: str, corners: ArrayLike, source: str = "cell"
    ) -> WorkspaceModel:
        """Build from 3+ ordered corners; 3 corners are completed to a parallelogram."""
        c = np.asarray(corners, dtype=np.float64)
        if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] < 3:
            raise GeometryError(f"a workspace needs at least 3 corners (x, y, z), got {c.shape}")
        if not np.all(np.isfinite(c)):
            raise GeometryError("workspace corners contain NaN or infinity")
        plane = fit_plane(c)
        # Three corners (lower-left, upper-left, upper-right) describe a rectangle's fourth.
        if c.shape[0] == 3:
            c = np.vstack([c, c[0] + c[2] - c[1]])
        frame = frame_from_axes(c[[0, 1, 2, -1]], plane.normal)
        polygon = camera_to_workplane(frame, c)[:, :2]
        return cls(camera_id, c, plane, frame, polygon, source)

    @classmethod
    def from_message(cls, msg: Workspace) -> WorkspaceModel:
        corners = [c.as_tuple() for c in msg.corners]
        return cls.from_corners(msg.camera_id, corners, msg.source)

    def to_workplane(self, points: ArrayLike) -> FloatArray:
        return camera_to_workplane(self.frame, points)

    def contains(self, points_camera: ArrayLike) -> NDArray[np.bool_]:
        """Inside the corner polygon, judged in the table's own 2D coordinates."""
        local = self.to_workplane(points_camera)
        result: NDArray[np.bool_] = contains(self.polygon_xy, local[:, :2])
        return result

    def to_message(self, stamp: float | None = None) -> Workspace:
        frame_name = camera_frame(self.camera_id)
        q = self.frame.quaternion
        return Workspace(
            camera_id=self.camera_id,
            corners=[Point3(frame=frame_name, x=x, y=y, z=z) for x, y, z in self.corners.tolist()],
            plane=PlaneMsg(
                frame=frame_name,
                normal=(
                    float(self.plane.normal[0]),
                    float(self.plane.normal[1]),
                    float(self.plane.normal[2]),
                ),
                d=float(self.plane.d),
                residual_m=float(self.plane.residual_m),
            ),
            frame=FrameMsg(
                parent=frame_name,
                origin=(
                    float(self.frame.origin[0]),
                    float(self.frame.origin[1]),
                    float(self.frame.origin[2]),
                ),
                quaternion=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
            ),
            source=self.source,
            stamp=time.time() if stamp is None else stamp,
        )


def rotation_of(msg: FrameMsg) -> FloatArray:
    return quat_to_matrix(np.asarray(msg.quaternion, dtype=np.float64))
