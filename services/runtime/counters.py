"""Per-key counters behind ServiceStatus: received, rejected (by key and reason), dropped, published."""

from __future__ import annotations

#: Distinct keys one table holds; later new keys count under OTHER_KEY. A wildcard
#: subscription sees whatever keys a peer invents, and a long-running service must not grow a
#: table (or its status message) with each one.
MAX_KEYS = 256
OTHER_KEY = "(other keys)"


class KeyCounts(dict[str, int]):
    """A count per key that reads 0 for a key not seen and holds at most `limit` keys."""

    def __init__(self, limit: int = MAX_KEYS) -> None:
        super().__init__()
        self.limit = limit

    def __missing__(self, key: str) -> int:
        return 0

    def __setitem__(self, key: str, value: int) -> None:
        if key not in self and len(self) >= self.limit:
            # an unseen key's new value is its increment: add that to the shared slot
            key, value = OTHER_KEY, self.get(OTHER_KEY, 0) + value
        super().__setitem__(key, value)


class Counters:
    """Plain counters; the event loop is the only writer, so no locking is needed."""

    def __init__(self, limit: int = MAX_KEYS) -> None:
        self.received = KeyCounts(limit)
        self.rejected = KeyCounts(limit)
        self.rejected_reasons = KeyCounts(limit)
        self.dropped = KeyCounts(limit)
        self.published = KeyCounts(limit)

    def reject(self, key: str, kind: str) -> None:
        self.rejected[key] += 1
        self.rejected_reasons[kind] += 1

    def total(self, name: str) -> int:
        table: dict[str, int] = getattr(self, name)
        return sum(table.values())
