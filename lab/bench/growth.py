"""The arithmetic of `deixis bench soak`: fitted slopes and growth verdicts. Pure, no I/O.

A soak samples each service every few seconds. Memory is judged by the least-squares slope of
its private RSS (anonymous and file pages) over time after a warm-up (allocators, caches and the
first goals settle first). Shared-memory pages are left out of that fit and judged apart: they
belong to Zenoh's fixed-size pools, fill as chunks are first touched and are bounded by the
segments mapped, so they grow only when new segments are mapped, and a segment mapped now and
then is a pool first used late while one mapped again and again is a leak. A queue is judged by
whether its depth keeps rising: a bounded queue that is full all along is an overload, but one
whose depth climbs from the first part of the run to the last is what "grows without bound"
looks like from outside.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

MB = 1e6
HOUR_S = 3600.0
#: A queue this shallow never counts as growing (jitter of a busy loop).
QUEUE_FLOOR = 8
#: After the warm-up, shared-memory segments may be newly mapped this many times (a pool used
#: late); more is a leak of segments.
SHM_STEPS_ALLOWED = 1


@dataclass(frozen=True, slots=True)
class Sample:
    """One service at one time: seconds since the start, RSS (bytes), open fds, queue depths,
    frames dropped so far, action goals open and kept (all servers of the service together, and
    the most any one server keeps), and of the RSS the shared-memory pages and the bytes of
    shared-memory segments mapped (0 where the platform does not tell)."""

    t_s: float
    rss: int
    fds: int
    queue_max: int
    queue_total: int
    dropped: int
    goals_open: int
    goals_kept: int
    goals_kept_most: int = 0
    rss_shmem: int = 0
    shm_mapped: int = 0

    @property
    def rss_private(self) -> int:
        return self.rss - self.rss_shmem


def slope_per_hour(t_s: Sequence[float], values: Sequence[float]) -> float | None:
    """Least-squares slope of `values` against time, per hour; None under 3 samples."""
    if len(t_s) < 3 or len(t_s) != len(values):
        return None
    t = np.asarray(t_s, dtype=float)
    if float(t.max() - t.min()) <= 0.0:
        return None
    slope = np.polyfit(t, np.asarray(values, dtype=float), 1)[0]
    return float(slope) * HOUR_S


def growth_steps(values: Sequence[int]) -> int:
    """How many times a series rose from one sample to the next."""
    return sum(1 for a, b in itertools.pairwise(values) if b > a)


def queue_grows(depths: Sequence[int]) -> bool:
    """Whether a depth series climbs: the last quarter's least is above the first quarter's
    greatest, and above QUEUE_FLOOR. A steady full queue (overload, counted as drops) is not."""
    if len(depths) < 4:
        return False
    quarter = max(1, len(depths) // 4)
    return min(depths[-quarter:]) > max(max(depths[:quarter]), QUEUE_FLOOR)


@dataclass(frozen=True, slots=True)
class Verdict:
    """One service's figures over the run, and what failed. `rss_slope_mb_per_h` is the private
    RSS's (what the bound judges), `rss_total_slope_mb_per_h` the whole RSS's, shared memory
    included."""

    rss_slope_mb_per_h: float | None
    peak_rss_mb: float
    max_queue: int
    dropped: int
    fds_start: int
    fds_end: int
    goals_open_max: int
    goals_kept_max: int
    goals_kept_one_server_max: int
    failures: tuple[str, ...]
    rss_total_slope_mb_per_h: float | None = None
    peak_shmem_mb: float = 0.0
    shm_mapped_mb_start: float = 0.0
    shm_mapped_mb_end: float = 0.0
    shm_steps: int = 0

    def to_json(self) -> dict[str, object]:
        slope = self.rss_slope_mb_per_h
        total = self.rss_total_slope_mb_per_h
        return {
            "rss_slope_mb_per_h": None if slope is None else round(slope, 3),
            "rss_total_slope_mb_per_h": None if total is None else round(total, 3),
            "peak_rss_mb": round(self.peak_rss_mb, 1),
            "peak_shmem_mb": round(self.peak_shmem_mb, 1),
            "shm_mapped_mb": [round(self.shm_mapped_mb_start, 1), round(self.shm_mapped_mb_end, 1)],
            "shm_steps": self.shm_steps,
            "max_queue": self.max_queue,
            "dropped": self.dropped,
            "fds_start": self.fds_start,
            "fds_end": self.fds_end,
            "goals_open_max": self.goals_open_max,
            "goals_kept_max": self.goals_kept_max,
            "goals_kept_one_server_max": self.goals_kept_one_server_max,
            "failures": list(self.failures),
        }


def judge(samples: Sequence[Sample], warmup_s: float, max_slope_mb_per_h: float) -> Verdict:
    """Fit after the warm-up; fail on a private RSS slope above the bound, shared-memory
    segments mapped again and again, or a growing queue."""
    if not samples:
        return Verdict(None, 0.0, 0, 0, 0, 0, 0, 0, 0, ("no samples",))
    fitted = [s for s in samples if s.t_s >= warmup_s] or list(samples)
    t = [s.t_s for s in fitted]
    slope = slope_per_hour(t, [s.rss_private / MB for s in fitted])
    total = slope_per_hour(t, [s.rss / MB for s in fitted])
    steps = growth_steps([s.shm_mapped for s in fitted])
    failures: list[str] = []
    if slope is not None and slope > max_slope_mb_per_h:
        failures.append(f"RSS slope {slope:.1f} MB/h > {max_slope_mb_per_h:g} MB/h")
    if steps > SHM_STEPS_ALLOWED:
        failures.append(
            f"shared memory mapped grew {steps} times after the warm-up: "
            f"{fitted[0].shm_mapped / MB:.1f} -> {fitted[-1].shm_mapped / MB:.1f} MB"
        )
    if queue_grows([s.queue_total for s in fitted]):
        failures.append(
            f"queue depth grows: {fitted[0].queue_total} -> {fitted[-1].queue_total} after "
            f"the warm-up"
        )
    return Verdict(
        rss_slope_mb_per_h=slope,
        peak_rss_mb=max(s.rss for s in samples) / MB,
        max_queue=max(s.queue_max for s in samples),
        dropped=samples[-1].dropped,
        fds_start=fitted[0].fds,
        fds_end=samples[-1].fds,
        goals_open_max=max(s.goals_open for s in samples),
        goals_kept_max=max(s.goals_kept for s in samples),
        goals_kept_one_server_max=max(s.goals_kept_most for s in samples),
        failures=tuple(failures),
        rss_total_slope_mb_per_h=total,
        peak_shmem_mb=max(s.rss_shmem for s in samples) / MB,
        shm_mapped_mb_start=fitted[0].shm_mapped / MB,
        shm_mapped_mb_end=samples[-1].shm_mapped / MB,
        shm_steps=steps,
    )
