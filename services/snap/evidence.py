"""Recent evidence the snap service keeps between goals: pointed points and transcripts."""

from __future__ import annotations

from collections import deque

from schemas.interaction import Transcript
from schemas.pointer import PointedPoint
from services.snap.base import PointSample


class PointHistory:
    """Valid pointed points per hand (workplane), the last `keep_s` seconds, oldest first."""

    def __init__(self, keep_s: float = 5.0) -> None:
        self.keep_s = keep_s
        self._hands: dict[str, deque[PointSample]] = {}

    def add(self, msg: PointedPoint, stamp: float | None = None) -> bool:
        """Keep a valid point that has workplane coordinates; False when there is none.

        `stamp`: its frame's time on this host's clock (services.runtime.clock), when the
        message's own `frame_stamp` comes from another PC's clock."""
        if not msg.valid or msg.point_workplane is None:
            return False
        at = msg.frame_stamp if stamp is None else stamp
        p = msg.point_workplane
        ring = self._hands.setdefault(msg.hand, deque())
        if ring and at < ring[-1].stamp:
            return False  # out of order: the window must be in time order
        c = msg.covariance
        cov = None if c is None else (c.xx, c.xy, c.yy)
        ring.append(PointSample(at, p.x, p.y, p.z, cov, msg.bias_sigma_m))
        while ring and ring[-1].stamp - ring[0].stamp > self.keep_s:
            ring.popleft()
        return True

    def since(self, since: float) -> dict[str, list[PointSample]]:
        return {hand: [s for s in ring if s.stamp >= since] for hand, ring in self._hands.items()}


class TranscriptHistory:
    """Transcripts that counted, the last `keep_s` seconds."""

    def __init__(self, keep_s: float = 15.0) -> None:
        self.keep_s = keep_s
        self._items: deque[Transcript] = deque()

    def add(self, t: Transcript) -> None:
        self._items.append(t)
        newest = max(i.stamp for i in self._items)
        while self._items and newest - self._items[0].stamp > self.keep_s:
            self._items.popleft()

    def since(self, since: float) -> list[Transcript]:
        return [t for t in self._items if t.stamp >= since]
