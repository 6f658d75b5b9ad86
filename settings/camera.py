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

    @field_validator("id")
    @classmethod
    def _id_is_chunk(cls, value: str) -> str:
        return chunk(value, "camera id")
