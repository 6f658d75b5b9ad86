"""A user-supplied RTMPose ONNX (mmpose / rtmlib export, SimCC head), top-down on person boxes.

RTMPose only places keypoints inside a box, so another backend finds the people first: the
bundled MoveNet by default, or a YOLO-pose export (`pose.rtmpose.detector`). The person score and
box come from the detector; the keypoints from RTMPose.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from schemas.pose import COCO17, Keypoint2D, Person2D
from schemas.sim import SimTruth
from services.pose.backends.base import BackendError, PoseBackend
from services.pose.backends.movenet import BUNDLED_MODEL, MoveNetBackend
from services.pose.backends.onnx_session import (
    OnnxModel,
    TensorSpec,
    check_output_shape,
    open_model,
)
from services.pose.backends.yolo_pose import YoloPoseBackend
from services.pose.topdown import Crop, decode_simcc, normalise
from settings.base import Section
from settings.pose import PoseSettings

WHAT = "RTMPose"
DEFAULT_INPUT = (256, 192)  # h, w of the COCO body models (t/s/m/l at 256x192)
INPUT = TensorSpec(("tensor(float)",), 4, {1: 3})
SIMCC = TensorSpec(("tensor(float)",), 3, {1: 17})


def keypoints_from_simcc(
    simcc_x: NDArray[np.floating],
    simcc_y: NDArray[np.floating],
    crop: Crop,
    split_ratio: float,
    min_keypoint_score: float,
    width: int,
    height: int,
) -> dict[str, Keypoint2D]:
    """One person's SimCC (17, Wx), (17, Wy) -> named keypoints in original pixels. Peaks are
    not probabilities (they can exceed 1), so scores are clipped to [0, 1]."""
    locs, scores = decode_simcc(simcc_x[None], simcc_y[None], split_ratio)
    u, v = crop.to_original(locs[0, :, 0], locs[0, :, 1])
    out: dict[str, Keypoint2D] = {}
    for k, name in enumerate(COCO17):
        s = float(np.clip(scores[0, k], 0.0, 1.0))
        if s >= min_keypoint_score and 0 <= u[k] < width and 0 <= v[k] < height:
            out[name] = Keypoint2D(u=float(u[k]), v=float(v[k]), score=s)
    return out


class RtmPoseSettings(Section):
    """`[pose.rtmpose]`: a user-supplied RTMPose (SimCC) model, run top-down on another
    backend's person boxes."""

    detector: Literal["movenet", "yolo-pose"] = "movenet"
    detector_model: str | None = Field(default=None, description="ONNX for yolo-pose detection")
    box_padding: float = Field(default=1.25, ge=1.0, le=2.0)
    split_ratio: float = Field(default=2.0, gt=0, description="SimCC bins per input pixel")
    max_people: int = Field(default=6, ge=1)


class RtmPoseBackend(PoseBackend):
    name = "rtmpose"
    settings_class = RtmPoseSettings

    def __init__(self, settings: PoseSettings) -> None:
        self._s = settings
        self._own = r = settings.plugin_settings(type(self), RtmPoseSettings)
        if not settings.model:
            raise BackendError(
                "pose backend rtmpose needs a model file: set pose.model to an RTMPose ONNX "
                "export with SimCC outputs (e.g. rtmpose-s ... 256x192 end2end.onnx)"
            )
        self.model: OnnxModel = open_model(
            settings.model, WHAT, [INPUT], [SIMCC, SIMCC], settings.onnx, settings.threads
        )
        arg = self.model.inputs[0]
        self.in_h = self.model.static_dim(arg, 2) or DEFAULT_INPUT[0]
        self.in_w = self.model.static_dim(arg, 3) or DEFAULT_INPUT[1]
        self._batched = self.model.static_dim(arg, 0) != 1
        names = self.model.output_names
        self._x, self._y = (
            (names.index("simcc_x"), names.index("simcc_y"))
            if {"simcc_x", "simcc_y"} <= set(names)
            else (0, 1)
        )
        self._check_bins()
        self.detector: PoseBackend
        if r.detector == "yolo-pose":
            if not r.detector_model:
                raise BackendError(
                    "pose.rtmpose.detector = yolo-pose needs pose.rtmpose.detector_model "
                    "(your Ultralytics pose ONNX export)"
                )
            self.detector = YoloPoseBackend(settings, r.detector_model)
        else:
            self.detector = MoveNetBackend(settings, model_path=r.detector_model or BUNDLED_MODEL)

    def _check_bins(self) -> None:
        """SimCC lengths must be input size x split ratio, else positions decode wrongly."""
        ratio = self._own.split_ratio
        want = {self._x: round(self.in_w * ratio), self._y: round(self.in_h * ratio)}
        warm = np.zeros((1, 3, self.in_h, self.in_w), np.float32)
        outs = self.model.run({self.model.input_names[0]: warm})
        for index, bins in want.items():
            spec = TensorSpec(
                SIMCC.dtypes, 3, {0: 1, 1: 17, 2: bins}, name=self.model.output_names[index]
            )
            check_output_shape(self.model, outs[index], spec, index)

    def infer(self, image: NDArray[np.uint8], truth: SimTruth | None = None) -> list[Person2D]:
        height, width = image.shape[:2]
        r = self._own
        found = self.detector.infer(image)[: r.max_people]
        if not found:
            return []
        crops = [
            Crop.from_box(
                p.bbox.x0, p.bbox.y0, p.bbox.x1, p.bbox.y1, self.in_w, self.in_h, r.box_padding
            )
            for p in found
        ]
        batch = normalise(np.stack([c.warp(image) for c in crops]))
        simcc_x, simcc_y = self._run(batch)
        people = []
        for i, (person, crop) in enumerate(zip(found, crops, strict=True)):
            kps = keypoints_from_simcc(
                simcc_x[i],
                simcc_y[i],
                crop,
                r.split_ratio,
                self._s.min_keypoint_score,
                width,
                height,
            )
            people.append(person.model_copy(update={"keypoints": kps}))
        return people

    def _run(self, batch: NDArray[np.float32]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        name = self.model.input_names[0]
        if self._batched:
            outs = self.model.run({name: batch})
            return outs[self._x], outs[self._y]
        xs, ys = [], []
        for one in batch:
            outs = self.model.run({name: one[None]})
            xs.append(outs[self._x][0])
            ys.append(outs[self._y][0])
        return np.stack(xs), np.stack(ys)

    def input_size(self, width: int, height: int) -> tuple[int, int]:
        """The per-person crop (the detector's input is in `describe`)."""
        return self.in_h, self.in_w

    def describe(self) -> str:
        return (
            f"{self.name}: {self.model.describe()}, input {self.in_h}x{self.in_w}; "
            f"boxes from {self.detector.describe()}"
        )
