"""Pointer error against the simulated truth, per hand: what `deixis up --json` reports.

A point counts when its frame's truth says that hand was holding a gesture at a target: the
reference's protocol measures localized gestures, not the arm on its way up.
"""

from __future__ import annotations

from collections import OrderedDict, defaultdict
from typing import Any

import numpy as np

from schemas.pointer import PointedPoint
from schemas.sim import SimTruth


class TruthErrors:
    def __init__(self, ring: int = 600) -> None:
        self._truth: OrderedDict[int, SimTruth] = OrderedDict()
        self._ring = ring
        self._pending: list[PointedPoint] = []
        self.published: defaultdict[str, int] = defaultdict(int)
        self.valid: defaultdict[str, int] = defaultdict(int)
        self.errors: defaultdict[str, list[float]] = defaultdict(list)
        self.errors_workplane: defaultdict[str, list[float]] = defaultdict(list)

    def add_truth(self, truth: SimTruth) -> None:
        self._truth[truth.frame_seq] = truth
        while len(self._truth) > self._ring:
            self._truth.popitem(last=False)
        still = []
        for point in self._pending:
            if not self._score(point):
                still.append(point)
        self._pending = still[-self._ring :]

    def add_point(self, point: PointedPoint) -> None:
        self.published[point.hand] += 1
        if not point.valid:
            return
        self.valid[point.hand] += 1
        if not self._score(point):
            self._pending.append(point)

    def _score(self, point: PointedPoint) -> bool:
        """True when the point's truth was known (scored or not applicable)."""
        truth = self._truth.get(point.frame_seq)
        if truth is None:
            return False
        if truth.phase != "holding" or truth.hand != point.hand or truth.aimed_point is None:
            return True
        assert point.point is not None
        p = np.array(point.point.as_tuple())
        self.errors[point.hand].append(
            float(np.linalg.norm(p - np.array(truth.aimed_point.as_tuple())))
        )
        if point.point_workplane is not None and truth.aimed_point_workplane is not None:
            q = np.array(point.point_workplane.as_tuple())
            t = np.array(truth.aimed_point_workplane.as_tuple())
            self.errors_workplane[point.hand].append(float(np.linalg.norm(q - t)))
        return True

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
