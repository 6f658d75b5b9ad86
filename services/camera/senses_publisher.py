"""Publishes the simulated cell's speech (transcripts) and object detections, timed by the
camera's frames so words and gestures stay together on the simulation's clock."""

from __future__ import annotations

import time

from schemas import keys
from schemas.base import WORKPLANE_FRAME, Point3
from schemas.interaction import Detection, Detections, Transcript
from services.runtime.node import Node
from services.sim.operator import OperatorModel
from services.sim.senses import DetectionTimeline, SpeechTimeline
from settings.sim import SimConfig


class SimSession:
    def __init__(
        self, node: Node, config: SimConfig, operator: OperatorModel | None = None
    ) -> None:
        self.speech = SpeechTimeline(config, operator)
        self.detector = DetectionTimeline(config)
        self.score = config.detections.score
        self.transcript_pub = node.publisher(keys.transcript(node.cell), block=True)
        self.detections_pub = node.publisher(keys.detections(node.cell))
        self._t = -1e-9

    def advance(self, t: float) -> None:
        """Publish what became due between the previous frame's sim time and `t`."""
        t0, self._t = self._t, t
        now = time.time()
        for u in self.speech.between(t0, t):
            self.transcript_pub.put(
                Transcript(text=u.text, confidence=u.confidence, source="sim", stamp=now)
            )
        ticks = self.detector.ticks_between(t0, t)
        if ticks:
            objects = [
                Detection(
                    id=d.id,
                    class_name=d.class_name,
                    group=d.group,
                    position=Point3(frame=WORKPLANE_FRAME, x=d.x, y=d.y, z=d.z),
                    score=self.score,
                )
                for d in self.detector.detect(ticks[-1])
            ]
            self.detections_pub.put(Detections(source="sim", stamp=now, objects=objects))
