"""Speech, object detections, spoken feedback and robot commands."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from schemas.base import ROBOT_BASE_FRAME, Finite, Message, Model, Point3

TaskName = Literal["pick", "place", "give"]


class Transcript(Message):
    """A speech recogniser's output; only final ones select anything."""

    schema_name = "Transcript"

    text: str
    is_final: bool = True
    confidence: Finite = Field(default=1.0, ge=0.0, le=1.0)
    language: str = "en"
    source: str = Field(default="", description="asr, sim, cli")
    stamp: Finite


class Detection(Model):
    """One detected object, its position on the table."""

    id: str = Field(min_length=1)
    class_name: str = Field(min_length=1)
    group: str | None = Field(default=None, description="e.g. small_bolt for several instances")
    position: Point3
    score: Finite = Field(default=1.0, ge=0.0, le=1.0)


class Detections(Message):
    """The objects an object detector (or the simulation) sees now."""

    schema_name = "Detections"

    source: str = ""
    stamp: Finite
    objects: list[Detection]


class RobotCommand(Message):
    """What the robot should do; the position is in the workplane frame, and in the robot base
    frame too once a robot frame is known (`deixis calibrate robot`)."""

    schema_name = "RobotCommand"
    #: 2: `position_robot` and `handover_robot`, the same points in the robot base frame.
    schema_version = 2

    task_id: str
    action: TaskName
    target_id: str
    target_name: str
    position: Point3
    strategy: str = ""
    handover: Point3 | None = Field(default=None, description="give: hand-over point, workplane")
    position_robot: Point3 | None = Field(
        default=None, description="`position` in the robot_base frame; None: no robot frame known"
    )
    handover_robot: Point3 | None = Field(
        default=None, description="`handover` in the robot_base frame, when both are known"
    )
    stamp: Finite

    @model_validator(mode="after")
    def _robot_frame(self) -> RobotCommand:
        for name in ("position_robot", "handover_robot"):
            p = getattr(self, name)
            if p is not None and p.frame != ROBOT_BASE_FRAME:
                raise ValueError(
                    f"{name} must be in the {ROBOT_BASE_FRAME!r} frame, not {p.frame!r}"
                )
        return self


class Say(Message):
    """Text for a speech synthesiser."""

    schema_name = "Say"

    text: str
    task_id: str | None = None
    stamp: Finite
