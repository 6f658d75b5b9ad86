"""`[camera]`: which source the camera service reads and at what size and rate."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from schemas.keys import chunk
from settings.base import Section


class RealSenseSettings(Section):
    serial: str | None = None
    reconnect_initial_s: float = Field(default=0.5, gt=0)
    reconnect_max_s: float = Field(default=8.0, gt=0)


class PlaybackSettings(Section):
    path: str = ""
    realtime: bool = True
    loop: bool = False


class CameraFaults(Section):
    """Faults the camera injects into its own source, to test what the pipeline does with a
    camera that stalls, loses frames, sends a bad depth frame or goes away (all off by default).
    Times are seconds since the source opened; capture numbers count from 1."""

    stall_s: float = Field(default=0.0, ge=0, description="how long each stall lasts")
    every_s: float = Field(default=0.0, ge=0, description="a stall every this long; 0: none")
    drop_every: int = Field(default=0, ge=0, description="lose every Nth capture; 0: none")
    wrong_depth_size_at: list[int] = Field(
        default_factory=list, description="captures whose depth comes at half the size"
    )
    disconnect_at: list[float] = Field(
        default_factory=list, description="times the camera goes away (reads fail, opens fail)"
    )
    disconnect_s: float = Field(default=2.0, ge=0, description="how long each disconnect lasts")

    @property
    def enabled(self) -> bool:
        stalls = self.stall_s > 0 and self.every_s > 0
        return stalls or self.drop_every > 0 or bool(self.wrong_depth_size_at or self.disconnect_at)


class McapSourceSettings(Section):
    """`camera.source = "mcap"`: the frames of a `deixis record` recording."""

    path: str = ""
    realtime: bool = True
    loop: bool = False


class CameraSettings(Section):
    id: str = "cam0"
    source: Literal["synthetic", "realsense", "playback", "mcap"] = "synthetic"
    width: int = Field(default=640, gt=0, le=4096)
    height: int = Field(default=480, gt=0, le=4096)
    fps: float = Field(default=30.0, gt=0, le=240)
    max_frames: int = Field(default=0, ge=0, description="stop after this many frames; 0 = never")
    realsense: RealSenseSettings = Field(default_factory=RealSenseSettings)
    playback: PlaybackSettings = Field(default_factory=PlaybackSettings)
    mcap: McapSourceSettings = Field(default_factory=McapSourceSettings)
    faults: CameraFaults = Field(default_factory=CameraFaults)
    reconnect_initial_s: float = Field(
        default=0.25, gt=0, description="first wait before reopening a source that went away"
    )
    reconnect_max_s: float = Field(default=4.0, gt=0, description="longest wait between reopens")

    @field_validator("id")
    @classmethod
    def _id_is_chunk(cls, value: str) -> str:
        return chunk(value, "camera id")
