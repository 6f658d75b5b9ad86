"""Geometry of the simulated cell: frames, intrinsics, board, targets, objects, projection.

World frame = workplane frame: origin at marker 100's centre, x toward marker 103, y toward
marker 101, z up. Camera frame = optical frame: x right, y down, z forward. All in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from settings.sim import CameraConfig, SimConfig

F64 = NDArray[np.float64]
Coeffs = tuple[float, float, float, float, float]

#: The camera settings' fx/fy are for this size; other sizes scale them (see ``intrinsics_for``).
REFERENCE_SIZE = (640, 480)


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the sim's colour camera (depth is aligned to it), rs2-style fields."""

    width: int
    height: int
    fx: float
    fy: float
    ppx: float
    ppy: float
    model: str = "none"
    coeffs: Coeffs = (0.0, 0.0, 0.0, 0.0, 0.0)


def _unit(v: F64) -> F64:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise ValueError("cannot normalise a zero vector")
    return v / n


def camera_rotation(camera: CameraConfig) -> F64:
    """Rows are the camera axes (x right, y down, z forward) in world coordinates."""
    pos = np.asarray(camera.position, dtype=np.float64)
    z = _unit(np.asarray(camera.look_at, dtype=np.float64) - pos)
    up = _unit(np.asarray(camera.up, dtype=np.float64))
    x = np.cross(z, up)
    if float(np.linalg.norm(x)) < 1e-9:
        raise ValueError("camera up is parallel to the viewing direction")
    x = _unit(x)
    y = np.cross(z, x)
    return np.stack([x, y, z])


def world_to_camera(config: SimConfig) -> F64:
    """4x4 transform taking world (workplane) points to the camera optical frame."""
    r = camera_rotation(config.camera)
    t = -r @ np.asarray(config.camera.position, dtype=np.float64)
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = t
    return m


def camera_to_world(config: SimConfig) -> F64:
    """4x4 transform taking camera-frame points to the world (workplane) frame."""
    r = camera_rotation(config.camera)
    m = np.eye(4)
    m[:3, :3] = r.T
    m[:3, 3] = np.asarray(config.camera.position, dtype=np.float64)
    return m


def transform(matrix: F64, points: NDArray[np.floating]) -> F64:
    """Apply a 4x4 rigid transform to one (3,) point or an (N, 3) array of points."""
    p = np.asarray(points, dtype=np.float64)
    out: F64 = p @ matrix[:3, :3].T + matrix[:3, 3]
    return out


def intrinsics_for(config: SimConfig, width: int, height: int) -> CameraIntrinsics:
    """Intrinsics at an image size: fx/fy scale by min(W/640, H/480), principal point centred.

    Scaling by the smaller ratio keeps the whole 640x480 view (board and operator) inside any
    aspect ratio; the principal point is the geometric centre ((W-1)/2, (H-1)/2) in the
    convention that integer pixel coordinates are pixel centres (as librealsense and OpenCV).
    """
    if width <= 0 or height <= 0:
        raise ValueError(f"image size must be positive, got {width}x{height}")
    scale = min(width / REFERENCE_SIZE[0], height / REFERENCE_SIZE[1])
    cam = config.camera
    return CameraIntrinsics(
        width=width,
        height=height,
        fx=cam.fx * scale,
        fy=cam.fy * scale,
        ppx=(width - 1) / 2.0,
        ppy=(height - 1) / 2.0,
        model=cam.distortion_model,
        coeffs=cam.distortion_coeffs,
    )


def _distort(x: F64, y: F64, model: str, k: Coeffs) -> tuple[F64, F64]:
    """Normalised image coordinates through the librealsense forward distortion models."""
    if model == "none" or not any(k):
        return x, y
    r2 = x * x + y * y
    f = 1.0 + k[0] * r2 + k[1] * r2 * r2 + k[4] * r2 * r2 * r2
    if model == "brown_conrady":
        xd = x * f + 2 * k[2] * x * y + k[3] * (r2 + 2 * x * x)
        yd = y * f + 2 * k[3] * x * y + k[2] * (r2 + 2 * y * y)
        return xd, yd
    if model == "modified_brown_conrady":
        xf, yf = x * f, y * f
        xd = xf + 2 * k[2] * xf * yf + k[3] * (r2 + 2 * xf * xf)
        yd = yf + 2 * k[3] * xf * yf + k[2] * (r2 + 2 * yf * yf)
        return xd, yd
    raise ValueError(f"the sim does not model distortion {model!r}")


def project(intr: CameraIntrinsics, points_camera: NDArray[np.floating]) -> F64:
    """Camera-frame points (N, 3) or (3,) to pixels (N, 2) or (2,); z must be positive."""
    p = np.asarray(points_camera, dtype=np.float64)
    single = p.ndim == 1
    p = p.reshape(-1, 3)
    z = p[:, 2]
    if np.any(z <= 0):
        raise ValueError("cannot project points at or behind the camera")
    x, y = _distort(p[:, 0] / z, p[:, 1] / z, intr.model, intr.coeffs)
    uv = np.stack([x * intr.fx + intr.ppx, y * intr.fy + intr.ppy], axis=1)
    return uv[0] if single else uv


def pixel_rays(intr: CameraIntrinsics) -> NDArray[np.float32]:
    """Unit ray directions (H, W, 3) through every pixel centre, camera frame.

    Distortion is inverted by fixed-point iteration of the forward model, which converges for
    the mild lens distortion of RGB-D colour cameras.
    """
    u, v = np.meshgrid(
        np.arange(intr.width, dtype=np.float64), np.arange(intr.height, dtype=np.float64)
    )
    xd = (u - intr.ppx) / intr.fx
    yd = (v - intr.ppy) / intr.fy
    x, y = xd.copy(), yd.copy()
    if intr.model != "none" and any(intr.coeffs):
        for _ in range(30):
            fx_, fy_ = _distort(x, y, intr.model, intr.coeffs)
            x = x + (xd - fx_)
            y = y + (yd - fy_)
    rays = np.stack([x, y, np.ones_like(x)], axis=-1)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    return rays.astype(np.float32)


def board_corners_workplane(config: SimConfig) -> F64:
    """Marker centres 100, 101, 102, 103 (lower-left, upper-left, upper-right, lower-right)."""
    w, h = config.board.width_m, config.board.height_m
    return np.array([[0.0, 0.0, 0.0], [0.0, h, 0.0], [w, h, 0.0], [w, 0.0, 0.0]])


def board_corners_camera(config: SimConfig) -> F64:
    """The workspace corners (marker centres 100-103, reference order) in the camera frame."""
    return transform(world_to_camera(config), board_corners_workplane(config))


def marker_centres_workplane(config: SimConfig) -> dict[int, F64]:
    """Centre of each corner marker by ArUco id."""
    corners = board_corners_workplane(config)
    return {mid: corners[i] for i, mid in enumerate(config.board.marker_ids)}


def marker_corners_workplane(config: SimConfig, marker_id: int) -> F64:
    """A marker's 4 corners in ArUco order (its image's top-left, top-right, bottom-right,
    bottom-left). Markers are printed with their image top toward +y, so each marker's own
    frame (x right, y up, z out) is the workplane frame shifted to its centre."""
    c = marker_centres_workplane(config)[marker_id]
    s = config.board.marker_size_m / 2.0
    offsets = np.array([[-s, s, 0.0], [s, s, 0.0], [s, -s, 0.0], [-s, -s, 0.0]])
    out: F64 = c + offsets
    return out


def targets_workplane(config: SimConfig) -> dict[str, F64]:
    """The printed numbered targets (T1..T10) on the table plane, workplane frame."""
    return {
        name: np.array([x, y, 0.0], dtype=np.float64)
        for name, (x, y) in config.board.targets.items()
    }


def targets_camera(config: SimConfig) -> dict[str, F64]:
    """The printed targets in the camera frame."""
    m = world_to_camera(config)
    return {name: transform(m, p) for name, p in targets_workplane(config).items()}


def objects_workplane(config: SimConfig) -> dict[str, F64]:
    """Each object's footprint centre on the table (z = 0), the point one points at."""
    return {
        o.id: np.array([o.position[0], o.position[1], 0.0], dtype=np.float64)
        for o in config.objects
    }


def objects_camera(config: SimConfig) -> dict[str, F64]:
    """Object footprint centres in the camera frame."""
    m = world_to_camera(config)
    return {name: transform(m, p) for name, p in objects_workplane(config).items()}


def aim_point_workplane(config: SimConfig, name: str) -> F64:
    """Where a script step points: a board target by name, an object by id or a named place."""
    targets = targets_workplane(config)
    if name in targets:
        return targets[name]
    objects = objects_workplane(config)
    if name in objects:
        return objects[name]
    if name in config.places:
        x, y = config.places[name]
        return np.array([x, y, 0.0], dtype=np.float64)
    raise KeyError(f"unknown target {name!r}")


def plane_camera(config: SimConfig) -> tuple[F64, float]:
    """The table plane n . x + d = 0 in the camera frame, n a unit normal toward the camera."""
    r = camera_rotation(config.camera)
    n = r @ np.array([0.0, 0.0, 1.0])
    origin = transform(world_to_camera(config), np.zeros(3))
    d = -float(n @ origin)
    if d < 0:  # camera below the table: flip so the normal still faces the camera
        n, d = -n, -d
    return n, d


def ray_plane_hit(
    origin: F64, through: F64, normal: F64, d: float, eps: float = 1e-9
) -> F64 | None:
    """Where the ray origin -> through meets the plane, or None if parallel or behind."""
    u = through - origin
    denom = float(normal @ u)
    if abs(denom) < eps:
        return None
    t = -(float(normal @ origin) + d) / denom
    if t <= 0:
        return None
    out: F64 = origin + t * u
    return out
