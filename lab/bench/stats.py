"""The arithmetic of `deixis bench`: summaries, counter deltas, time-to-select. Pure, no I/O.

An empty sample has no statistics (None, JSON null): a missing figure must not read as zero.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


def stats(values: Iterable[float], digits: int = 3) -> dict[str, float | int | None]:
    """Median, 99th percentile (numpy's linear interpolation), mean and count."""
    arr = np.asarray(list(values), dtype=float)
    if arr.size == 0:
        return {"median": None, "p99": None, "mean": None, "n": 0}
    return {
        "median": round(float(np.median(arr)), digits),
        "p99": round(float(np.percentile(arr, 99)), digits),
        "mean": round(float(arr.mean()), digits),
        "n": int(arr.size),
    }


def shares_of_median(parts: Mapping[str, float | int | None]) -> dict[str, float]:
    """Each hop's median as a share of their sum (empty when a median is missing)."""
    values = {k: float(v) for k, v in parts.items() if v is not None}
    whole = sum(values.values())
    if len(values) != len(parts) or whole <= 0:
        return {}
    return {k: round(v / whole, 3) for k, v in values.items()}


def short_key(key: str, prefix: str) -> str:
    """`camera/cam0/frame` from `deixis/demo/camera/cam0/frame`; other names stay as they are."""
    return key[len(prefix) + 1 :] if key.startswith(prefix + "/") else key


def delta(end: Mapping[str, float], base: Mapping[str, float] | None) -> dict[str, int]:
    """Counter increase per name between two snapshots of one service (base None: since start)."""
    start = base or {}
    return {k: int(v - start.get(k, 0)) for k, v in end.items() if int(v - start.get(k, 0))}


@dataclass(frozen=True, slots=True)
class CounterSnapshot:
    """The cumulative counters of one ServiceStatus, as `throughput` needs them."""

    stamp: float
    received: Mapping[str, int]
    published: Mapping[str, int]
    dropped: Mapping[str, int]
    rejected: Mapping[str, int]


def throughput(
    end: CounterSnapshot,
    base: CounterSnapshot | None,
    *,
    input_key: str | None,
    output_key: str,
    prefix: str,
) -> dict[str, Any]:
    """One stage over [base, end]: what came in, what it turned out, what it dropped and why.

    `processed` counts publications on `output_key`: one per frame the stage finished (the
    camera's frames, pose's People2D, one PointedPoint per hand per People2D the pointer
    paired). `rate_hz` is that over the time between the two status stamps.
    """
    window = end.stamp - base.stamp if base is not None else None
    published = delta(end.published, base.published if base else None)
    dropped = delta(end.dropped, base.dropped if base else None)
    rejected = delta(end.rejected, base.rejected if base else None)
    processed = published.get(output_key, 0)
    out: dict[str, Any] = {
        "window_s": round(window, 3) if window is not None else None,
        "processed": processed,
        "rate_hz": round(processed / window, 2) if window else None,
        "dropped": sum(dropped.values()),
        "dropped_by": {short_key(k, prefix): v for k, v in sorted(dropped.items())},
        "rejected": sum(rejected.values()),
    }
    if input_key is not None:
        received = delta(end.received, base.received if base else None)
        out = {"received": received.get(input_key, 0), **out}
    return out


@dataclass(frozen=True, slots=True)
class Selection:
    """One stable gesture of the run and what the gesture-pick goal sent for it returned.

    `holding_stamp` is the capture stamp of the gesture's first frame whose SimTruth phase is
    "holding"; `decided_stamp` is the SelectionResult's stamp (the snap's decision);
    `delivered_at` is when the result reached the benchmark. One host clock for all three.
    """

    gesture: int
    target: str
    holding_stamp: float
    status: str
    selected: str | None = None
    decided_stamp: float | None = None
    delivered_at: float | None = None


def select_summary(selections: Sequence[Selection], window: int, fps: float) -> dict[str, Any]:
    """Time to select over the run's gestures: decided and delivered, from the holding onset.

    Only SUCCEEDED goals have times; `window_floor_s` = (N - 1) / fps is the least any run
    can reach: N points from frames captured at or after the onset.
    """
    done = [s for s in selections if s.status == "SUCCEEDED" and s.decided_stamp is not None]
    return {
        "gestures": len(selections),
        "selected": len(done),
        "correct": sum(1 for s in done if s.selected == s.target),
        "not_selected": {
            status: sum(1 for s in selections if s.status == status)
            for status in sorted({s.status for s in selections} - {"SUCCEEDED"})
        },
        "decided_s": stats(
            [s.decided_stamp - s.holding_stamp for s in done if s.decided_stamp is not None]
        ),
        "delivered_s": stats(
            [s.delivered_at - s.holding_stamp for s in done if s.delivered_at is not None]
        ),
        "window_floor_s": round((window - 1) / fps, 3) if fps > 0 else None,
    }


def floor_summary(rtt_s: Sequence[float], payload_bytes: int, lost: int) -> dict[str, Any]:
    """The raw Zenoh ping-pong: round trip and its half (one transfer of the payload), in ms."""
    rtt_ms = [r * 1000.0 for r in rtt_s]
    return {
        "payload_bytes": payload_bytes,
        "rtt_ms": stats(rtt_ms),
        "one_way_ms": stats([r / 2.0 for r in rtt_ms]),
        "lost": lost,
    }
