"""Detector-like output from the simulation's true keypoints: noise, outliers, drops, edge falloff.

It lets the whole pipeline run without a model while keeping the failure modes a real detector
has, so the pointer is tested against them.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from schemas.pose import BBox, Keypoint2D, Person2D
from schemas.sim import SimTruth
from services.pose.backends.base import PoseBackend
from settings import Settings
from settings.base import Section


class SimulatedPoseSettings(Section):
    """`[pose.simulated]`: realistic detector output from the simulation's true keypoints."""

    pixel_noise: float = Field(default=2.0, ge=0, description="sigma, pixels")
    outlier_rate: float = Field(default=0.01, ge=0, le=1)
    outlier_pixels: float = Field(default=25.0, ge=0)
    drop_rate: float = Field(default=0.02, ge=0, le=1)
    edge_margin_px: float = Field(default=40.0, ge=0, description="scores fall off near the edge")
    latency_ms: float = Field(default=0.0, ge=0, description="extra simulated inference time")


class SimulatedBackend(PoseBackend):
    name = "simulated"
    settings_class = SimulatedPoseSettings
    needs_truth = True

    def __init__(self, settings: SimulatedPoseSettings, seed: int = 0) -> None:
        self._s = settings
        self._seed = seed

    @classmethod
    def from_settings(cls, settings: Settings) -> SimulatedBackend:
        own = settings.pose.plugin_settings(cls, SimulatedPoseSettings)
        return cls(own, seed=settings.sim.seed)

    def infer(self, image: NDArray[np.uint8], truth: SimTruth | None = None) -> list[Person2D]:
        if truth is None:
            return []
        height, width = image.shape[:2]
        # Deterministic per frame: the same seed and frame give the same detections.
        rng = np.random.default_rng([self._seed, truth.frame_seq, 0x5E5E])
        people = []
        persons = [(truth.keypoints, truth.visible, 1)] + [
            (kps, {name: True for name in kps}, 2 + i) for i, kps in enumerate(truth.bystanders)
        ]
        for kps, visible, track in persons:
            person = self._detect(kps, visible, width, height, rng)
            if person is not None:
                people.append(person.model_copy(update={"track_id": track}))
        return people

    def _detect(
        self,
        keypoints: dict[str, Keypoint2D],
        visible: dict[str, bool],
        width: int,
        height: int,
        rng: np.random.Generator,
    ) -> Person2D | None:
        s = self._s
        out: dict[str, Keypoint2D] = {}
        for name, kp in sorted(keypoints.items()):
            if not visible.get(name, True) or rng.random() < s.drop_rate:
                continue
            u = kp.u + rng.normal(0.0, s.pixel_noise)
            v = kp.v + rng.normal(0.0, s.pixel_noise)
            if rng.random() < s.outlier_rate:
                angle = rng.uniform(0, 2 * math.pi)
                u += s.outlier_pixels * math.cos(angle)
                v += s.outlier_pixels * math.sin(angle)
            if not (0 <= u < width and 0 <= v < height):
                continue
            edge = min(u, v, width - 1 - u, height - 1 - v)
            falloff = 1.0 if s.edge_margin_px <= 0 else min(1.0, max(0.0, edge / s.edge_margin_px))
            score = float(np.clip(rng.normal(0.85, 0.06), 0.0, 1.0)) * (0.4 + 0.6 * falloff)
            out[name] = Keypoint2D(u=float(u), v=float(v), score=score)
        if len(out) < 3:
            return None
        us = [k.u for k in out.values()]
        vs = [k.v for k in out.values()]
        score = float(np.mean([k.score for k in out.values()]))
        bbox = BBox(x0=min(us), y0=min(vs), x1=max(us), y1=max(vs))
        return Person2D(score=score, bbox=bbox, keypoints=out)
