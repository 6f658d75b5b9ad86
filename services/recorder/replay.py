"""Put a recording back on Zenoh: each sample on its key, with its encoding and bytes, on time.

Samples go out in file order at `start + (log_time - first_log_time) / speed` on the monotonic
clock, every one scheduled against that absolute start (a late one does not delay the rest).
`speed=None` goes as fast as Zenoh takes them (publishers then block instead of dropping).
The latest-value keys (camera info, workspace) are also answered to queries with the latest
replayed value, as the camera and the workspace owners answer them live.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import zenoh

from schemas.base import Message
from schemas.codec import DecodeError, decode, parse_encoding
from schemas.registry import BY_NAME
from services.mcaplog.reader import RecordedSample, RecordingError, read_samples, recorded_keys
from services.recorder.record import is_latest_value_key
from services.recorder.restamp import restamp
from services.runtime.node import Node, Publisher, QueryError, QueryHandler, QueryIn

log = logging.getLogger(__name__)

#: The shortest pass of a looping replay (paced): one sample on repeat, ten times a second.
MIN_PASS_S = 0.1


@dataclass(frozen=True, slots=True)
class ReplayOptions:
    speed: float | None = 1.0  # None: as fast as possible
    keys: tuple[str, ...] = ()  # key expressions to replay; empty: all
    loop: bool = False
    restamp: bool = False


@dataclass
class ReplayReport:
    published: int = 0
    skipped: int = 0  # filtered out by the key expressions
    passes: int = 0
    late_max_ms: float = 0.0  # how far behind schedule the latest sample went out
    error: RecordingError | None = None


class Replayer:
    """`run(stop)` on a worker thread while the node's loop runs (it answers the queries)."""

    def __init__(self, node: Node, path: str | Path, options: ReplayOptions) -> None:
        self.node = node
        self.path = Path(path)
        self.options = options
        self.report = ReplayReport()
        self._filters = [zenoh.KeyExpr(k) for k in options.keys]
        self._wanted: dict[str, bool] = {}
        self._publishers: dict[str, Publisher] = {}
        self._latest: dict[str, tuple[bytes, str]] = {}

    def prepare(self) -> int:
        """Declare the publishers (and queryables) of the recording's keys before the first
        sample is due, so no sample waits for a declaration; returns how many (0 when the file
        has no summary: they are then declared at each key's first sample)."""
        found = recorded_keys(self.path) or []
        for key in found:
            if self._wants(key):
                self._publisher(key)
        return len(self._publishers)

    def run(self, stop: threading.Event) -> ReplayReport:
        """Replay until the end (of the last pass) or `stop`; a bad file ends it with `error`."""
        while not stop.is_set():
            self.report.passes += 1
            try:
                self._one_pass(stop)
            except RecordingError as exc:
                self.report.error = exc
                break
            if not self.options.loop or self.report.published == 0:
                break
        return self.report

    def _one_pass(self, stop: threading.Event) -> None:
        speed = self.options.speed
        start_mono = 0.0
        first_log: int | None = None
        last_log = 0
        offset_s = 0.0
        for sample in read_samples(self.path):
            if stop.is_set():
                return
            if not self._wants(sample.key):
                self.report.skipped += 1
                continue
            last_log = sample.log_time_ns
            if first_log is None:
                first_log = sample.log_time_ns
                start_mono = time.monotonic()
                offset_s = time.time() - first_log / 1e9 if self.options.restamp else 0.0
            if speed is not None:
                due = start_mono + (sample.log_time_ns - first_log) / 1e9 / speed
                wait = due - time.monotonic()
                if wait > 0 and stop.wait(wait):
                    return
                late_ms = (time.monotonic() - due) * 1000.0
                self.report.late_max_ms = max(self.report.late_max_ms, late_ms)
            self._publish(sample, offset_s)
        if speed is not None and first_log is not None and self.options.loop:
            # A pass lasts at least MIN_PASS_S: a recording of one instant must not spin.
            span_s = max((last_log - first_log) / 1e9, MIN_PASS_S) / speed
            stop.wait(max(0.0, start_mono + span_s - time.monotonic()))

    def _wants(self, key: str) -> bool:
        known = self._wanted.get(key)
        if known is None:
            if not self._filters:
                known = True
            else:
                try:
                    concrete = zenoh.KeyExpr(key)
                except zenoh.ZError:
                    known = False
                else:
                    known = any(f.intersects(concrete) for f in self._filters)
            self._wanted[key] = known
        return known

    def _publish(self, sample: RecordedSample, offset_s: float) -> None:
        payload = sample.payload
        if offset_s:
            payload = restamp(payload, sample.encoding, offset_s)
        pub = self._publisher(sample.key)
        if is_latest_value_key(sample.key):
            self._latest[sample.key] = (payload, sample.encoding)
        pub.put_raw(payload, sample.encoding)
        self.report.published += 1

    def _publisher(self, key: str) -> Publisher:
        pub = self._publishers.get(key)
        if pub is None:
            pub = self.node.publisher(key, block=self.options.speed is None)
            self._publishers[key] = pub
            if is_latest_value_key(key):
                self.node.queryable(key, self._answerer(key))
        return pub

    def _answerer(self, key: str) -> QueryHandler:
        async def answer(query: QueryIn) -> Message | None:
            found = self._latest.get(key)
            if found is None:
                return None
            payload, encoding = found
            name = parse_encoding(encoding)[1]
            cls = BY_NAME.get(name or "")
            if cls is None:
                raise QueryError(f"recorded {query.key} is not a deixis message ({encoding})")
            try:
                return decode(payload, cls, encoding)
            except DecodeError as exc:
                raise QueryError(f"recorded {key} does not decode: {exc}") from exc

        return answer
