"""`[calibrate]`: the calibrators' knobs (ArUco markers, the click-the-corners page, the robot)."""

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


class RobotCalibrationSettings(Section):
    """`deixis calibrate robot`: what a fit must pass, and when a touching tool tip is still.

    5 mm: a tool tip set by hand on a printed marker centre repeats to 1-2 mm and the print to
    about 1 mm, so a good pair stays well inside it, while a wrong marker or a moved board is
    centimetres off; and 5 mm is small beside the pointing itself (4-5 cm). 5 cm off their best
    line: with 1 mm of noise the rotation about that line is then good to about 1 degree.
    """

    max_residual_m: float = Field(
        default=0.005, gt=0, description="refuse a fit that leaves any pair further off"
    )
    min_spread_m: float = Field(
        default=0.05, gt=0, description="RMS distance the points need from one spot or one line"
    )
    markers: list[str] = Field(
        default_factory=lambda: ["100", "101", "102", "103"],
        description="--source tcp|sim: what the tip touches in turn, corner marker ids or "
        "target names of workspace.board",
    )
    still_radius_m: float = Field(
        default=0.001, gt=0, description="the tip counts as still within this of its mean"
    )
    still_s: float = Field(default=1.0, gt=0, description="for this long; its mean is recorded")
    timeout_s: float = Field(default=120.0, gt=0, description="give up on a marker after this")


class CalibrateSettings(Section):
    aruco: ArucoCalibrationSettings = Field(default_factory=ArucoCalibrationSettings)
    web: WebCalibrationSettings = Field(default_factory=WebCalibrationSettings)
    robot: RobotCalibrationSettings = Field(default_factory=RobotCalibrationSettings)
