"""Where a person points: one message per hand per frame, valid or with the reason it is not."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from schemas.base import ROBOT_BASE_FRAME, Finite, Hand, Message, Model, Point3

#: The ray a deixis-mode point was cast along (`pointer.ray`); the reference always uses
#: shoulder_wrist.
RayModel = Literal[
    "shoulder_wrist",
    "elbow_wrist",
    "eye_index",
    "shoulder_index",
    "blend",
    "shoulder_fingertip",
    "eye_fingertip",
    "sight_fingertip",
]


class TableCovariance(Model):
    """A 2x2 covariance of a point on the table, in square metres, in the workplane frame
    (x, y on the table): `[[xx, xy], [xy, yy]]`. Positive semi-definite by construction."""

    frame: Literal["workplane"] = "workplane"
    xx: Finite = Field(ge=0.0)
    xy: Finite
    yy: Finite = Field(ge=0.0)

    @model_validator(mode="after")
    def _psd(self) -> TableCovariance:
        if self.xy * self.xy > self.xx * self.yy * (1.0 + 1e-9) + 1e-18:
            raise ValueError("covariance is not positive semi-definite (xy^2 > xx*yy)")
        return self


class PointedPoint(Message):
    """The pointed point on the table plane, in the camera frame and (when known) the workplane."""

    schema_name = "PointedPoint"
    #: 2: the optional `index_knuckle` and `eye` points of a layout that has them.
    #: 3: `elbow`, `ray`, and the point's uncertainty (`covariance`, `bias_sigma_m`).
    #: 4: `point_robot`, the point in the robot base frame once a robot frame is known.
    #: 5: `eyes` and `fingertip`, the points the `sight_fingertip` ray runs through.
    schema_version = 5

    camera_id: str = Field(min_length=1)
    hand: Hand
    valid: bool
    reason: str = Field(default="ok", description="why the point is not valid; 'ok' when it is")
    point: Point3 | None = Field(default=None, description="smoothed hit, camera frame")
    point_workplane: Point3 | None = Field(default=None, description="same point, workplane frame")
    point_robot: Point3 | None = Field(
        default=None,
        description="same point, robot_base frame; None while no robot frame is known "
        "(`deixis calibrate robot`)",
    )
    raw_point: Point3 | None = Field(default=None, description="unsmoothed hit of this frame")
    shoulder: Point3 | None = None
    elbow: Point3 | None = None
    wrist: Point3 | None = None
    index_knuckle: Point3 | None = Field(
        default=None,
        description="this hand's index landmark when the pose layout has one (BlazePose's "
        "`{hand}_index`: the index finger's first knuckle, not its tip)",
    )
    eye: Point3 | None = Field(
        default=None, description="eye on this hand's side, when the pose layout has it"
    )
    eyes: Point3 | None = Field(
        default=None,
        description="midpoint of both eyes, when the pose layout has them and `ray` runs "
        "through them (or pointer.measure_every_ray is set)",
    )
    fingertip: Point3 | None = Field(
        default=None,
        description="the pointing fingertip found in the depth image beyond the wrist "
        "(services/pointer/fingertip.py), when the layout has the elbow and wrist, the depth "
        "image shows a finger, and `ray` runs through it (or pointer.measure_every_ray is set)",
    )
    ray: RayModel = Field(
        default="shoulder_wrist", description="the ray `point` was cast along (pointer.ray)"
    )
    covariance: TableCovariance | None = Field(
        default=None,
        description="uncertainty of `point_workplane` (m^2, workplane frame): the spread of the "
        "smoothing window, keypoint and depth noise propagated through the ray, and the "
        "pointing model's error prior; None when there is no point or no estimate",
    )
    bias_sigma_m: Finite | None = Field(
        default=None,
        ge=0.0,
        description="the pointing model's systematic error prior (isotropic sigma, m) included "
        "in `covariance`: it does not average away over frames, the rest does",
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
        if self.point_robot is not None and self.point_robot.frame != ROBOT_BASE_FRAME:
            raise ValueError(
                f"point_robot must be in the {ROBOT_BASE_FRAME!r} frame, not "
                f"{self.point_robot.frame!r}"
            )
        return self


ConfirmationSource = Literal["grasp", "speech", "evaluation"]


class PointingConfirmation(Message):
    """A selection that turned out right: where the pointer said the hand pointed, beside where
    the selected object really is. The pointer learns its per-hand online correction from these
    pairs (`pointer.online_correction`)."""

    schema_name = "PointingConfirmation"

    camera_id: str = Field(min_length=1)
    hand: Hand
    gesture_point: Point3 = Field(
        description="the pointed window's mean the selection rested on, workplane frame, as "
        "the pointer published it (its corrections applied)"
    )
    target: Point3 = Field(description="the selected object's known position, workplane frame")
    source: ConfirmationSource = Field(
        description="what confirmed it: the robot's grasp, the operator's spoken yes, or an "
        "evaluation's ground truth"
    )
    track_id: int | None = Field(default=None, description="the operator's pose track, if known")
    task_id: str | None = Field(default=None, description="the task or goal it confirms")
    stamp: Finite

    @model_validator(mode="after")
    def _workplane(self) -> PointingConfirmation:
        for name in ("gesture_point", "target"):
            frame = getattr(self, name).frame
            if frame != "workplane":
                raise ValueError(f"{name} must be in the workplane frame, not {frame!r}")
        return self


class PointingReset(Message):
    """Forget the online correction learned so far (a new operator, a moved camera)."""

    schema_name = "PointingReset"

    camera_id: str = Field(min_length=1)
    hand: Hand | None = Field(default=None, description="one hand's correction; None: both")
    reason: str = Field(default="", description="why, for the pointer's log")
    stamp: Finite
