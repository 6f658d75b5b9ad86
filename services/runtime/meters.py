"""Small running statistics services report in ServiceStatus metrics."""

from __future__ import annotations

import time
from collections import deque


class RateMeter:
    """Events per second over a sliding window."""

    def __init__(self, window_s: float = 2.0) -> None:
        self._window = window_s
        self._times: deque[float] = deque()

    def tick(self, now: float | None = None) -> None:
        t = time.monotonic() if now is None else now
        self._times.append(t)
        while self._times and t - self._times[0] > self._window:
            self._times.popleft()

    def rate(self, now: float | None = None) -> float:
        """The rate over the window ending now: it falls to 0 when the events stop, instead of
        holding the last value."""
        t = time.monotonic() if now is None else now
        while self._times and t - self._times[0] > self._window:
            self._times.popleft()
        n = len(self._times)
        if n < 2:
            return 0.0
        span = self._times[-1] - self._times[0]
        if span <= 0:
            return 0.0
        # Silent for longer than one interval: the gap counts, so the rate decays as it should.
        span = max(span, t - self._times[0] - span / (n - 1))
        return (n - 1) / span


class Ewma:
    """Exponentially weighted mean; the first sample initialises it."""

    def __init__(self, alpha: float = 0.1) -> None:
        self._alpha = alpha
        self.value: float | None = None

    def add(self, x: float) -> float:
        self.value = x if self.value is None else self.value + self._alpha * (x - self.value)
        return self.value


class Window:
    """The last `size` samples, for median and p99 in status metrics and benchmarks."""

    def __init__(self, size: int = 1000) -> None:
        self._samples: deque[float] = deque(maxlen=size)

    def add(self, x: float) -> None:
        self._samples.append(x)

    def percentile(self, q: float) -> float:
        if not self._samples:
            return 0.0
        ordered = sorted(self._samples)
        k = min(len(ordered) - 1, max(0, round(q / 100.0 * (len(ordered) - 1))))
        return ordered[k]

    def __len__(self) -> int:
        return len(self._samples)
