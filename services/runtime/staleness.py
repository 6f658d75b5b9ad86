"""Which of a service's required streams have gone quiet, and for how long (pure, no Zenoh).

A stream counts from its first sample: before that the service is waiting, not degraded. It is
stale once silent for longer than `periods` of its own recent median interval, and never sooner
than `floor_s` (5 camera frame periods by default), so a stream that runs slower than the camera
(pose on a CPU) is judged by its own rate rather than called dead.
"""

from __future__ import annotations

import time
from collections import deque
from statistics import median

#: Intervals remembered per stream for its median rate.
HISTORY = 32


class Staleness:
    """`watch(key)` the streams a service needs, `seen(key)` on every good sample,
    `stale()` for the silent ones: key -> seconds since its last sample."""

    def __init__(self, floor_s: float, periods: float) -> None:
        self.floor_s = floor_s
        self.periods = periods
        self._last: dict[str, float | None] = {}
        self._intervals: dict[str, deque[float]] = {}

    def watch(self, key: str) -> None:
        self._last.setdefault(key, None)
        self._intervals.setdefault(key, deque(maxlen=HISTORY))

    @property
    def watched(self) -> list[str]:
        return list(self._last)

    def seen(self, key: str, now: float | None = None) -> None:
        """A good sample on `key` (ignored unless watched)."""
        if key not in self._last:
            return
        t = time.monotonic() if now is None else now
        last = self._last[key]
        if last is not None:
            self._intervals[key].append(t - last)
        self._last[key] = t

    def limit_s(self, key: str) -> float:
        """How long `key` may stay silent: `periods` of its median interval, at least the floor."""
        intervals = self._intervals.get(key)
        own = self.periods * median(intervals) if intervals else 0.0
        return max(self.floor_s, own)

    def stale(self, now: float | None = None) -> dict[str, float]:
        t = time.monotonic() if now is None else now
        out: dict[str, float] = {}
        for key, last in self._last.items():
            if last is not None and t - last > self.limit_s(key):
                out[key] = t - last
        return out


def describe(stale: dict[str, float]) -> str:
    """One line for the log, STATUS= and ServiceStatus.detail."""
    return "; ".join(f"no sample on {key} for {age:.1f} s" for key, age in sorted(stale.items()))
