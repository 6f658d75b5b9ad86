"""Pinhole camera intrinsics with librealsense distortion models.

Mirrors ``rs2_intrinsics`` so that a frame's calibration can travel as plain data and be
used without importing pyrealsense2.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from schemas.camera import CameraInfo

Coeffs = tuple[float, float, float, float, float]


class DistortionModel(enum.StrEnum):
    """librealsense distortion models; values are the lower-cased ``rs.distortion`` names."""

    NONE = "none"
    MODIFIED_BROWN_CONRADY = "modified_brown_conrady"
    INVERSE_BROWN_CONRADY = "inverse_brown_conrady"
    FTHETA = "ftheta"
    BROWN_CONRADY = "brown_conrady"
    KANNALA_BRANDT4 = "kannala_brandt4"

    @classmethod
    def from_rs_name(cls, name: str) -> DistortionModel:
        """Map a librealsense or ROS ``CameraInfo.distortion_model`` name to a model.

        Accepts ``rs.distortion`` names (``"distortion.brown_conrady"``, ``"Brown Conrady"``),
        and the ROS names the RealSense driver publishes: ``"plumb_bob"`` is the
        modified Brown-Conrady model (as the reference code mapped it) and ``"equidistant"``
        is Kannala-Brandt 4. ``""`` means no distortion. Anything else (e.g. ROS
        ``"rational_polynomial"``, 8 coefficients) raises ``ValueError`` rather than being
        silently treated as undistorted, which is what the reference did.
        """
        key = name.strip().lower()
        if key.startswith("distortion."):
            key = key[len("distortion.") :]
        key = key.replace(" ", "_").replace("-", "_")
        if key in _ALIASES:
            return _ALIASES[key]
        for model in cls:
            if model.value == key:
                return model
        raise ValueError(f"unknown distortion model name {name!r}")


_ALIASES: dict[str, DistortionModel] = {
    "": DistortionModel.NONE,
    "plumb_bob": DistortionModel.MODIFIED_BROWN_CONRADY,
    "equidistant": DistortionModel.KANNALA_BRANDT4,
    "kannala_brandt": DistortionModel.KANNALA_BRANDT4,
    "f_theta": DistortionModel.FTHETA,
}


@dataclass(frozen=True)
class Intrinsics:
    """Stream intrinsics in pixels, same fields and meaning as ``rs2_intrinsics``.

    ``coeffs`` are always five numbers: Brown-Conrady variants use (k1, k2, p1, p2, k3),
    Kannala-Brandt 4 uses (k1, k2, k3, k4, unused), F-theta uses (w, ...).
    """

    width: int
    height: int
    fx: float
    fy: float
    ppx: float
    ppy: float
    model: DistortionModel = DistortionModel.NONE
    coeffs: Coeffs = (0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        # Validate once here so that projection code never has to.
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")
        for name in ("fx", "fy"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive finite number, got {value}")
        for name in ("ppx", "ppy"):
            if not math.isfinite(float(getattr(self, name))):
                raise ValueError(f"{name} must be finite")
        coeffs = tuple(float(c) for c in self.coeffs)
        if len(coeffs) != 5 or not all(math.isfinite(c) for c in coeffs):
            raise ValueError(f"coeffs must be 5 finite numbers, got {self.coeffs!r}")
        object.__setattr__(self, "model", DistortionModel(self.model))
        object.__setattr__(self, "coeffs", coeffs)

    @classmethod
    def from_camera_info(
        cls,
        width: int,
        height: int,
        k: Sequence[float],
        distortion_model: str,
        d: Sequence[float],
    ) -> Intrinsics:
        """Build from ROS-style ``CameraInfo`` fields (row-major 3x3 ``K``, ``D``).

        ``D`` shorter than five entries (``equidistant`` has four) is zero-padded; longer
        ones must only carry zeros past the fifth entry.
        """
        if len(k) != 9:
            raise ValueError(f"K must have 9 entries, got {len(k)}")
        coeffs = [float(c) for c in d]
        if any(c != 0.0 for c in coeffs[5:]):
            raise ValueError(f"at most 5 distortion coefficients are supported, got {len(d)}")
        coeffs = (coeffs + [0.0] * 5)[:5]
        return cls(
            width=int(width),
            height=int(height),
            fx=float(k[0]),
            fy=float(k[4]),
            ppx=float(k[2]),
            ppy=float(k[5]),
            model=DistortionModel.from_rs_name(distortion_model),
            coeffs=(coeffs[0], coeffs[1], coeffs[2], coeffs[3], coeffs[4]),
        )

    @property
    def camera_matrix(self) -> NDArray[np.float64]:
        """The 3x3 matrix K (no skew), for code that wants the compact form."""
        return np.array(
            [[self.fx, 0.0, self.ppx], [0.0, self.fy, self.ppy], [0.0, 0.0, 1.0]],
            dtype=np.float64,
        )


def intrinsics_of(info: CameraInfo) -> Intrinsics:
    """The geometry's intrinsics from a CameraInfo (or a Frame's) message."""
    return Intrinsics(
        width=info.width,
        height=info.height,
        fx=info.fx,
        fy=info.fy,
        ppx=info.ppx,
        ppy=info.ppy,
        model=info.model.value,  # type: ignore[arg-type]
        coeffs=info.coeffs,
    )
