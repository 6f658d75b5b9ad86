"""The robot's side of the cell: where its base sits on the table, and where its tool tip is."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from schemas.base import (
    ROBOT_BASE_FRAME,
    Finite,
    Message,
    Point3,
    Quaternion,
    Vec3,
)

RobotFrameSource = Literal["typed", "csv", "tcp", "sim", "file"]


class RobotFrame(Message):
    """The robot base's pose in the workplane frame, as a TF transform says it (parent
    `workplane`, child `robot_base`): ``p_workplane = R(quaternion) p_robot_base + translation``,
    so a workplane point in the robot's frame is ``R^T (p_workplane - translation)``.

    Fitted by `deixis calibrate robot` from point pairs; `residuals_m` are each pair's distance
    from the fit, in the order of `labels`.
    """

    schema_name = "RobotFrame"

    parent: Literal["workplane"] = "workplane"
    child: Literal["robot_base"] = "robot_base"
    translation: Vec3 = Field(description="robot base origin in the workplane frame, m")
    quaternion: Quaternion = Field(description="robot base axes in the workplane, (x, y, z, w)")
    residuals_m: list[Finite] = Field(min_length=3, description="per pair, m")
    labels: list[str] = Field(default_factory=list, description="what each pair was touched on")
    rms_m: Finite = Field(ge=0.0)
    max_residual_m: Finite = Field(ge=0.0, description="the threshold the fit passed")
    source: RobotFrameSource = Field(description="where the pairs came from")
    stamp: Finite

    @model_validator(mode="after")
    def _sane(self) -> RobotFrame:
        norm = sum(v * v for v in self.quaternion) ** 0.5
        if abs(norm - 1.0) > 1e-6:
            raise ValueError(f"quaternion must be a unit quaternion, its norm is {norm:.6f}")
        if any(r < 0.0 for r in self.residuals_m):
            raise ValueError("residuals_m must be >= 0")
        if self.labels and len(self.labels) != len(self.residuals_m):
            raise ValueError("labels and residuals_m must have one entry per pair")
        return self


class TcpPose(Message):
    """The robot's tool centre point (the tool tip) in its base frame, as a robot driver reports
    it; `deixis calibrate robot --source tcp` records it while the tip touches board markers."""

    schema_name = "TcpPose"

    position: Point3 = Field(description="the tool tip, robot_base frame")
    quaternion: Quaternion | None = Field(default=None, description="tool orientation, if known")
    source: str = Field(default="", description="robot driver, sim")
    stamp: Finite

    @model_validator(mode="after")
    def _in_base(self) -> TcpPose:
        if self.position.frame != ROBOT_BASE_FRAME:
            raise ValueError(
                f"position must be in the {ROBOT_BASE_FRAME!r} frame, not {self.position.frame!r}"
            )
        return self
