"""Logging setup and the rate-limited bad-input log every service shares."""

from __future__ import annotations

import logging
import sys
import time


def setup_logging(level: str = "INFO", service: str = "deixis") -> None:
    """One line per record on stderr, prefixed with the service name (journald adds the time)."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(
        logging.Formatter(f"%(asctime)s {service} %(levelname)s %(name)s: %(message)s", "%H:%M:%S")
    )
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(level)


#: (kind, key) slots remembered; past this, slots quiet for an interval are forgotten (a peer
#: inventing keys under a wildcard must not grow the table with uptime).
MAX_SLOTS = 1024


class RateLimitedLog:
    """Log a problem once per (kind, key) per interval, with how many were suppressed meanwhile."""

    def __init__(self, logger: logging.Logger, interval_s: float = 10.0) -> None:
        self._logger = logger
        self._interval = interval_s
        self._last: dict[tuple[str, str], float] = {}
        self._suppressed: dict[tuple[str, str], int] = {}

    def warn(self, kind: str, key: str, detail: str, what: str = "bad input") -> bool:
        """Returns True when the record was written."""
        now = time.monotonic()
        slot = (kind, key)
        last = self._last.get(slot)
        if last is not None and now - last < self._interval:
            self._suppressed[slot] = self._suppressed.get(slot, 0) + 1
            return False
        suppressed = self._suppressed.pop(slot, 0)
        if last is None and len(self._last) >= MAX_SLOTS:
            self._forget(now)
        self._last[slot] = now
        more = f" ({suppressed} more since last report)" if suppressed else ""
        self._logger.warning("dropped %s on %s: %s: %s%s", what, key, kind, detail[:500], more)
        return True

    def _forget(self, now: float) -> None:
        """Drop the slots whose interval has passed (their suppressed counts are lost), or the
        oldest half when every slot is recent."""
        old = [s for s, t in self._last.items() if now - t >= self._interval]
        if not old:
            old = sorted(self._last, key=self._last.__getitem__)[: len(self._last) // 2]
        for slot in old:
            del self._last[slot]
            self._suppressed.pop(slot, None)
