"""Ground truth of the simulated cell, published next to every simulated frame."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from schemas.base import Finite, Message, Point3
from schemas.pose import Keypoint2D

GesturePhase = Literal["rest", "raising", "settling", "holding", "lowering"]


class SimTruth(Message):
    """What really happened in a simulated frame: joints, keypoints, the aimed target and the ray hit."""

    schema_name = "SimTruth"

    camera_id: str = Field(min_length=1)
    frame_seq: int = Field(ge=0)
    stamp: Finite
    joints: dict[str, Point3] = Field(description="3D joints, camera frame")
    keypoints: dict[str, Keypoint2D] = Field(description="COCO-17 keypoints projected, score 1")
    fingertips: dict[str, Keypoint2D] = Field(
        default_factory=dict,
        description="the rendered index fingertips (left_index, right_index, as BlazePose names "
        "them) projected, score 1",
    )
    visible: dict[str, bool] = Field(
        default_factory=dict, description="keypoint or fingertip not occluded"
    )
    hand: Literal["left", "right"] | None = Field(default=None, description="hand now pointing")
    phase: GesturePhase = "rest"
    gesture_index: int = Field(default=-1, description="index in the script, -1 between gestures")
    aimed_target: str | None = None
    aimed_point: Point3 | None = Field(default=None, description="target the operator aims at")
    ray_hit: Point3 | None = Field(
        default=None, description="true shoulder->wrist ray on the table"
    )
    aimed_point_workplane: Point3 | None = None
    bystanders: list[dict[str, Keypoint2D]] = Field(
        default_factory=list, description="keypoints of other people in view"
    )
