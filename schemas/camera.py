"""Camera messages: intrinsics and RGB-D frames whose sizes are always in the message."""

from __future__ import annotations

from enum import StrEnum
from typing import Literal

from pydantic import Field, model_validator

from schemas.base import Blob, Finite, Message, Model


class DistortionModel(StrEnum):
    """The distortion models of librealsense (`rs.distortion`), lower-cased."""

    NONE = "none"
    MODIFIED_BROWN_CONRADY = "modified_brown_conrady"
    INVERSE_BROWN_CONRADY = "inverse_brown_conrady"
    FTHETA = "ftheta"
    BROWN_CONRADY = "brown_conrady"
    KANNALA_BRANDT4 = "kannala_brandt4"


ImageEncoding = Literal["rgb8", "bgr8", "mono8", "jpeg", "z16"]

_BYTES_PER_PIXEL = {"rgb8": 3, "bgr8": 3, "mono8": 1, "z16": 2}


class CameraInfo(Message):
    """Pinhole intrinsics of the colour stream (depth is aligned to it), distortion and depth scale."""

    schema_name = "CameraInfo"

    camera_id: str = Field(min_length=1)
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    fx: Finite = Field(gt=0)
    fy: Finite = Field(gt=0)
    ppx: Finite
    ppy: Finite
    model: DistortionModel = DistortionModel.NONE
    coeffs: tuple[Finite, Finite, Finite, Finite, Finite] = (0.0, 0.0, 0.0, 0.0, 0.0)
    depth_scale: Finite = Field(gt=0, description="metres per depth unit")
    fps: Finite = Field(gt=0)
    source: str = Field(default="", description="synthetic, realsense:<serial>, playback:<file>")
    stamp: Finite = 0.0


class Image(Model):
    """A raw or compressed image; raw data length must match width x height x bytes per pixel."""

    encoding: ImageEncoding
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    data: Blob

    @model_validator(mode="after")
    def _size_matches(self) -> Image:
        per_pixel = _BYTES_PER_PIXEL.get(self.encoding)
        if per_pixel is not None:
            expected = self.width * self.height * per_pixel
            if len(self.data) != expected:
                raise ValueError(
                    f"{self.encoding} image {self.width}x{self.height} needs {expected} bytes, "
                    f"got {len(self.data)}"
                )
        elif len(self.data) == 0:
            raise ValueError(f"empty {self.encoding} image")
        return self


class Frame(Message):
    """One capture: colour and the depth aligned to it, with the intrinsics they share."""

    schema_name = "Frame"

    camera_id: str = Field(min_length=1)
    seq: int = Field(ge=0, description="monotonic per camera")
    stamp: Finite = Field(description="capture time, Unix epoch seconds")
    info: CameraInfo
    color: Image
    depth: Image | None = None

    @model_validator(mode="after")
    def _consistent(self) -> Frame:
        if (self.color.width, self.color.height) != (self.info.width, self.info.height):
            raise ValueError(
                f"colour {self.color.width}x{self.color.height} does not match intrinsics "
                f"{self.info.width}x{self.info.height}"
            )
        if self.depth is not None:
            if self.depth.encoding != "z16":
                raise ValueError(f"depth must be z16, got {self.depth.encoding}")
            if (self.depth.width, self.depth.height) != (self.color.width, self.color.height):
                raise ValueError(
                    f"depth {self.depth.width}x{self.depth.height} does not match colour "
                    f"{self.color.width}x{self.color.height} (not aligned)"
                )
        if self.color.encoding == "z16":
            raise ValueError("colour cannot be z16")
        return self
