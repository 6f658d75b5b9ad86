"""The whole cell file: one section per service and concern, each from its own module."""

from __future__ import annotations

from pydantic import Field, field_validator

from schemas.keys import chunk
from settings.base import Section
from settings.calibrate import CalibrateSettings
from settings.camera import CameraSettings
from settings.health import HealthSettings
from settings.log import LogSettings
from settings.orchestrator import OrchestratorSettings
from settings.pointer import PointerSettings
from settings.pose import PoseSettings
from settings.robot import RobotSettings
from settings.ros2 import Ros2Settings
from settings.sim import SimConfig
from settings.snap import SnapSettings
from settings.view import ViewSettings
from settings.workspace import WorkspaceSettings
from settings.zenoh import ZenohSettings


class Settings(Section):
    """Everything a cell file can say."""

    cell: str = "demo"
    services: list[str] = Field(default_factory=lambda: ["camera", "pose", "pointer"])
    zenoh: ZenohSettings = Field(default_factory=ZenohSettings)
    log: LogSettings = Field(default_factory=LogSettings)
    health: HealthSettings = Field(default_factory=HealthSettings)
    camera: CameraSettings = Field(default_factory=CameraSettings)
    pose: PoseSettings = Field(default_factory=PoseSettings)
    pointer: PointerSettings = Field(default_factory=PointerSettings)
    workspace: WorkspaceSettings = Field(default_factory=WorkspaceSettings)
    robot: RobotSettings = Field(default_factory=RobotSettings)
    calibrate: CalibrateSettings = Field(default_factory=CalibrateSettings)
    sim: SimConfig = Field(default_factory=SimConfig)
    snap: SnapSettings = Field(default_factory=SnapSettings)
    orchestrator: OrchestratorSettings = Field(default_factory=OrchestratorSettings)
    ros2: Ros2Settings = Field(default_factory=Ros2Settings)
    view: ViewSettings = Field(default_factory=ViewSettings)
    status_interval_s: float = Field(default=1.0, gt=0)

    @property
    def pointer_publishes_ros2(self) -> bool:
        """Whether the pointer puts its points on the ROS 2 topics itself (and the ros2 node
        does not): the cell runs the ros2 service and `ros2.points_from` is "pointer". Every
        service reads the same cell file, so the two always agree on who does."""
        return self.ros2.points_from == "pointer" and "ros2" in self.services

    @field_validator("cell")
    @classmethod
    def _cell_is_chunk(cls, value: str) -> str:
        return chunk(value, "cell name")
