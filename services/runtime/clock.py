"""Other PCs' clocks, measured from their ServiceStatus stamps, so their stamps read in ours.

Every service stamps its status with its own `time.time()` once per `status_interval_s`. The
difference `stamp - received` is that PC's clock offset minus the transport delay; the delay is
never negative, so the largest difference over a window is the best estimate of the offset
(too low by the smallest delay seen: well under a millisecond on a cell's network). A peer's
data stamp then reads as `stamp - offset` on this host.

Freshness is judged on the corrected stamp, and a stamp that still lies in the future (a peer
not measured yet, or one whose clock jumped ahead since) is refused rather than trusted: a stale
point must never look fresh because its PC's clock runs ahead.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field


@dataclass
class _Peer:
    """One instance's recent (received, stamp - received) pairs and what we last said of it."""

    samples: deque[tuple[float, float]] = field(default_factory=deque)
    warned: float | None = None  # the offset we last warned about; None: within bounds


@dataclass(frozen=True)
class Notice:
    """A change worth a log line: a peer's clock crossed the warning bound, either way."""

    instance: str
    offset_s: float
    skewed: bool

    def text(self, warn_s: float) -> str:
        ms = self.offset_s * 1000.0
        if self.skewed:
            ahead = "ahead of" if ms > 0 else "behind"
            return (
                f"clock of {self.instance} is {abs(ms):.1f} ms {ahead} this host's (over "
                f"{warn_s * 1000.0:.0f} ms): its stamps are corrected by the measured offset; "
                "synchronise the cell's clocks (chrony/NTP, or PTP)"
            )
        return f"clock of {self.instance} is back within bounds ({ms:+.1f} ms)"


class PeerClocks:
    """Clock offsets per instance, and the publisher of each data key (from `published`)."""

    def __init__(self, *, window_s: float = 10.0, warn_s: float = 0.020) -> None:
        self.window_s = window_s
        self.warn_s = warn_s
        self._peers: dict[str, _Peer] = {}
        self._publisher: dict[str, str] = {}

    def observe(
        self, instance: str, stamp: float, received: float, published: list[str]
    ) -> Notice | None:
        """One ServiceStatus of `instance`, received at local time `received`; a Notice when its
        offset crossed the warning bound (or moved by more than the bound since the warning)."""
        for key in published:
            self._publisher[key] = instance
        peer = self._peers.setdefault(instance, _Peer())
        peer.samples.append((received, stamp - received))
        while peer.samples and received - peer.samples[0][0] > self.window_s:
            peer.samples.popleft()
        offset = max(d for _, d in peer.samples)
        if abs(offset) > self.warn_s:
            if peer.warned is None or abs(offset - peer.warned) > self.warn_s:
                peer.warned = offset
                return Notice(instance, offset, True)
        elif peer.warned is not None:
            peer.warned = None
            return Notice(instance, offset, False)
        return None

    def offset(self, instance: str) -> float | None:
        """The instance's clock minus ours, seconds; None before its first status."""
        peer = self._peers.get(instance)
        if peer is None or not peer.samples:
            return None
        return max(d for _, d in peer.samples)

    def publisher(self, key: str) -> str | None:
        """The instance whose status last said it publishes `key`."""
        return self._publisher.get(key)

    def largest_offset(self) -> float:
        """The largest |offset| of any peer, seconds (0 with none measured): a status metric."""
        offsets = [abs(o) for o in map(self.offset, self._peers) if o is not None]
        return max(offsets, default=0.0)

    def local_stamp(self, key: str, stamp: float, received: float) -> float | None:
        """`stamp` of a message on `key` in this host's time, never later than its arrival; None
        (refuse it) when it would still lie more than `warn_s` in the future."""
        instance = self.publisher(key)
        offset = self.offset(instance) if instance is not None else None
        local = stamp - (offset or 0.0)
        if local > received + self.warn_s:
            return None
        return min(local, received)
