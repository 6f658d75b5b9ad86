"""`[robot]`: the robot's frame on the table, as `deixis calibrate robot` stores it."""

from __future__ import annotations

from pydantic import Field

from settings.base import Section


class RobotSettings(Section):
    """Where the robot base sits in the workplane: a robot-frame file from `deixis calibrate
    robot`, else the RobotFrame published on `deixis/{cell}/robot/frame`, else unknown (the
    robot-frame fields of pointed points and robot commands stay empty)."""

    file: str | None = Field(default=None, description="robot frame JSON from `deixis calibrate`")
    watch_s: float = Field(default=1.0, ge=0, description="file change poll period; 0 = never")
