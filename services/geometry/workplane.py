"""The workplane frame: origin at corner 0, y toward corner 1, z the table normal.

Corner order is the reference's: 0 lower-left (origin, ArUco marker 100), 1 upper-left,
2 upper-right, 3 lower-right, as seen from the camera. The frame's z axis is the plane
normal oriented toward the camera side of the table ("up", out of the table), y follows the
board edge from corner 0 to corner 1 (projected into the plane) and x = y cross z, which
makes the frame right-handed with x pointing toward corner 3. Corners given in the mirrored
order (as seen from under the table) would put corner 3 at negative x: that is refused.

Two constructions are provided and must agree: the thesis's two quaternions (eq. 3.26-3.38)
and a rotation matrix built directly from the orthonormalised axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .plane import GeometryError, fit_plane
from .rotations import matrix_to_quat, quat_from_axis_angle, quat_multiply, quat_to_matrix

FloatArray = NDArray[np.float64]

_Z = np.array([0.0, 0.0, 1.0])
_Y = np.array([0.0, 1.0, 0.0])
_X = np.array([1.0, 0.0, 0.0])
# |z x n| below this: the normal is (anti)parallel to the camera axis, axis undefined.
_PARALLEL_SIN = 1e-12


@dataclass(frozen=True)
class WorkplaneFrame:
    """Workplane pose in camera coordinates.

    ``rotation`` columns are the workplane x, y, z axes expressed in camera coordinates, so
    ``p_camera = origin + rotation @ p_workplane``.
    """

    origin: FloatArray
    rotation: FloatArray

    def __post_init__(self) -> None:
        origin = np.array(self.origin, dtype=np.float64)
        rotation = np.array(self.rotation, dtype=np.float64)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise GeometryError(f"origin must be 3 finite numbers, got {self.origin!r}")
        if rotation.shape != (3, 3) or not np.all(np.isfinite(rotation)):
            raise GeometryError("rotation must be a finite 3x3 matrix")
        if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) or (
            np.linalg.det(rotation) <= 0.0
        ):
            raise GeometryError("rotation must be a proper rotation matrix (orthonormal, det +1)")
        origin.flags.writeable = False
        rotation.flags.writeable = False
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "rotation", rotation)

    @property
    def quaternion(self) -> FloatArray:
        """Orientation as a unit quaternion (x, y, z, w) with w >= 0 (ROS / tf2 order)."""
        return matrix_to_quat(self.rotation)

    @property
    def normal(self) -> FloatArray:
        """The workplane z axis (table normal, toward the camera) in camera coordinates."""
        result: FloatArray = self.rotation[:, 2].copy()
        return result


def _corners(corners: ArrayLike) -> FloatArray:
    c = np.asarray(corners, dtype=np.float64)
    if c.shape != (4, 3):
        raise GeometryError(f"corners must have shape (4, 3), got {c.shape}")
    if not np.all(np.isfinite(c)):
        raise GeometryError("corners contain NaN or inf")
    return c


def _unit(v: FloatArray, what: str) -> FloatArray:
    norm = float(np.linalg.norm(v))
    if not np.isfinite(norm) or norm <= 1e-12:
        raise GeometryError(f"{what} has no direction (length {norm:.3g})")
    result: FloatArray = v / norm
    return result


def _camera_side_normal(c: FloatArray, normal: ArrayLike | None) -> FloatArray:
    # z must point out of the table toward the camera (at the origin): n . (0 - centre) > 0.
    n = fit_plane(c).normal if normal is None else np.asarray(normal, dtype=np.float64)
    if n.shape != (3,):
        raise GeometryError(f"normal must have shape (3,), got {n.shape}")
    n = _unit(n, "plane normal")
    if float(n @ c.mean(axis=0)) > 0.0:
        n = -n
    return n


def _edge_direction(c: FloatArray, n: FloatArray) -> FloatArray:
    # Direction corner 0 -> corner 1, projected into the plane so that it is exactly
    # perpendicular to n even when the corners are not perfectly coplanar.
    d = c[1] - c[0]
    return _unit(d - (d @ n) * n, "corner 0 -> corner 1 edge (projected on the plane)")


def _check_handedness(frame: WorkplaneFrame, c: FloatArray) -> WorkplaneFrame:
    local = camera_to_workplane(frame, c[3])
    if local[0, 0] <= 0.0:
        raise GeometryError(
            "corner 3 lies at negative workplane x: corners must be ordered lower-left, "
            "upper-left, upper-right, lower-right as seen from the camera"
        )
    return frame


def first_quaternion(normal: ArrayLike) -> FloatArray:
    """q1: rotate the camera z axis onto ``normal`` (thesis eq. 3.26-3.29).

    Axis ``z x n``, angle ``arccos(z . n)`` (computed as ``atan2(|z x n|, z . n)``, the same
    angle without arccos's precision loss near 0 and pi). When ``n`` is parallel to z the
    axis is undefined: the identity is used for ``n = +z`` and a half turn about x for
    ``n = -z`` (a table facing the camera); q2 then fixes the in-plane heading anyway.
    """
    n = _unit(np.asarray(normal, dtype=np.float64), "normal")
    axis = np.cross(_Z, n)
    sin = float(np.linalg.norm(axis))
    cos = float(_Z @ n)
    if sin < _PARALLEL_SIN:
        if cos > 0.0:
            return np.array([0.0, 0.0, 0.0, 1.0])
        return quat_from_axis_angle(_X, np.pi)
    return quat_from_axis_angle(axis, float(np.arctan2(sin, cos)))


def frame_from_quaternions(corners: ArrayLike, normal: ArrayLike | None = None) -> WorkplaneFrame:
    """Workplane frame by the thesis's construction (eq. 3.26-3.38), orientation q2 * q1.

    q1 turns camera z onto the normal; q2 turns about the normal by the signed angle between
    q1's y axis and the corner 0 -> 1 direction d (sign from ``(y x d) . n``, eq. 3.35).
    ``q2 * q1`` is the Hamilton product (apply q1, then q2), i.e. ``R = R2 R1``. The normal
    (default: the plane fitted to the corners) is flipped toward the camera if needed.
    """
    c = _corners(corners)
    n = _camera_side_normal(c, normal)
    d = _edge_direction(c, n)
    q1 = first_quaternion(n)
    y1 = quat_to_matrix(q1) @ _Y
    sin2 = float(np.cross(y1, d) @ n)
    cos2 = float(y1 @ d)
    q2 = quat_from_axis_angle(n, float(np.arctan2(sin2, cos2)))
    q = quat_multiply(q2, q1)
    frame = WorkplaneFrame(origin=c[0].copy(), rotation=quat_to_matrix(q))
    return _check_handedness(frame, c)


def frame_from_axes(corners: ArrayLike, normal: ArrayLike | None = None) -> WorkplaneFrame:
    """Workplane frame from orthonormalised axes: z = n, y = d, x = y x z (columns of R)."""
    c = _corners(corners)
    z = _camera_side_normal(c, normal)
    y = _edge_direction(c, z)
    x = np.cross(y, z)
    frame = WorkplaneFrame(origin=c[0].copy(), rotation=np.column_stack([x, y, z]))
    return _check_handedness(frame, c)


def _as_points(points: ArrayLike) -> FloatArray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise GeometryError(f"points must have shape (3,) or (N, 3), got {np.shape(points)}")
    return arr


def camera_to_workplane(frame: WorkplaneFrame, points: ArrayLike) -> FloatArray:
    """Camera-frame points ((3,) or (N, 3)) in workplane coordinates, (N, 3)."""
    result: FloatArray = (_as_points(points) - frame.origin) @ frame.rotation
    return result


def workplane_to_camera(frame: WorkplaneFrame, points: ArrayLike) -> FloatArray:
    """Workplane points ((3,) or (N, 3)) in camera coordinates, (N, 3)."""
    result: FloatArray = _as_points(points) @ frame.rotation.T + frame.origin
    return result
