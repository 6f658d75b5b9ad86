"""Top-down pose arithmetic: person crops (axis-aligned, RTMPose / mmpose conventions, and
rotated squares, MediaPipe's) and SimCC decoding.

A person box is padded, widened to the model's aspect ratio and warped to the model input; the
model answers per keypoint with two 1-D classification vectors (SimCC), `split_ratio` bins per
input pixel, whose argmax is the position and whose peak is the confidence.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

#: ImageNet statistics on RGB 0-255, as RTMPose's data preprocessor normalises.
MEAN = np.array([123.675, 116.28, 103.53], dtype=np.float32)
STD = np.array([58.395, 57.12, 57.375], dtype=np.float32)


@dataclass(frozen=True, slots=True)
class Crop:
    """A square-pixel window of the image: `centre` and `size` (w, h) in original pixels, mapped
    onto a model input of `in_w` x `in_h`."""

    cx: float
    cy: float
    w: float
    h: float
    in_w: int
    in_h: int

    @classmethod
    def from_box(
        cls, x0: float, y0: float, x1: float, y1: float, in_w: int, in_h: int, padding: float
    ) -> Crop:
        """mmpose's bbox_xyxy2cs + fix_aspect_ratio: pad, then grow one side to in_w / in_h."""
        w, h = (x1 - x0) * padding, (y1 - y0) * padding
        aspect = in_w / in_h
        if w > h * aspect:
            h = w / aspect
        else:
            w = h * aspect
        return cls((x0 + x1) / 2, (y0 + y1) / 2, max(w, 1e-3), max(h, 1e-3), in_w, in_h)

    def matrix(self) -> NDArray[np.float64]:
        """2x3 affine, original pixels -> input pixels (no rotation)."""
        sx, sy = self.in_w / self.w, self.in_h / self.h
        return np.array(
            [[sx, 0.0, self.in_w / 2 - self.cx * sx], [0.0, sy, self.in_h / 2 - self.cy * sy]]
        )

    def to_original(
        self, x: NDArray[np.float64], y: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Input pixels -> original pixels."""
        return (
            x / self.in_w * self.w + self.cx - self.w / 2,
            y / self.in_h * self.h + self.cy - self.h / 2,
        )

    def warp(self, image: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """The (in_h, in_w, 3) crop; outside the image is black, as mmpose pads."""
        out = cv2.warpAffine(
            image,
            self.matrix(),
            (self.in_w, self.in_h),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=(0, 0, 0),
        )
        return np.asarray(out, dtype=np.uint8)


@dataclass(frozen=True, slots=True)
class RotatedCrop:
    """A square of `side` original pixels centred at (cx, cy), turned by `angle` so the person
    stands upright in a `size` x `size` model input (MediaPipe's region of interest).

    `angle` (radians) is the direction of the person's up in the image, clockwise from image up:
    0 for an upright person, pi/2 for one lying with the head to the image's right. Image points
    are in keypoint pixels (pixel i's centre at i); the model's outputs are continuous input
    coordinates (pixel i spans [i, i + 1]), as MediaPipe's landmarks are.
    """

    cx: float
    cy: float
    side: float
    angle: float
    size: int

    def axes(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Unit image vectors of the input's +x (the person's left-to-right) and +y (down)."""
        c, s = float(np.cos(self.angle)), float(np.sin(self.angle))
        return np.array([c, s]), np.array([-s, c])

    def matrix(self) -> NDArray[np.float64]:
        """2x3 affine, image pixels -> input pixel indices (for cv2.warpAffine)."""
        right, down = self.axes()
        k = self.size / max(self.side, 1e-6)
        centre = np.array([self.cx, self.cy])
        half = self.size / 2 - 0.5
        return np.array(
            [
                [k * right[0], k * right[1], half - k * float(right @ centre)],
                [k * down[0], k * down[1], half - k * float(down @ centre)],
            ]
        )

    def to_original(
        self, x: NDArray[np.float64], y: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Continuous input coordinates (the model's) -> image pixels."""
        right, down = self.axes()
        k = max(self.side, 1e-6) / self.size
        dx = (np.asarray(x, dtype=np.float64) - self.size / 2) * k
        dy = (np.asarray(y, dtype=np.float64) - self.size / 2) * k
        return self.cx + dx * right[0] + dy * down[0], self.cy + dx * right[1] + dy * down[1]

    def corners(self) -> NDArray[np.float64]:
        """(4, 2) image corners of the square: top-left, top-right, bottom-right, bottom-left."""
        edge = np.array([0.0, self.size, self.size, 0.0])
        u, v = self.to_original(edge, np.roll(edge, 1))
        return np.stack([u, v], axis=1)

    def warp(self, image: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """The (size, size, 3) crop, bilinear; outside the image is black, as MediaPipe pads."""
        out = cv2.warpAffine(
            image,
            self.matrix(),
            (self.size, self.size),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=(0, 0, 0),
        )
        return np.asarray(out, dtype=np.uint8)


def normalise(crops: NDArray[np.uint8]) -> NDArray[np.float32]:
    """(N, H, W, 3) RGB uint8 -> (N, 3, H, W) float32, mean/std normalised."""
    x = (crops.astype(np.float32) - MEAN) / STD
    return np.ascontiguousarray(x.transpose(0, 3, 1, 2))


def decode_simcc(
    simcc_x: NDArray[np.floating], simcc_y: NDArray[np.floating], split_ratio: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """SimCC vectors (N, K, Wx) and (N, K, Wy) -> input-pixel positions (N, K, 2) and scores
    (N, K): the argmax bin / split_ratio, and the smaller of the two peaks (mmpose's
    get_simcc_maximum); a keypoint whose peak is not positive gets score 0."""
    sx = np.asarray(simcc_x, dtype=np.float64)
    sy = np.asarray(simcc_y, dtype=np.float64)
    if sx.ndim == 2:
        sx, sy = sx[None], sy[None]
    x = np.argmax(sx, axis=-1).astype(np.float64) / split_ratio
    y = np.argmax(sy, axis=-1).astype(np.float64) / split_ratio
    scores = np.minimum(sx.max(axis=-1), sy.max(axis=-1))
    scores = np.where(scores > 0, scores, 0.0)
    return np.stack([x, y], axis=-1), scores
