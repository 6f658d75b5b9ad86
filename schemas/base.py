"""Shared building blocks of the wire contract: the message base class, points that name their frame."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializationInfo,
    SerializerFunctionWrapHandler,
    ValidatorFunctionWrapHandler,
    WrapSerializer,
    WrapValidator,
)
from pydantic.fields import FieldInfo

#: A float that must be finite: NaN and infinity never cross the wire.
Finite = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]
Quaternion = tuple[Finite, Finite, Finite, Finite]


def _blob_in(value: Any, handler: ValidatorFunctionWrapHandler) -> Any:
    """A memoryview stays one (a received frame's arrays are views into its payload)."""
    if not isinstance(value, memoryview):
        return handler(value)  # bytes as pydantic validates them (bytearray and str converted)
    if not value.c_contiguous:
        raise ValueError("a memoryview must be C-contiguous")
    if value.ndim != 1 or value.format != "B":
        value = value.cast("B")  # len() is then the size in bytes
    return value.toreadonly()


def _blob_out(value: Any, handler: SerializerFunctionWrapHandler, info: SerializationInfo) -> Any:
    """Python dumps keep the view (the encoder splices it); JSON dumps see its bytes."""
    if isinstance(value, memoryview):
        return value if info.mode == "python" else handler(value.tobytes())
    return handler(value)


def is_blob(field: FieldInfo) -> bool:
    """Whether a model field is a `Blob` (the codec splices and views those)."""
    return any(getattr(meta, "func", None) is _blob_in for meta in field.metadata)


if TYPE_CHECKING:
    Blob = bytes | memoryview
else:
    #: Binary data: bytes, or a read-only byte memoryview into a buffer it keeps alive.
    #: Validated as bytes otherwise, and `bytes` in the JSON Schema.
    Blob = Annotated[bytes, WrapValidator(_blob_in), WrapSerializer(_blob_out)]

#: A hand, as every message, key and setting names it.
Hand = Literal["left", "right"]
BOTH_HANDS: tuple[Hand, ...] = ("left", "right")

CAMERA_FRAME_PREFIX = "camera:"
WORKPLANE_FRAME = "workplane"
#: The robot's base frame, once `deixis calibrate robot` has fitted it (schemas.robot).
ROBOT_BASE_FRAME = "robot_base"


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
