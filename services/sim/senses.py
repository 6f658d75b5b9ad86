"""The scripted session's other senses: what the operator says and what a detector sees, on
the simulation's clock. Pure and deterministic, like the rest of the simulated cell.

A script step with `say` is spoken `say_offset_s` after its raise begins (default: when the arm
arrives). Detections of every object come at `detections.rate_hz` with a little noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.sim.operator import OperatorModel
from settings.sim import SimConfig


@dataclass(frozen=True, slots=True)
class Utterance:
    t: float  # simulated seconds since the script began
    text: str
    confidence: float
    step_index: int
    occurrence: int


@dataclass(frozen=True, slots=True)
class SimDetection:
    id: str
    class_name: str
    group: str
    x: float
    y: float
    z: float


class SpeechTimeline:
    """Every utterance of the script, looped as the script loops."""

    def __init__(self, config: SimConfig, operator: OperatorModel | None = None) -> None:
        op = operator or OperatorModel(config)
        self.period = op.period
        self.loop = config.script.loop
        oc = config.operator
        self._once: list[tuple[float, int, str, float]] = []
        for step, cfg in zip(op.steps, config.script.steps, strict=True):
            if cfg.say is None:
                continue
            offset = oc.raise_s if cfg.say_offset_s is None else cfg.say_offset_s
            self._once.append(
                (step.start + oc.pause_s + offset, step.index, cfg.say, cfg.say_confidence)
            )
        self._once.sort()
        self._steps = len(op.steps)

    def between(self, t0: float, t1: float) -> list[Utterance]:
        """Utterances with t0 < t <= t1."""
        if not self._once or t1 <= t0 or self.period <= 0:
            return []
        out = []
        first = max(0, math.floor(t0 / self.period))
        last = math.floor(t1 / self.period)
        if not self.loop:
            last = min(last, 0)
        for k in range(first, last + 1):
            base = k * self.period
            for t, index, text, conf in self._once:
                at = base + t
                if t0 < at <= t1:
                    out.append(Utterance(at, text, conf, index, k * self._steps + index))
        return out


class DetectionTimeline:
    """Detector ticks at a fixed rate: tick k is at k / rate_hz and its noise depends on k."""

    def __init__(self, config: SimConfig) -> None:
        self.config = config
        self.rate = config.detections.rate_hz

    def ticks_between(self, t0: float, t1: float) -> list[int]:
        if not self.config.detections.enabled or t1 <= t0:
            return []
        first = math.floor(t0 * self.rate) + 1
        last = math.floor(t1 * self.rate)
        return list(range(max(first, 0), last + 1))

    def detect(self, tick: int) -> list[SimDetection]:
        d = self.config.detections
        rng = np.random.default_rng([self.config.seed, 11, tick])
        out = []
        for o in self.config.objects:
            nx, ny = rng.normal(0.0, d.noise_m, 2) if d.noise_m > 0 else (0.0, 0.0)
            out.append(
                SimDetection(
                    o.id,
                    o.class_name,
                    o.group,
                    o.position[0] + float(nx),
                    o.position[1] + float(ny),
                    0.0,
                )
            )
        return out
