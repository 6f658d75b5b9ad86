"""Record Zenoh samples to MCAP without ever slowing the cell down.

Zenoh's callback only copies the sample and offers it to a queue bounded in bytes; one writer
thread drains the queue into `services.mcaplog`. A full queue (a disk slower than the cell)
drops the sample and counts it; nothing waits on the writer. Liveliness tokens are not samples
(and `**` never matches an `@` chunk such as `@alive`): they are not recorded.

At start the recorder also asks the cell's latest-value queryables (camera info, workspace) for
their current answer, so a recording started on a running cell holds them too: a service that
joins a replay asks for them at start, and replay answers from the recording.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter, deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from schemas import keys
from services.mcaplog.writer import Compression, McapLogWriter

log = logging.getLogger(__name__)

#: Bytes of samples waiting for the writer before new ones are dropped (~10 s of 30 fps RGB-D).
QUEUE_BYTES = 512 * 1024 * 1024
#: Write lags kept for the summary (about an hour of a cell's samples at 30 fps).
LAG_SAMPLES = 1_000_000
#: How long the start-up queries for latest values wait for answers.
QUERY_TIMEOUT_S = 1.0


def default_keyexprs(cell: str) -> list[str]:
    """Every key of the cell."""
    return [f"{keys.cell_prefix(cell)}/**"]


def latest_value_keys(cell: str) -> list[str]:
    """Keys whose current value the services also answer to queries (late joiners ask them)."""
    prefix = keys.cell_prefix(cell)
    return [f"{prefix}/camera/*/info", keys.workspace(cell)]


def is_latest_value_key(key: str) -> bool:
    """Whether a concrete key is one of the latest-value keys of any cell."""
    parts = key.split("/")
    if len(parts) == 5 and parts[0] == keys.ROOT and parts[2] == "camera":
        return parts[4] == "info"
    return len(parts) == 3 and parts[0] == keys.ROOT and parts[2] == "workspace"


@dataclass(frozen=True, slots=True)
class Progress:
    seconds: float
    messages: int
    payload_bytes: int
    file_bytes: int
    dropped: int
    queue_max: int  # samples waiting for the writer, at most
    queue_max_bytes: int


@dataclass
class _Queue:
    """A deque bounded in bytes, fed from Zenoh threads, drained by the writer thread."""

    limit: int
    items: deque[tuple[str, str, bytes, int]] = field(default_factory=deque)
    size: int = 0
    dropped: int = 0
    max_len: int = 0
    max_size: int = 0
    closed: bool = False
    cond: threading.Condition = field(default_factory=threading.Condition)

    def offer(self, item: tuple[str, str, bytes, int]) -> None:
        with self.cond:
            if self.closed or self.size + len(item[2]) > self.limit:
                self.dropped += 1
                return
            self.items.append(item)
            self.size += len(item[2])
            self.max_len = max(self.max_len, len(self.items))
            self.max_size = max(self.max_size, self.size)
            self.cond.notify()

    def take(self) -> tuple[str, str, bytes, int] | None:
        """The next item; None once closed and drained."""
        with self.cond:
            while not self.items:
                if self.closed:
                    return None
                self.cond.wait()
            item = self.items.popleft()
            self.size -= len(item[2])
            return item

    def close(self) -> None:
        with self.cond:
            self.closed = True
            self.cond.notify_all()


class Recorder:
    """`start()`, then `progress()` while it runs, then `stop()` to finish the file."""

    def __init__(
        self,
        session: zenoh.Session,
        path: str | Path,
        keyexprs: list[str],
        *,
        query_keys: list[str] | None = None,
        compression: Compression = "zstd",
        queue_bytes: int = QUEUE_BYTES,
    ) -> None:
        self.session = session
        self.path = Path(path)
        self.keyexprs = list(keyexprs)
        self.query_keys = list(query_keys or [])
        self.compression: Compression = compression
        self.per_key: Counter[str] = Counter()
        self.error: str | None = None
        #: Per written sample: receive to written (in the open chunk), ms; the first LAG_SAMPLES.
        self.lag_ms: list[float] = []
        self._queue = _Queue(queue_bytes)
        self._writer: McapLogWriter | None = None
        self._thread: threading.Thread | None = None
        self._subs: list[Any] = []
        self._started = 0.0
        self._written = 0
        self._payload = 0
        self._file_bytes = 0

    def start(self) -> None:
        """Open the file, start the writer thread, subscribe, ask the latest values."""
        self._writer = McapLogWriter(self.path, self.compression)
        self._started = time.monotonic()
        self._thread = threading.Thread(target=self._write_all, name="mcap-writer", daemon=True)
        self._thread.start()
        for keyexpr in self.keyexprs:
            self._subs.append(self.session.declare_subscriber(keyexpr, self._on_sample))
        for keyexpr in self.query_keys:
            self.session.get(keyexpr, self._on_reply, timeout=QUERY_TIMEOUT_S)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        """Zenoh thread: copy, stamp, offer; never blocks."""
        if sample.kind != zenoh.SampleKind.PUT:
            return  # a delete carries no payload to replay
        key = str(sample.key_expr)
        if "@" in key:
            return  # liveliness and admin space: not samples of the cell
        item = (key, str(sample.encoding), sample.payload.to_bytes(), time.time_ns())
        self._queue.offer(item)

    def _on_reply(self, reply: zenoh.Reply) -> None:
        if reply.ok is not None:
            self._on_sample(reply.ok)

    def _write_all(self) -> None:
        writer = self._writer
        assert writer is not None
        while (item := self._queue.take()) is not None:
            key, encoding, payload, log_ns = item
            if self.error is not None:
                self._queue.dropped += 1
                continue
            try:
                writer.write(key, encoding, payload, log_ns)
            except Exception as exc:  # a full disk, a vanished directory: say so, drop the rest
                self.error = f"cannot write {self.path}: {exc}"
                log.error("%s", self.error)
                self._queue.dropped += 1
                continue
            self.per_key[key] += 1
            if len(self.lag_ms) < LAG_SAMPLES:
                self.lag_ms.append((time.time_ns() - log_ns) / 1e6)
            self._written = writer.messages
            self._payload = writer.payload_bytes
            self._file_bytes = writer.bytes_written()

    def progress(self) -> Progress:
        q = self._queue
        return Progress(
            seconds=time.monotonic() - self._started,
            messages=self._written,
            payload_bytes=self._payload,
            file_bytes=self._file_bytes,
            dropped=q.dropped,
            queue_max=q.max_len,
            queue_max_bytes=q.max_size,
        )

    def stop(self) -> Progress:
        """Stop subscribing, write what is queued, finish the file (summary and indexes)."""
        for sub in self._subs:
            try:
                sub.undeclare()
            except Exception as exc:  # the session already closed
                log.debug("undeclare failed: %s", exc)
        self._subs.clear()
        self._queue.close()
        if self._thread is not None:
            self._thread.join()
        if self._writer is not None:
            try:
                self._writer.close()
            except Exception as exc:
                self.error = self.error or f"cannot finish {self.path}: {exc}"
        done = self.progress()
        self._file_bytes = self.path.stat().st_size if self.path.exists() else 0
        return Progress(
            done.seconds,
            done.messages,
            done.payload_bytes,
            self._file_bytes,
            done.dropped,
            done.queue_max,
            done.queue_max_bytes,
        )
