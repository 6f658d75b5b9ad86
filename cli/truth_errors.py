"""Pointer error against the simulated truth, per hand: what `deixis up --json` reports.

Points are scored by the same pairing rule as `deixis evaluate accuracy`
(`services.sim.pairing`): a point counts when its frame's truth says that hand was holding.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from schemas.pointer import PointedPoint
from schemas.sim import SimTruth
from services.sim.pairing import TruthPairing


class TruthErrors:
    def __init__(self, ring: int = 600) -> None:
        self._pairing = TruthPairing(self._score, keep_truths=ring, max_pending=ring)
        self.published: defaultdict[str, int] = defaultdict(int)
        self.valid: defaultdict[str, int] = defaultdict(int)
        self.errors: defaultdict[str, list[float]] = defaultdict(list)
        self.errors_workplane: defaultdict[str, list[float]] = defaultdict(list)

    def add_truth(self, truth: SimTruth) -> None:
        self._pairing.add_truth(truth)

    def add_point(self, point: PointedPoint) -> None:
        self.published[point.hand] += 1
        if point.valid:
            self.valid[point.hand] += 1
            self._pairing.add_point(point)

    def _score(self, point: PointedPoint, truth: SimTruth) -> None:
        assert point.point is not None and truth.aimed_point is not None
        p = np.array(point.point.as_tuple())
        self.errors[point.hand].append(
            float(np.linalg.norm(p - np.array(truth.aimed_point.as_tuple())))
        )
        if point.point_workplane is not None and truth.aimed_point_workplane is not None:
            q = np.array(point.point_workplane.as_tuple())
            t = np.array(truth.aimed_point_workplane.as_tuple())
            self.errors_workplane[point.hand].append(float(np.linalg.norm(q - t)))

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for hand in ("right", "left"):
            errs = self.errors.get(hand, [])
            wp = self.errors_workplane.get(hand, [])
            out[hand] = {
                "samples": self.valid.get(hand, 0),
                "published": self.published.get(hand, 0),
                "evaluated": len(errs),
                "mean_error_m": float(np.mean(errs)) if errs else None,
                "median_error_m": float(np.median(errs)) if errs else None,
                "p95_error_m": float(np.percentile(errs, 95)) if errs else None,
                "workplane_mean_error_m": float(np.mean(wp)) if wp else None,
                "workplane_median_error_m": float(np.median(wp)) if wp else None,
            }
        return out
