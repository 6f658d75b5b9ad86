"""`[calibrate]`: the workspace calibrators' knobs (ArUco markers, the click-the-corners page)."""

from __future__ import annotations

from pydantic import Field

from settings.base import Section


class ArucoCalibrationSettings(Section):
    """`deixis calibrate aruco`: how many poses per marker and how long to wait for them."""

    samples: int = Field(default=20, ge=1, le=1000, description="poses averaged per marker")
    timeout_s: float = Field(default=30.0, gt=0, description="give up on a marker after this")
    outlier_k: float = Field(default=3.0, gt=0, description="reject beyond k robust sigmas")
    min_depth_pixels: int = Field(default=30, ge=3, description="valid depth pixels per marker")


class WebCalibrationSettings(Section):
    """`deixis calibrate web`: where the click-the-corners page is served."""

    host: str = "127.0.0.1"
    port: int = Field(default=8090, ge=0, le=65535, description="0 = any free port")
    depth_window: int = Field(default=9, ge=1, le=31, description="odd median window per click")


class CalibrateSettings(Section):
    aruco: ArucoCalibrationSettings = Field(default_factory=ArucoCalibrationSettings)
    web: WebCalibrationSettings = Field(default_factory=WebCalibrationSettings)
