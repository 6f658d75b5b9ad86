"""One frame's corner markers: detection, a solvePnP pose, and the aligned depth's correction.

A single small marker's IPPE_SQUARE pose is good in orientation but weak in range: at 640x480
and 2 m a marker spans ~25x16 px, and a tenth of a pixel on its corners moves the pose by
centimetres along the viewing ray (on the simulated cell 3-5 cm, and the far markers' IPPE
solution is the mirrored one about half the time). The aligned depth has no such weakness: a
plane fitted to the depth pixels under the marker (hundreds of them) pins its range to a
millimetre. So each marker gets

* ``pnp_*``: the IPPE_SQUARE pose (the solution that agrees with the depth plane, or the lower
  reprojection error when there is no depth), with the stream's intrinsics and distortion;
* ``position``: the ray through the marker's image centre (where its diagonals cross, which
  perspective preserves) met with the depth plane, and ``rotation`` from that plane's normal
  and the marker's edges met with it. Without enough depth both fall back to the PnP pose.

Corners are undistorted with the stream's own (librealsense) model, so solvePnP sees ideal
pixels with K and zero distortion: OpenCV's model matches only one of librealsense's five.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from services.geometry import GeometryError, Intrinsics, deproject, fit_plane

F64 = NDArray[np.float64]
Method = Literal["depth", "pnp"]

#: Depth points farther than this many robust sigmas from the first plane fit are dropped.
_PLANE_K = 3.0
_PLANE_FLOOR_M = 0.002


@dataclass(frozen=True)
class MarkerObservation:
    """One marker in one frame, camera frame (metres); rotation columns = marker x, y, z."""

    marker_id: int
    corners_px: F64
    position: F64
    rotation: F64
    method: Method
    pnp_position: F64
    pnp_rotation: F64
    reprojection_px: float
    depth_pixels: int
    size_m: float | None


class MarkerDetector:
    """ArUco detection with sub-pixel corners (the poses need every tenth of a pixel)."""

    def __init__(self, dictionary: str) -> None:
        try:
            code = getattr(cv2.aruco, dictionary)
        except AttributeError as exc:
            raise ValueError(f"unknown ArUco dictionary {dictionary!r}") from exc
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        # Bits are read from a warp of 8 px a cell (default 4): a far target marker has ~2 px
        # cells, and the coarser warp loses its isolated bits. The corners are unaffected.
        params.perspectiveRemovePixelPerCell = 8
        self._detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(code), params)

    def detect(self, rgb: NDArray[np.uint8]) -> dict[int, F64]:
        """Marker id -> its 4 image corners (ArUco order: top-left, top-right, bottom-right,
        bottom-left of the printed marker). A marker seen twice is ambiguous and left out."""
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY) if rgb.ndim == 3 else rgb
        corners, ids, _ = self._detector.detectMarkers(gray)
        if ids is None:
            return {}
        found: dict[int, F64] = {}
        seen: set[int] = set()
        for c, i in zip(corners, ids.ravel(), strict=True):
            mid = int(i)
            if mid in seen:
                found.pop(mid, None)
                continue
            seen.add(mid)
            found[mid] = np.asarray(c, dtype=np.float64).reshape(4, 2)
        return found


def marker_object_points(size_m: float) -> F64:
    """The marker's corners in its own frame (x right, y up, z out), the order IPPE_SQUARE needs."""
    s = size_m / 2.0
    return np.array([[-s, s, 0.0], [s, s, 0.0], [s, -s, 0.0], [-s, -s, 0.0]])


def _ideal_pixels(intr: Intrinsics, rays: F64) -> F64:
    return np.stack([rays[:, 0] * intr.fx + intr.ppx, rays[:, 1] * intr.fy + intr.ppy], axis=1)


def _pnp_solutions(intr: Intrinsics, rays: F64, size_m: float) -> list[tuple[F64, F64, float]]:
    """Both IPPE_SQUARE solutions as (rotation, translation, reprojection error px)."""
    obj = marker_object_points(size_m)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(
        obj,
        _ideal_pixels(intr, rays).reshape(-1, 1, 2),
        intr.camera_matrix,
        None,
        flags=cv2.SOLVEPNP_IPPE_SQUARE,
    )
    out = []
    for k in range(int(n)):
        rot, _ = cv2.Rodrigues(rvecs[k])
        err = float(np.asarray(errs).ravel()[k]) if errs is not None else float("nan")
        out.append(
            (np.asarray(rot, dtype=np.float64), np.asarray(tvecs[k], np.float64).ravel(), err)
        )
    return out


def _quad_depth_points(
    intr: Intrinsics, depth: NDArray[np.uint16], depth_scale: float, corners_px: F64
) -> F64:
    """Camera-frame points of the valid depth pixels inside the marker's image quad."""
    x0, y0 = np.floor(corners_px.min(axis=0)).astype(int)
    x1, y1 = np.ceil(corners_px.max(axis=0)).astype(int) + 1
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, depth.shape[1]), min(y1, depth.shape[0])
    if x1 <= x0 or y1 <= y0:
        return np.empty((0, 3))
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    quad = np.round(corners_px - [x0, y0]).astype(np.int32)
    cv2.fillConvexPoly(mask, quad, 1)
    patch = depth[y0:y1, x0:x1]
    vs, us = np.nonzero((mask > 0) & (patch > 0))
    if vs.size == 0:
        return np.empty((0, 3))
    z = patch[vs, us].astype(np.float64) * depth_scale
    pixels = np.stack([us + x0, vs + y0], axis=1).astype(np.float64)
    result: F64 = deproject(intr, pixels, z)
    return result


def robust_plane(points: F64) -> tuple[F64, float, int]:
    """(unit normal toward the camera, d, points kept): least squares, then again without the
    points beyond 3 robust sigmas (a fingertip or a depth hole's edge under the marker)."""
    plane = fit_plane(points)
    dist = np.abs(points @ plane.normal + plane.d)
    limit = max(_PLANE_K * 1.4826 * float(np.median(dist)), _PLANE_FLOOR_M)
    keep = dist <= limit
    if 3 <= int(keep.sum()) < len(points):
        plane = fit_plane(points[keep])
    return np.asarray(plane.normal, dtype=np.float64), plane.d, int(keep.sum())


def _diagonal_centre(rays: F64) -> F64:
    """Where the quad's diagonals cross, on the z = 1 image plane (the projected centre)."""
    h = np.hstack([rays[:, :2], np.ones((4, 1))])
    c = np.cross(np.cross(h[0], h[2]), np.cross(h[1], h[3]))
    if abs(c[2]) < 1e-12:
        raise GeometryError("marker diagonals are parallel")
    return np.array([c[0] / c[2], c[1] / c[2], 1.0])


def _meet(rays: F64, normal: F64, d: float) -> F64:
    denom = rays @ normal
    if np.any(np.abs(denom) < 1e-9):
        raise GeometryError("a marker ray runs parallel to the depth plane")
    result: F64 = (-d / denom)[:, None] * rays
    return result


def _rotation_from_corners(corners3: F64, normal: F64) -> F64:
    """Marker axes: z = plane normal (toward the camera), x along its top and bottom edges."""
    c0, c1, c2, c3 = corners3
    x = (c1 - c0) + (c2 - c3)
    x = x - (x @ normal) * normal
    x /= np.linalg.norm(x)
    y = np.cross(normal, x)
    return np.column_stack([x, y, normal])


def measure_marker(
    marker_id: int,
    corners_px: F64,
    intr: Intrinsics,
    size_m: float,
    depth: NDArray[np.uint16] | None,
    depth_scale: float,
    min_depth_pixels: int = 30,
) -> MarkerObservation | None:
    """The marker's pose in this frame, or None when no pose can be had (degenerate quad)."""
    rays = deproject(intr, corners_px, np.ones(4))
    try:
        solutions = _pnp_solutions(intr, rays, size_m)
    except cv2.error:
        return None
    if not solutions:
        return None
    points = (
        _quad_depth_points(intr, depth, depth_scale, corners_px)
        if depth is not None
        else np.empty((0, 3))
    )
    if len(points) >= min_depth_pixels:
        try:
            normal, d, kept = robust_plane(points)
            centre = _meet(_diagonal_centre(rays)[None, :], normal, d)[0]
            corners3 = _meet(rays, normal, d)
            rotation = _rotation_from_corners(corners3, normal)
        except GeometryError:
            kept = 0
        if kept >= min_depth_pixels:
            # Of IPPE's two solutions keep the one whose face agrees with the depth plane.
            rot, t, err = max(solutions, key=lambda s: float(s[0][:, 2] @ normal))
            edges = np.linalg.norm(corners3 - np.roll(corners3, -1, axis=0), axis=1)
            return MarkerObservation(
                marker_id,
                corners_px,
                centre,
                rotation,
                "depth",
                t,
                rot,
                err,
                kept,
                float(edges.mean()),
            )
    rot, t, err = min(solutions, key=lambda s: s[2])
    return MarkerObservation(marker_id, corners_px, t, rot, "pnp", t, rot, err, 0, None)


def observe(
    rgb: NDArray[np.uint8],
    depth: NDArray[np.uint16] | None,
    depth_scale: float,
    intr: Intrinsics,
    detector: MarkerDetector,
    marker_ids: tuple[int, ...],
    size_m: float,
    min_depth_pixels: int = 30,
) -> dict[int, MarkerObservation]:
    """Every wanted marker measurable in this frame, by id."""
    out: dict[int, MarkerObservation] = {}
    for mid, corners in detector.detect(rgb).items():
        if mid not in marker_ids:
            continue
        obs = measure_marker(mid, corners, intr, size_m, depth, depth_scale, min_depth_pixels)
        if obs is not None:
            out[mid] = obs
    return out
