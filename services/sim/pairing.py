"""The one rule for scoring pointed points against the simulation's truth.

Points and truths arrive on different keys in any order; each point pairs with the truth of its
own frame (`frame_seq`). A point whose truth has not come yet waits (bounded); one whose truth
is older than the newest truth seen was lost and is dropped: truth comes in frame order from
one publisher. A pair counts when that frame's truth says the point's hand was holding a
gesture at a target: the reference's protocol measures localized gestures, not the arm on its
way up. Pure: `deixis up --json` and `deixis evaluate accuracy` both score through it.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable

from schemas.pointer import PointedPoint
from schemas.sim import SimTruth

OnPair = Callable[[PointedPoint, SimTruth], None]


def holding(truth: SimTruth, hand: str) -> bool:
    """The frame's truth: `hand` holds a gesture at a known target."""
    return truth.phase == "holding" and truth.hand == hand and truth.aimed_point is not None


class TruthPairing:
    """Calls `on_pair(point, truth)` once for every valid point whose hand was holding."""

    def __init__(
        self, on_pair: OnPair, keep_truths: int | None = None, max_pending: int = 2000
    ) -> None:
        """`keep_truths`: how many recent frames' truths to keep (None: the whole run)."""
        self._on_pair = on_pair
        self._truth: OrderedDict[int, SimTruth] = OrderedDict()
        self._keep = keep_truths
        self._pending: list[PointedPoint] = []
        self._max_pending = max_pending
        self.truths = 0
        self.last_truth_seq = -1

    def add_truth(self, truth: SimTruth) -> None:
        self.truths += 1
        self.last_truth_seq = max(self.last_truth_seq, truth.frame_seq)
        self._truth[truth.frame_seq] = truth
        if self._keep is not None:
            while len(self._truth) > self._keep:
                self._truth.popitem(last=False)
        if self._pending:
            waiting, self._pending = self._pending, []
            for point in waiting:
                self.add_point(point)

    def add_point(self, point: PointedPoint) -> None:
        """A valid point (invalid ones never pair; the caller counts them as it likes)."""
        if not point.valid or point.point is None:
            return
        truth = self._truth.get(point.frame_seq)
        if truth is None:
            if point.frame_seq > self.last_truth_seq:
                self._pending.append(point)
                del self._pending[: -self._max_pending]
            return
        if holding(truth, point.hand):
            self._on_pair(point, truth)
