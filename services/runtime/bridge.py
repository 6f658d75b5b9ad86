"""Zenoh callbacks -> asyncio: bounded queues with an explicit policy and drop counters.

Zenoh has no asyncio API. Its callbacks run on Zenoh's threads, so they only copy the payload
into a bounded inbox and wake the event loop; decoding and validation happen on the loop, where
the queue policy then drops what would be stale anyway. A payload over the key's size limit is
never copied: its length is read from Zenoh's buffer, and only the key and the length reach the
loop, to be counted as `too_large`. When the loop falls behind a flood, the inbox stops taking
samples at its bound and counts the rest as dropped, so memory stays bounded.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import zenoh

from schemas.base import Message
from schemas.codec import DecodeError, decode
from services.runtime.manifest import Policy as Policy  # defined with the manifests

M = TypeVar("M", bound=Message)


@dataclass(frozen=True, slots=True)
class RawSample:
    key: str
    payload: bytes
    encoding: str
    received: float  # time.time() when the callback ran


@dataclass(frozen=True, slots=True)
class Received(Generic[M]):
    key: str
    msg: M
    received: float


T = TypeVar("T")

#: What one subscription may hold between Zenoh's threads and the loop while the loop is behind:
#: 4096 samples is 2 min of a 30 fps stream, far more than any burst that a loop which keeps up
#: ever sees; the byte bound is a few frames' worth of the largest payloads.
INBOX_MAX_ITEMS = 4096
INBOX_MAX_BYTES = 64 * 1024 * 1024
#: Samples handed to the loop per callback, so a backlog does not hold the loop in one go.
INBOX_BATCH = 256


@dataclass(frozen=True, slots=True)
class TooLarge:
    """An oversized payload's key and error: all that crosses to the loop for it."""

    key: str
    err: DecodeError


class Inbox:
    """Zenoh threads -> the loop, bounded: one wake-up per batch rather than per sample.

    `offer` runs on Zenoh's threads and never blocks on the loop. Past `max_items` samples or
    `max_bytes` of payload waiting (one sample is always taken, whatever its size), a sample
    is not copied but counted per key, and `on_overflow(key, n)` reports it on the loop.
    """

    def __init__(
        self,
        loop: asyncio.AbstractEventLoop,
        deliver: Callable[[RawSample | TooLarge], None],
        on_overflow: Callable[[str, int], None],
        max_items: int = INBOX_MAX_ITEMS,
        max_bytes: int = INBOX_MAX_BYTES,
    ) -> None:
        if max_items < 1 or max_bytes < 1:
            raise ValueError("inbox bounds must be >= 1")
        self._loop = loop
        self._deliver = deliver
        self._on_overflow = on_overflow
        self._max_items = max_items
        self._max_bytes = max_bytes
        self._lock = threading.Lock()
        self._items: deque[RawSample | TooLarge] = deque()
        self._bytes = 0
        self._overflow: Counter[str] = Counter()
        self._scheduled = False
        #: The most samples ever waiting at once (the bound's proof in tests).
        self.high_water = 0
        self._loop_gone = False

    def offer(self, sample: zenoh.Sample, limit: int | None) -> bool:
        """Zenoh-thread side; never raises. False once the loop is closed (shutdown)."""
        if self._loop_gone:
            return False
        key = str(sample.key_expr)
        err = too_large(sample.payload, limit)
        size = 0 if err is not None else len(sample.payload)
        with self._lock:
            if self._items and (
                len(self._items) >= self._max_items or self._bytes + size > self._max_bytes
            ):
                self._overflow[key] += 1
                return True  # a drain is scheduled: the queue is not empty
            if err is not None:
                self._items.append(TooLarge(key, err))
            else:
                raw = RawSample(key, sample.payload.to_bytes(), str(sample.encoding), time.time())
                self._items.append(raw)
                self._bytes += size
            self.high_water = max(self.high_water, len(self._items))
            if self._scheduled:
                return True
            self._scheduled = True
        try:
            self._loop.call_soon_threadsafe(self._drain)
        except RuntimeError:  # the loop closed during shutdown
            self._loop_gone = True
            return False
        return True

    def pending(self) -> int:
        return len(self._items)

    def _drain(self) -> None:
        with self._lock:
            batch = [self._items.popleft() for _ in range(min(INBOX_BATCH, len(self._items)))]
            self._bytes -= sum(len(i.payload) for i in batch if isinstance(i, RawSample))
            overflow, self._overflow = self._overflow, Counter()
            more = bool(self._items)
            self._scheduled = more
        if more:
            self._loop.call_soon(self._drain)
        for key, n in overflow.items():
            self._on_overflow(key, n)
        for item in batch:
            self._deliver(item)


class RawQueue(Generic[T]):
    """A bounded queue fed from Zenoh threads. Overflow drops (and counts) per the policy.

    `convert` runs on the loop as each sample arrives, before the policy: a subscription decodes
    and validates there, so every bad message is seen and counted even on a latest-only stream,
    and a bad message never displaces a good one. It returns None for a sample to discard.
    """

    def __init__(
        self,
        loop: asyncio.AbstractEventLoop,
        policy: Policy,
        maxsize: int,
        on_drop: Callable[[str, int], None],
        convert: Callable[[RawSample], T | None],
        limit: int | None = None,
        on_too_large: Callable[[str, DecodeError], None] | None = None,
        on_overflow: Callable[[str, int], None] | None = None,
        inbox_items: int = INBOX_MAX_ITEMS,
        inbox_bytes: int = INBOX_MAX_BYTES,
    ) -> None:
        """`limit`: the largest payload in bytes; a bigger one goes to `on_too_large` (on the
        loop) uncopied. `on_overflow` (default `on_drop`) counts what the full inbox refused."""
        if maxsize < 1:
            raise ValueError("queue size must be >= 1")
        if limit is not None and on_too_large is None:
            raise ValueError("a size limit needs on_too_large to count what it drops")
        self._limit = limit
        self._on_too_large = on_too_large
        self._loop = loop
        self._policy = policy
        self._maxsize = 1 if policy is Policy.LATEST else maxsize
        self._items: deque[tuple[str, T]] = deque()
        self._ready = asyncio.Event()
        self._on_drop = on_drop
        self._convert = convert
        self._closed = False
        self._inbox = Inbox(loop, self._put, on_overflow or on_drop, inbox_items, inbox_bytes)

    @property
    def inbox(self) -> Inbox:
        return self._inbox

    def feed(self, sample: zenoh.Sample) -> None:
        """Zenoh-thread side: copy out of Zenoh into the inbox; never block, never raise."""
        if not self._closed and not self._inbox.offer(sample, self._limit):
            self._closed = True

    def _put(self, raw: RawSample | TooLarge) -> None:
        if self._closed:
            return
        if isinstance(raw, TooLarge):
            assert self._on_too_large is not None
            self._on_too_large(raw.key, raw.err)
            return
        item = self._convert(raw)
        if item is None:
            return
        if len(self._items) >= self._maxsize:
            if self._policy is Policy.LATEST:
                stale_key, _ = self._items.popleft()
                self._on_drop(stale_key, 1)
            else:
                self._on_drop(raw.key, 1)
                return
        self._items.append((raw.key, item))
        self._ready.set()

    async def get(self) -> T:
        while not self._items:
            if self._closed:
                raise StopAsyncIteration
            self._ready.clear()
            await self._ready.wait()
        return self._items.popleft()[1]

    def pending(self) -> int:
        """Samples waiting: validated in the queue plus raw in the inbox."""
        return len(self._items) + self._inbox.pending()

    def close(self) -> None:
        self._closed = True
        self._ready.set()


def too_large(payload: zenoh.ZBytes | None, limit: int | None) -> DecodeError | None:
    """A `too_large` error when `payload` is over `limit` bytes, read without copying it."""
    if payload is None or limit is None:
        return None
    size = len(payload)
    if size <= limit:
        return None
    return DecodeError("too_large", f"{size} bytes, the limit is {limit}")


def decoder(
    cls: type[M],
    on_bad: Callable[[str, DecodeError], None],
    on_ok: Callable[[str], None],
) -> Callable[[RawSample], Received[M] | None]:
    """Decode and validate on arrival: bad ones are reported and become None."""

    def convert(raw: RawSample) -> Received[M] | None:
        try:
            msg = decode(raw.payload, cls, raw.encoding)
        except DecodeError as err:
            on_bad(raw.key, err)
            return None
        on_ok(raw.key)
        return Received(raw.key, msg, raw.received)

    return convert


class Subscription(Generic[M]):
    """`async for item in sub:` yields validated messages; bad ones are reported and skipped."""

    def __init__(
        self,
        queue: RawQueue[Received[M]],
        undeclare: Callable[[], None],
        on_iterate: Callable[[], None] | None = None,
    ) -> None:
        """`on_iterate` runs when an `async for` starts: the owner is now waiting for input."""
        self._queue = queue
        self._undeclare = undeclare
        self._on_iterate = on_iterate

    def __aiter__(self) -> Subscription[M]:
        if self._on_iterate is not None:
            self._on_iterate()
        return self

    async def __anext__(self) -> Received[M]:
        return await self._queue.get()

    async def receive(self) -> Received[M]:
        """The next message, for a wait that is not the service's work (no readiness implied)."""
        return await self._queue.get()

    def close(self) -> None:
        self._undeclare()
        self._queue.close()


class RawSubscription:
    """Undecoded samples, for tools like `deixis echo` that accept any schema."""

    def __init__(self, queue: RawQueue[RawSample], undeclare: Callable[[], None]) -> None:
        self._queue = queue
        self._undeclare = undeclare

    def __aiter__(self) -> RawSubscription:
        return self

    async def __anext__(self) -> RawSample:
        return await self._queue.get()

    def close(self) -> None:
        self._undeclare()
        self._queue.close()


def call_soon(loop: asyncio.AbstractEventLoop, fn: Callable[..., Any], *args: Any) -> bool:
    """Schedule from a Zenoh thread; False once the loop is gone."""
    try:
        loop.call_soon_threadsafe(fn, *args)
        return True
    except RuntimeError:
        return False


async def off_loop(fn: Callable[..., T], *args: Any) -> T:
    """Run slow blocking start-up work (building a simulated scene, opening a device) on a
    daemon thread: the loop keeps serving meanwhile, and a stop that comes first is not held up
    by it (the process exits without joining the thread, as it would for the default executor)."""
    loop = asyncio.get_running_loop()
    done: asyncio.Future[T] = loop.create_future()

    def work() -> None:
        try:
            result = fn(*args)
        except BaseException as exc:  # handed to the awaiting coroutine, re-raised there
            call_soon(loop, _settle, done, None, exc)
        else:
            call_soon(loop, _settle, done, result, None)

    threading.Thread(target=work, name=getattr(fn, "__name__", "off_loop"), daemon=True).start()
    return await done


def _settle(future: asyncio.Future[T], result: T | None, exc: BaseException | None) -> None:
    if future.done():
        return
    if exc is not None:
        future.set_exception(exc)
    else:
        future.set_result(result)  # type: ignore[arg-type]
