"""Which hand is pointing steadily now: fresh, gap-free windows of N points, per hand."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from services.snap.base import Evidence, PointSample
from services.snap.stability import Stability, check


@dataclass(frozen=True, slots=True)
class Pointing:
    """The best hand's window: stable or the reason it is not (`text`)."""

    hand: str | None
    stability: Stability
    newest: float | None
    text: str


def contiguous_tail(samples: Sequence[PointSample], max_gap_s: float) -> Sequence[PointSample]:
    """The newest run of samples with no gap longer than `max_gap_s`."""
    start = len(samples) - 1
    while start > 0 and samples[start].stamp - samples[start - 1].stamp <= max_gap_s:
        start -= 1
    return samples[max(start, 0) :]


def best_pointing(
    evidence: Evidence, n: int, radius_m: float, max_age_s: float, max_gap_s: float
) -> Pointing:
    """The stable hand with the smallest spread, else the hand closest to being stable."""
    best: Pointing | None = None
    for hand, samples in evidence.points.items():
        if not samples:
            continue
        newest = samples[-1].stamp
        age = evidence.now - newest
        if age > max_age_s:
            p = Pointing(hand, Stability(False, 0, n), newest, f"no pointing for {age:.1f} s")
        else:
            tail = contiguous_tail(samples, max_gap_s)
            st = check([(s.x, s.y) for s in tail], n, radius_m)
            p = Pointing(hand, st, newest, st.describe())
        if best is None or _better(p, best):
            best = p
    if best is None:
        return Pointing(None, Stability(False, 0, n), None, "no pointing seen yet")
    return best


def _better(a: Pointing, b: Pointing) -> bool:
    ka, kb = _rank(a), _rank(b)
    return ka < kb


def _rank(p: Pointing) -> tuple[int, float]:
    st = p.stability
    if st.stable:
        return (0, st.spread_m or 0.0)
    if st.count >= st.needed:
        return (1, st.spread_m or 0.0)
    if st.count > 0:
        return (2, -float(st.count))
    return (3, -(p.newest or 0.0))
