"""Temporal filters for a hand's pointed point: the reference's moving average, and One Euro.

Both are per hand, fed once per frame with the frame's point or None (a miss), and say whether
their output is valid; `held()` gives the raw hits the output stands on, for the point's
uncertainty (services/pointer/uncertainty.py). Pure: time comes in as an argument.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class PointFilter(Protocol):
    name: str

    def update(self, point: FloatArray | None, t: float) -> FloatArray | None:
        """Feed one frame; the filtered point, or None while the output is not valid."""
        ...

    def reset(self) -> None: ...

    def held(self) -> list[FloatArray]:
        """The raw hits the current output averages (their spread is measured noise)."""
        ...


class MovingAverage:
    """The reference's filter: the mean of the last `window` hits, valid once the window is full
    and fewer than `max_misses` consecutive frames have missed; too many misses empty it."""

    name = "moving_average"

    def __init__(self, window: int = 5, max_misses: int = 10) -> None:
        self._window: deque[FloatArray] = deque(maxlen=window)
        self._max_misses = max_misses
        self._misses = 0

    def update(self, point: FloatArray | None, t: float) -> FloatArray | None:
        if point is None:
            self._misses += 1
            if self._misses > self._max_misses:
                self._window.clear()
                return None
        else:
            self._misses = 0
            self._window.append(np.asarray(point, dtype=np.float64))
        if len(self._window) < (self._window.maxlen or 1):
            return None
        result: FloatArray = np.mean(np.stack(list(self._window)), axis=0)
        return result

    def reset(self) -> None:
        self._window.clear()
        self._misses = 0

    def held(self) -> list[FloatArray]:
        return list(self._window)


def _alpha(cutoff_hz: float, dt: float) -> float:
    tau = 1.0 / (2.0 * math.pi * cutoff_hz)
    return 1.0 / (1.0 + tau / dt)


class OneEuro:
    """One Euro filter (Casiez et al., CHI 2012): little lag when moving, little jitter when still.

    Output is valid from the first hit; `max_misses` consecutive misses reset it. It holds no
    window, so `held()` is its last `recent` hits (an approximation of what it averages: at rest
    its low-pass averages more frames than that, so their spread / n errs on the wide side).
    """

    name = "one_euro"

    def __init__(
        self,
        min_cutoff_hz: float = 1.0,
        beta: float = 0.5,
        d_cutoff_hz: float = 1.0,
        max_misses: int = 10,
        recent: int = 5,
    ) -> None:
        self._recent: deque[FloatArray] = deque(maxlen=max(recent, 1))
        self._min_cutoff = min_cutoff_hz
        self._beta = beta
        self._d_cutoff = d_cutoff_hz
        self._max_misses = max_misses
        self.reset()

    def reset(self) -> None:
        self._x: FloatArray | None = None
        self._dx: FloatArray = np.zeros(3)
        self._t: float | None = None
        self._misses = 0
        self._recent.clear()

    def held(self) -> list[FloatArray]:
        return list(self._recent) if self._x is not None else []

    def update(self, point: FloatArray | None, t: float) -> FloatArray | None:
        if point is None:
            self._misses += 1
            if self._misses > self._max_misses:
                self.reset()
            return self._x
        self._misses = 0
        x = np.asarray(point, dtype=np.float64)
        self._recent.append(x)
        if self._x is None or self._t is None or t <= self._t:
            self._x, self._t = x, t
            return x
        dt = t - self._t
        dx = (x - self._x) / dt
        a_d = _alpha(self._d_cutoff, dt)
        self._dx = self._dx + a_d * (dx - self._dx)
        cutoff = self._min_cutoff + self._beta * float(np.linalg.norm(self._dx))
        a = _alpha(cutoff, dt)
        self._x = self._x + a * (x - self._x)
        self._t = t
        return self._x


class Passthrough:
    """No smoothing: each frame's hit as it is."""

    name = "none"

    def __init__(self) -> None:
        self._last: FloatArray | None = None

    def update(self, point: FloatArray | None, t: float) -> FloatArray | None:
        self._last = None if point is None else np.asarray(point, dtype=np.float64)
        return self._last

    def reset(self) -> None:
        self._last = None

    def held(self) -> list[FloatArray]:
        return [] if self._last is None else [self._last]
