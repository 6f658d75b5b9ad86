"""Pure pointing geometry: projection, planes, rays, workspace polygon, workplane frame.

numpy only and no I/O, so every piece can be unit- and property-tested in isolation and
reused by any service. Units are metres and pixels; points are camera-frame unless a
function says otherwise. ``reference_*`` functions reproduce the reference system's
behaviour (defects included) for comparison runs; everything else is the corrected form.
"""

from .depth import (
    deproject_keypoint,
    deproject_keypoints,
    pixel_index,
    robust_depth,
    robust_depths,
)
from .intrinsics import DistortionModel, Intrinsics
from .plane import GeometryError, Plane, fit_plane, plane_from_three_points, reference_plane
from .polygon import contains, reference_box_contains
from .projection import deproject, project
from .ray import RayHits, RayStatus, intersect_ray_plane, reference_intersect
from .rigid import (
    RigidFit,
    RigidFitError,
    RigidTransform,
    check_spread,
    fit_checked,
    fit_rigid,
)
from .rotations import matrix_to_quat, quat_from_axis_angle, quat_multiply, quat_to_matrix, rotate
from .workplane import (
    WorkplaneFrame,
    camera_to_workplane,
    first_quaternion,
    frame_from_axes,
    frame_from_quaternions,
    workplane_to_camera,
)

__all__ = [
    "DistortionModel",
    "GeometryError",
    "Intrinsics",
    "Plane",
    "RayHits",
    "RayStatus",
    "RigidFit",
    "RigidFitError",
    "RigidTransform",
    "WorkplaneFrame",
    "camera_to_workplane",
    "check_spread",
    "contains",
    "deproject",
    "deproject_keypoint",
    "deproject_keypoints",
    "first_quaternion",
    "fit_checked",
    "fit_plane",
    "fit_rigid",
    "frame_from_axes",
    "frame_from_quaternions",
    "intersect_ray_plane",
    "matrix_to_quat",
    "pixel_index",
    "plane_from_three_points",
    "project",
    "quat_from_axis_angle",
    "quat_multiply",
    "quat_to_matrix",
    "reference_box_contains",
    "reference_intersect",
    "reference_plane",
    "robust_depth",
    "robust_depths",
    "rotate",
    "workplane_to_camera",
]
