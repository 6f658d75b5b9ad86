"""Pixel <-> camera-point mappings that reproduce librealsense's ``rsutil.h`` exactly.

The formulas, iteration counts and per-model quirks follow ``rs2_project_point_to_pixel``
and ``rs2_deproject_pixel_to_point`` (librealsense 2.5x, checked against pyrealsense2
2.59), evaluated in float64 instead of float32, so results agree with librealsense to
float32 rounding (~1e-7 relative). What librealsense does per model:

================================  ===========================  ============================
model                             project (point -> pixel)     deproject (pixel -> point)
================================  ===========================  ============================
none                              pinhole                      pinhole
modified_brown_conrady            forward distortion, with     NO undistortion: pinhole
                                  tangential terms evaluated   pass-through (the C code's
                                  on the radially distorted    ``assert`` is compiled out in
                                  x, y                         release builds)
inverse_brown_conrady             the same forward formula as  10 fixed-point iterations
                                  modified (despite the name,  inverting that formula
                                  projection distorts)         (tangential on the radially
                                                               scaled estimate)
brown_conrady                     forward distortion, OpenCV   10 fixed-point iterations,
                                  form (tangential on the      OpenCV ``undistortPoints``
                                  undistorted x, y)            form
ftheta                            forward f-theta              closed form, but NOT the
                                                               inverse of the forward map
                                                               (divides by atan(2 tan(w/2))
                                                               where 2 tan(w/2) inverts it)
kannala_brandt4                   forward, theta = atan(r)     up to 4 Newton steps on theta
                                                               (stops when |f| < FLT_EPSILON)
================================  ===========================  ============================

Points with ``z == 0`` project to inf/NaN, as in librealsense; callers must screen them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .intrinsics import DistortionModel, Intrinsics

FloatArray = NDArray[np.float64]

# librealsense clamps radii with the float32 epsilon; keep the same constant.
FLT_EPSILON = float(np.finfo(np.float32).eps)
_BC_ITERATIONS = 10
_KB4_ITERATIONS = 4


def _as_rows(values: ArrayLike, width: int, name: str) -> FloatArray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{name} must have shape ({width},) or (N, {width}), got {arr.shape}")
    return arr


def project(intr: Intrinsics, points: ArrayLike) -> FloatArray:
    """Project camera-frame points (metres, (3,) or (N, 3)) to pixels, shape (N, 2)."""
    pts = _as_rows(points, 3, "points")
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        x = pts[:, 0] / pts[:, 2]
        y = pts[:, 1] / pts[:, 2]
        k = intr.coeffs
        model = intr.model
        if model in (
            DistortionModel.MODIFIED_BROWN_CONRADY,
            DistortionModel.INVERSE_BROWN_CONRADY,
        ):
            r2 = x * x + y * y
            f = 1 + k[0] * r2 + k[1] * r2 * r2 + k[4] * r2 * r2 * r2
            x = x * f
            y = y * f
            dx = x + 2 * k[2] * x * y + k[3] * (r2 + 2 * x * x)
            dy = y + 2 * k[3] * x * y + k[2] * (r2 + 2 * y * y)
            x, y = dx, dy
        elif model is DistortionModel.BROWN_CONRADY:
            r2 = x * x + y * y
            f = 1 + k[0] * r2 + k[1] * r2 * r2 + k[4] * r2 * r2 * r2
            dx = x * f + 2 * k[2] * x * y + k[3] * (r2 + 2 * x * x)
            dy = y * f + 2 * k[3] * x * y + k[2] * (r2 + 2 * y * y)
            x, y = dx, dy
        elif model is DistortionModel.FTHETA:
            r = np.maximum(np.sqrt(x * x + y * y), FLT_EPSILON)
            rd = 1.0 / k[0] * np.arctan(2 * r * np.tan(k[0] / 2.0))
            x = x * rd / r
            y = y * rd / r
        elif model is DistortionModel.KANNALA_BRANDT4:
            r = np.maximum(np.sqrt(x * x + y * y), FLT_EPSILON)
            theta = np.arctan(r)
            t2 = theta * theta
            series = 1 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])))
            rd = theta * series
            x = x * rd / r
            y = y * rd / r
    out = np.empty((pts.shape[0], 2), dtype=np.float64)
    out[:, 0] = x * intr.fx + intr.ppx
    out[:, 1] = y * intr.fy + intr.ppy
    return out


def deproject(intr: Intrinsics, pixels: ArrayLike, depth_m: ArrayLike) -> FloatArray:
    """Lift pixels ((2,) or (N, 2)) at depths (metres, scalar or (N,)) to points, (N, 3).

    ``depth_m`` is the z coordinate (RealSense depth is along the optical axis), not the
    range along the ray.
    """
    px = _as_rows(pixels, 2, "pixels")
    depth = np.asarray(depth_m, dtype=np.float64)
    if depth.ndim > 1 or (depth.ndim == 1 and depth.shape[0] != px.shape[0]):
        raise ValueError(f"depth_m must be a scalar or shape ({px.shape[0]},), got {depth.shape}")
    depth = np.broadcast_to(depth, (px.shape[0],))
    x = (px[:, 0] - intr.ppx) / intr.fx
    y = (px[:, 1] - intr.ppy) / intr.fy
    k = intr.coeffs
    model = intr.model
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if model is DistortionModel.INVERSE_BROWN_CONRADY:
            x0, y0 = x, y
            for _ in range(_BC_ITERATIONS):
                r2 = x * x + y * y
                icdist = 1.0 / (1 + ((k[4] * r2 + k[1]) * r2 + k[0]) * r2)
                xq = x / icdist
                yq = y / icdist
                delta_x = 2 * k[2] * xq * yq + k[3] * (r2 + 2 * xq * xq)
                delta_y = 2 * k[3] * xq * yq + k[2] * (r2 + 2 * yq * yq)
                x = (x0 - delta_x) * icdist
                y = (y0 - delta_y) * icdist
        elif model is DistortionModel.BROWN_CONRADY:
            x0, y0 = x, y
            for _ in range(_BC_ITERATIONS):
                r2 = x * x + y * y
                icdist = 1.0 / (1 + ((k[4] * r2 + k[1]) * r2 + k[0]) * r2)
                delta_x = 2 * k[2] * x * y + k[3] * (r2 + 2 * x * x)
                delta_y = 2 * k[3] * x * y + k[2] * (r2 + 2 * y * y)
                x = (x0 - delta_x) * icdist
                y = (y0 - delta_y) * icdist
        elif model is DistortionModel.KANNALA_BRANDT4:
            rd = np.maximum(np.sqrt(x * x + y * y), FLT_EPSILON)
            theta = rd.copy()
            theta2 = rd * rd
            active = np.ones_like(rd, dtype=bool)
            for _ in range(_KB4_ITERATIONS):
                f = (
                    theta
                    * (1 + theta2 * (k[0] + theta2 * (k[1] + theta2 * (k[2] + theta2 * k[3]))))
                    - rd
                )
                # librealsense breaks out of its per-pixel loop once converged.
                active &= ~(np.abs(f) < FLT_EPSILON)
                if not active.any():
                    break
                df = 1 + theta2 * (
                    3 * k[0] + theta2 * (5 * k[1] + theta2 * (7 * k[2] + 9 * theta2 * k[3]))
                )
                theta = np.where(active, theta - f / df, theta)
                theta2 = theta * theta
            r = np.tan(theta)
            x = x * r / rd
            y = y * r / rd
        elif model is DistortionModel.FTHETA:
            rd = np.maximum(np.sqrt(x * x + y * y), FLT_EPSILON)
            r = np.tan(k[0] * rd) / np.arctan(2 * np.tan(k[0] / 2.0))
            x = x * r / rd
            y = y * r / rd
        # NONE and MODIFIED_BROWN_CONRADY: pinhole pass-through, like librealsense.
    out = np.empty((px.shape[0], 3), dtype=np.float64)
    out[:, 0] = depth * x
    out[:, 1] = depth * y
    out[:, 2] = depth
    return out
