"""The bundled MoveNet MultiPose Lightning (Apache-2.0): up to 6 people, COCO-17, no download.

The input is letterboxed, keeping the frame's aspect ratio, into a size whose sides are multiples
of 32 (the graph fails otherwise): 192x256 for a 4:3 frame, so no pixels are spent on padding
that a square input would need.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator

from schemas.pose import COCO17, Keypoint2D, Person2D
from schemas.sim import SimTruth
from services.pose.backends.base import PoseBackend
from services.pose.backends.onnx_session import (
    OnnxModel,
    TensorSpec,
    check_output_shape,
    open_model,
)
from services.pose.boxes import image_bbox
from services.pose.letterbox import Letterbox, input_size_for
from settings.base import Section, multiple_of_32
from settings.pose import PoseSettings

BUNDLED_MODEL = Path(__file__).resolve().parents[1] / "models" / "movenet_multipose_lightning.onnx"
WHAT = "MoveNet MultiPose"
INPUT = TensorSpec(("tensor(uint8)",), 4, {0: 1, 3: 3})
OUTPUT = TensorSpec(("tensor(float)",), 3, {0: 1, 2: 56})
ROW = 56  # 17 x (y, x, score), ymin, xmin, ymax, xmax, person score


def decode_rows(
    rows: NDArray[np.floating],
    box: Letterbox,
    min_person_score: float,
    min_keypoint_score: float,
) -> list[Person2D]:
    """MoveNet rows (N, 56), normalised to the letterboxed input, -> persons in original pixels,
    best first. Keypoints below the threshold or outside the original image are left out."""
    people: list[tuple[float, Person2D]] = []
    for row in np.asarray(rows, dtype=np.float64).reshape(-1, ROW):
        score = float(np.clip(row[55], 0.0, 1.0))
        if score < min_person_score:
            continue
        kp = row[:51].reshape(17, 3)
        u, v = box.to_original(kp[:, 1] * box.in_w, kp[:, 0] * box.in_h)
        keypoints: dict[str, Keypoint2D] = {}
        for i, name in enumerate(COCO17):
            s = float(np.clip(kp[i, 2], 0.0, 1.0))
            if s >= min_keypoint_score and 0 <= u[i] < box.width and 0 <= v[i] < box.height:
                keypoints[name] = Keypoint2D(u=float(u[i]), v=float(v[i]), score=s)
        bu, bv = box.to_original(row[[52, 54]] * box.in_w, row[[51, 53]] * box.in_h)
        bbox = image_bbox(bu, bv, box.width, box.height)
        people.append((score, Person2D(score=score, bbox=bbox, keypoints=keypoints)))
    people.sort(key=lambda item: -item[0])
    return [p for _, p in people]


class MoveNetSettings(Section):
    """`[pose.movenet]`: the input must be a multiple of 32 on both sides."""

    input_long_side: int = Field(default=256, ge=128, le=1024, description="pixels, x32")

    _x32 = field_validator("input_long_side")(multiple_of_32)


class MoveNetBackend(PoseBackend):
    name = "movenet"
    settings_class = MoveNetSettings

    def __init__(self, settings: PoseSettings, model_path: str | Path | None = None) -> None:
        """`model_path` overrides `settings.model` (rtmpose uses the bundled file as detector)."""
        self._s = settings
        self._own = settings.plugin_settings(type(self), MoveNetSettings)
        path = model_path or settings.model or BUNDLED_MODEL
        self.model: OnnxModel = open_model(
            path, WHAT, [INPUT], [OUTPUT], settings.onnx, settings.threads
        )
        self._input = self.model.input_names[0]
        # Warm-up at the 4:3 size: the first run is slow, and a graph that accepts the signature
        # but not a 32-multiple input fails here, at start, not on the first frame.
        h, w = input_size_for(640, 480, self._own.input_long_side)
        out = self.model.run({self._input: np.zeros((1, h, w, 3), np.uint8)})[0]
        check_output_shape(self.model, out, OUTPUT)

    def letterbox(self, width: int, height: int) -> Letterbox:
        in_h, in_w = input_size_for(width, height, self._own.input_long_side)
        return Letterbox.fit(width, height, in_w, in_h)

    def infer(self, image: NDArray[np.uint8], truth: SimTruth | None = None) -> list[Person2D]:
        height, width = image.shape[:2]
        box = self.letterbox(width, height)
        batch = box.apply(image)[None]
        rows = self.model.run({self._input: batch})[0][0]
        return decode_rows(rows, box, self._s.min_person_score, self._s.min_keypoint_score)

    def input_size(self, width: int, height: int) -> tuple[int, int]:
        box = self.letterbox(width, height)
        return box.in_h, box.in_w

    def describe(self) -> str:
        return f"{self.name}: {self.model.describe()}, input long side {self._own.input_long_side}"
