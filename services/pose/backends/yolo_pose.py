"""A user-supplied Ultralytics YOLOv8 / YOLO11 pose ONNX export (`yolo export format=onnx`).

The weights are AGPL-3.0, so deixis never ships them: `pose.model` must point at the user's file.
Output [1, 56, N]: per candidate cx, cy, w, h, person confidence, then 17 x (x, y, confidence), all
in letterboxed input pixels; candidates overlap, so NMS picks one per person.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator

from schemas.pose import COCO17, Keypoint2D, Person2D
from schemas.sim import SimTruth
from services.pose.backends.base import BackendError, PoseBackend
from services.pose.backends.onnx_session import (
    OnnxModel,
    TensorSpec,
    check_output_shape,
    open_model,
)
from services.pose.boxes import cxcywh_to_xyxy, image_bbox, nms
from services.pose.letterbox import Letterbox
from settings.base import Section, multiple_of_32
from settings.pose import PoseSettings

WHAT = "YOLO-pose"
FLOATS = ("tensor(float)", "tensor(float16)")
INPUT = TensorSpec(FLOATS, 4, {0: 1, 1: 3})
OUTPUT = TensorSpec(FLOATS, 3, {0: 1, 1: 56})
FILL = 114  # Ultralytics' letterbox grey


def decode_output(
    out: NDArray[np.floating],
    box: Letterbox,
    min_person_score: float,
    min_keypoint_score: float,
    nms_iou: float,
    max_people: int,
) -> list[Person2D]:
    """[56, N] (or [1, 56, N]) candidates -> persons in original pixels after NMS, best first."""
    cand = np.asarray(out, dtype=np.float64).reshape(56, -1).T
    cand = cand[cand[:, 4] >= min_person_score]
    if not len(cand):
        return []
    boxes = cxcywh_to_xyxy(cand[:, :4])
    keep = nms(boxes, cand[:, 4], nms_iou, max_people)
    people = []
    for i in keep:
        row = cand[i]
        kp = row[5:].reshape(17, 3)
        u, v = box.to_original(kp[:, 0], kp[:, 1])
        keypoints: dict[str, Keypoint2D] = {}
        for k, name in enumerate(COCO17):
            s = float(np.clip(kp[k, 2], 0.0, 1.0))
            if s >= min_keypoint_score and 0 <= u[k] < box.width and 0 <= v[k] < box.height:
                keypoints[name] = Keypoint2D(u=float(u[k]), v=float(v[k]), score=s)
        bu, bv = box.to_original(boxes[i, [0, 2]], boxes[i, [1, 3]])
        people.append(
            Person2D(
                score=float(np.clip(row[4], 0.0, 1.0)),
                bbox=image_bbox(bu, bv, box.width, box.height),
                keypoints=keypoints,
            )
        )
    return people


def preprocess(
    image: NDArray[np.uint8], box: Letterbox, dtype: type[np.generic]
) -> NDArray[np.floating]:
    """RGB uint8 -> [1, 3, H, W] in [0, 1], letterboxed with Ultralytics' grey."""
    padded = box.apply(image, fill=FILL)
    return np.ascontiguousarray(padded.transpose(2, 0, 1)[None], dtype=dtype) / np.array(255, dtype)


class YoloPoseSettings(Section):
    """`[pose.yolo_pose]`: a user-supplied Ultralytics YOLOv8/YOLO11 pose export (AGPL weights:
    never bundled)."""

    input_size: int = Field(default=640, ge=64, le=2048, description="square input, x32")
    nms_iou: float = Field(default=0.45, gt=0, le=1)
    max_people: int = Field(default=20, ge=1)

    _x32 = field_validator("input_size")(multiple_of_32)


class YoloPoseBackend(PoseBackend):
    name = "yolo-pose"
    settings_class = YoloPoseSettings

    def __init__(self, settings: PoseSettings, model_path: str | Path | None = None) -> None:
        self._s = settings
        self._own = settings.plugin_settings(type(self), YoloPoseSettings)
        path = model_path or settings.model
        if not path:
            raise BackendError(
                "pose backend yolo-pose needs a model file: set pose.model to your Ultralytics "
                "pose export (yolo export model=yolo11n-pose.pt format=onnx); its AGPL weights "
                "are not bundled"
            )
        self.model: OnnxModel = open_model(
            path, WHAT, [INPUT], [OUTPUT], settings.onnx, settings.threads
        )
        arg = self.model.inputs[0]
        size = self._own.input_size
        self.in_h = self.model.static_dim(arg, 2) or size
        self.in_w = self.model.static_dim(arg, 3) or size
        self._input = self.model.input_names[0]
        self._dtype = self.model.input_dtype()
        warm = np.zeros((1, 3, self.in_h, self.in_w), self._dtype)
        check_output_shape(self.model, self.model.run({self._input: warm})[0], OUTPUT)

    def infer(self, image: NDArray[np.uint8], truth: SimTruth | None = None) -> list[Person2D]:
        height, width = image.shape[:2]
        box = Letterbox.fit(width, height, self.in_w, self.in_h)
        out = self.model.run({self._input: preprocess(image, box, self._dtype)})[0]
        y = self._own
        return decode_output(
            out, box, self._s.min_person_score, self._s.min_keypoint_score, y.nms_iou, y.max_people
        )

    def input_size(self, width: int, height: int) -> tuple[int, int]:
        return self.in_h, self.in_w

    def describe(self) -> str:
        return f"{self.name}: {self.model.describe()}, input {self.in_h}x{self.in_w}"
