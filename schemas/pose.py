"""2D pose messages: every person with named keypoints, paired to the frame they came from."""

from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field, model_validator

from schemas.base import Finite, Message, Model

COCO17: tuple[str, ...] = (
    "nose",
    "left_eye",
    "right_eye",
    "left_ear",
    "right_ear",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
)

#: MediaPipe BlazePose's 33 landmarks, in the model's order. Joints COCO-17 also has keep its
#: names, so code that asks for `right_wrist` or `left_eye` works with either layout; the rest
#: are MediaPipe's own names. The hand points are knuckles, not tips (MediaPipe's topology:
#: pinky and index "#1 knuckle", thumb "#2 knuckle").
BLAZEPOSE33: tuple[str, ...] = (
    "nose",
    "left_eye_inner",
    "left_eye",
    "left_eye_outer",
    "right_eye_inner",
    "right_eye",
    "right_eye_outer",
    "left_ear",
    "right_ear",
    "mouth_left",
    "mouth_right",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_pinky",
    "right_pinky",
    "left_index",
    "right_index",
    "left_thumb",
    "right_thumb",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "left_heel",
    "right_heel",
    "left_foot_index",
    "right_foot_index",
)

Layout = Literal["coco17", "blazepose33"]

#: Named keypoint layouts; a backend declares which one it produces.
LAYOUTS: dict[str, tuple[str, ...]] = {"coco17": COCO17, "blazepose33": BLAZEPOSE33}


class Keypoint2D(Model):
    """A keypoint in image pixels (u right, v down) with the detector's confidence."""

    u: Finite
    v: Finite
    score: Finite = Field(ge=0.0, le=1.0)


class BBox(Model):
    """Axis-aligned box in image pixels."""

    x0: Finite
    y0: Finite
    x1: Finite
    y1: Finite

    @model_validator(mode="after")
    def _ordered(self) -> BBox:
        if self.x1 < self.x0 or self.y1 < self.y0:
            raise ValueError("bbox corners out of order")
        return self


class Person2D(Model):
    """One detected person. Missing keypoints are absent from the map, never (-1, -1)."""

    score: Finite = Field(ge=0.0, le=1.0)
    bbox: BBox
    keypoints: dict[str, Keypoint2D]
    track_id: int | None = None


class People2D(Message):
    """All persons found in one frame, identified by camera id and frame seq. Every keypoint
    name must belong to `layout`; the schema lists each layout's names (`x-deixis-layouts`) so
    another language can check that too."""

    model_config = ConfigDict(
        json_schema_extra={"x-deixis-layouts": {k: list(v) for k, v in LAYOUTS.items()}}
    )
    schema_name = "People2D"
    #: 2: `layout` (blazepose33 beside coco17). A strict version-1 reader would refuse the field.
    schema_version = 2

    camera_id: str = Field(min_length=1)
    frame_seq: int = Field(ge=0)
    frame_stamp: Finite
    stamp: Finite
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    layout: Layout = Field(default="coco17", description="keypoint names: x-deixis-layouts")
    backend: str
    inference_ms: Finite = Field(ge=0.0)
    people: list[Person2D]

    @model_validator(mode="after")
    def _names_in_layout(self) -> People2D:
        names = set(LAYOUTS[self.layout])
        for person in self.people:
            unknown = set(person.keypoints) - names
            if unknown:
                raise ValueError(f"keypoints not in layout {self.layout}: {sorted(unknown)}")
        return self
