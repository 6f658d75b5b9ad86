"""The benchmark's arithmetic: summaries, per-stage counter deltas, time to select."""

from __future__ import annotations

import pytest

from lab.bench.stats import (
    CounterSnapshot,
    Selection,
    floor_summary,
    select_summary,
    shares_of_median,
    stats,
    throughput,
)

PREFIX = "deixis/demo"
FRAME = f"{PREFIX}/camera/cam0/frame"
PEOPLE = f"{PREFIX}/pose/cam0/people"


def test_stats_of_nothing_is_null_not_zero() -> None:
    assert stats([]) == {"median": None, "p99": None, "mean": None, "n": 0}


def test_stats_median_p99_mean() -> None:
    st = stats([float(v) for v in range(1, 101)])
    assert st["median"] == 50.5
    assert st["p99"] == pytest.approx(99.01)
    assert st["mean"] == 50.5
    assert st["n"] == 100


def test_shares_need_every_median() -> None:
    assert shares_of_median({"a": 3.0, "b": 1.0}) == {"a": 0.75, "b": 0.25}
    assert shares_of_median({"a": 3.0, "b": None}) == {}


def _snap(stamp: float, received: int, published: int, dropped: dict[str, int]) -> CounterSnapshot:
    return CounterSnapshot(stamp, {FRAME: received}, {PEOPLE: published}, dropped, {})


def test_throughput_counts_only_the_window() -> None:
    base = _snap(10.0, 100, 90, {FRAME: 10})
    end = _snap(20.0, 400, 290, {FRAME: 110, "no_truth": 2})
    out = throughput(end, base, input_key=FRAME, output_key=PEOPLE, prefix=PREFIX)
    assert out["received"] == 300
    assert out["processed"] == 200
    assert out["rate_hz"] == 20.0
    assert out["window_s"] == 10.0
    assert out["dropped"] == 102
    assert out["dropped_by"] == {"camera/cam0/frame": 100, "no_truth": 2}


def test_throughput_without_a_baseline_counts_from_the_start() -> None:
    end = _snap(20.0, 400, 290, {})
    out = throughput(end, None, input_key=None, output_key=PEOPLE, prefix=PREFIX)
    assert "received" not in out
    assert out["processed"] == 290
    assert out["rate_hz"] is None and out["window_s"] is None


def test_time_to_select_from_the_holding_onset() -> None:
    sel = [
        Selection(1, "bolt_b1", 100.0, "SUCCEEDED", "bolt_b1", 100.5, 100.52),
        Selection(2, "bolt_s1", 200.0, "SUCCEEDED", "bolt_s2", 200.7, 200.75),
        Selection(3, "screwdriver", 300.0, "ABORTED"),
    ]
    out = select_summary(sel, window=15, fps=30.0)
    assert out["gestures"] == 3 and out["selected"] == 2 and out["correct"] == 1
    assert out["not_selected"] == {"ABORTED": 1}
    assert out["decided_s"]["median"] == pytest.approx(0.6)
    assert out["delivered_s"]["median"] == pytest.approx(0.635)
    assert out["window_floor_s"] == pytest.approx(14 / 30, abs=1e-3)


def test_floor_one_way_is_half_the_round_trip() -> None:
    out = floor_summary([0.002, 0.004], payload_bytes=1536356, lost=1)
    assert out["rtt_ms"]["median"] == 3.0
    assert out["one_way_ms"]["median"] == 1.5
    assert out["payload_bytes"] == 1536356 and out["lost"] == 1
