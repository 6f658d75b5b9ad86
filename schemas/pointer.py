"""Where a person points: one message per hand per frame, valid or with the reason it is not."""

from __future__ import annotations

from pydantic import Field, model_validator

from schemas.base import Finite, Hand, Message, Point3


class PointedPoint(Message):
    """The pointed point on the table plane, in the camera frame and (when known) the workplane."""

    schema_name = "PointedPoint"
    #: 2: the optional `index_knuckle` and `eye` points of a layout that has them.
    schema_version = 2

    camera_id: str = Field(min_length=1)
    hand: Hand
    valid: bool
    reason: str = Field(default="ok", description="why the point is not valid; 'ok' when it is")
    point: Point3 | None = Field(default=None, description="smoothed hit, camera frame")
    point_workplane: Point3 | None = Field(default=None, description="same point, workplane frame")
    raw_point: Point3 | None = Field(default=None, description="unsmoothed hit of this frame")
    shoulder: Point3 | None = None
    wrist: Point3 | None = None
    index_knuckle: Point3 | None = Field(
        default=None,
        description="this hand's index landmark when the pose layout has one (BlazePose's "
        "`{hand}_index`: the index finger's first knuckle, not its tip)",
    )
    eye: Point3 | None = Field(
        default=None, description="eye on this hand's side, when the pose layout has it"
    )
    track_id: int | None = None
    frame_seq: int = Field(ge=0)
    frame_stamp: Finite
    stamp: Finite
    filter: str = Field(default="moving_average", description="smoothing applied to `point`")
    mode: str = Field(default="deixis", description="algorithm: deixis or reference")

    @model_validator(mode="after")
    def _valid_has_point(self) -> PointedPoint:
        if self.valid and self.point is None:
            raise ValueError("a valid PointedPoint needs a point")
        return self
