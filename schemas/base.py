"""Shared building blocks of the wire contract: the message base class, points that name their frame."""

from __future__ import annotations

import time
from typing import Annotated, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field

#: A float that must be finite: NaN and infinity never cross the wire.
Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]
Quaternion = tuple[Finite, Finite, Finite, Finite]

#: A hand, as every message, key and setting names it.
Hand = Literal["left", "right"]
BOTH_HANDS: tuple[Hand, ...] = ("left", "right")

CAMERA_FRAME_PREFIX = "camera:"
WORKPLANE_FRAME = "workplane"


def now() -> float:
    """Unix epoch seconds on this host, the stamp every message carries."""
    return time.time()


def camera_frame(camera_id: str) -> str:
    """The frame name of a camera's optical frame (x right, y down, z forward)."""
    return f"{CAMERA_FRAME_PREFIX}{camera_id}"


class Model(BaseModel):
    """Strict by default: unknown fields are an error, floats must be finite."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=False)


class Message(Model):
    """A top-level message: it has a schema name and version, carried in the Zenoh encoding."""

    schema_name: ClassVar[str]
    schema_version: ClassVar[int] = 1

    @classmethod
    def schema_id(cls) -> str:
        """`deixis.Name/version`, the schema part of the Zenoh encoding."""
        return f"deixis.{cls.schema_name}/{cls.schema_version}"


class Point3(Model):
    """A 3D point in metres, in the named frame (`camera:{cam}` or `workplane`)."""

    frame: str = Field(min_length=1)
    x: Finite
    y: Finite
    z: Finite

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.x, self.y, self.z)

    @classmethod
    def of(cls, frame: str, xyz: object) -> Point3:
        """Build from any 3-sequence (numpy arrays included)."""
        x, y, z = (float(v) for v in xyz)  # type: ignore[attr-defined]
        return cls(frame=frame, x=x, y=y, z=z)
