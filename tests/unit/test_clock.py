"""services.runtime.clock: a peer's clock offset from its status stamps (the largest
`stamp - received` over the window, since transport delay is never negative), warnings when it
crosses the bound, and peer stamps read on this host's clock, never from the future."""

from __future__ import annotations

import random

import pytest

from services.runtime.clock import PeerClocks

KEY = "deixis/demo/pointer/cam0/right"


def feed(clocks: PeerClocks, offset: float, n: int = 30, t0: float = 1000.0) -> list[object]:
    """`n` statuses one second apart from a PC `offset` s ahead, each 0.2-5 ms in transit."""
    rng = random.Random(7)
    notices = []
    for i in range(n):
        sent = t0 + i
        received = sent + rng.uniform(0.0002, 0.005)
        notices.append(clocks.observe("pointer", sent + offset, received, [KEY]))
    return [x for x in notices if x is not None]


@pytest.mark.parametrize("offset", [2.0, -0.5, 0.035, 0.0])
def test_the_offset_is_measured_within_the_smallest_delay(offset: float) -> None:
    clocks = PeerClocks(window_s=30.0, warn_s=0.020)
    feed(clocks, offset)
    measured = clocks.offset("pointer")
    assert measured is not None
    assert offset - 0.001 <= measured <= offset  # too low by the smallest delay, 0.2-1 ms
    assert clocks.publisher(KEY) == "pointer"


def test_a_warning_once_when_over_the_bound_and_a_note_when_back() -> None:
    clocks = PeerClocks(window_s=5.0, warn_s=0.020)
    notices = feed(clocks, 0.050)
    assert len(notices) == 1
    first = notices[0]
    assert first.skewed and "ahead of" in first.text(0.020)  # type: ignore[attr-defined]
    assert feed(clocks, 0.005, t0=1100.0)[-1].skewed is False  # type: ignore[attr-defined]
    assert feed(clocks, 0.010, t0=1200.0) == []  # within bounds: quiet


def test_peer_stamps_read_in_our_clock_and_the_future_is_refused() -> None:
    clocks = PeerClocks(warn_s=0.020)
    now = 5000.0
    # Unknown publisher: its stamp as it is, but never later than its arrival.
    assert clocks.local_stamp(KEY, now - 1.0, now) == now - 1.0
    assert clocks.local_stamp(KEY, now + 0.010, now) == now
    assert clocks.local_stamp(KEY, now + 1.0, now) is None  # a stale point must not look fresh
    feed(clocks, 2.0, t0=now - 30)
    # A point made 1 s ago on a PC 2 s ahead: stamped now + 1, read as 1 s old.
    local = clocks.local_stamp(KEY, now + 1.0, now)
    assert local is not None and abs(local - (now - 1.0)) < 0.006
    # The same PC's fresh point reads as fresh.
    local = clocks.local_stamp(KEY, now + 2.0, now)
    assert local is not None and abs(local - now) < 0.006
    assert clocks.largest_offset() == pytest.approx(2.0, abs=0.001)


def test_old_statuses_leave_the_window() -> None:
    clocks = PeerClocks(window_s=10.0, warn_s=0.020)
    feed(clocks, 1.0, n=5, t0=0.0)
    feed(clocks, 0.0, n=30, t0=100.0)  # the PC's clock was stepped back (NTP)
    measured = clocks.offset("pointer")
    assert measured is not None and abs(measured) < 0.006
