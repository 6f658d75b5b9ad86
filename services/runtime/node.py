"""A service's presence on Zenoh: publishers, subscriptions, queryables, gets, liveliness, status.

Everything declared through a Node is undeclared by `Node.close()` in reverse order before the
session closes (a callback subscriber outlives its Python object otherwise). Each declaration is
also noted (`declarations`, one debug log line each) and checked against the service's manifest
when it has one: a key missing from it is a warning and counts in `metrics["manifest_mismatches"]`.
"""

from __future__ import annotations

import asyncio
import logging
import os
import threading
import time
import uuid
import weakref
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

import zenoh

from schemas import keys
from schemas.base import Message
from schemas.codec import DecodeError, blob_layout, decode, encode
from schemas.status import ServiceStatus
from services.runtime.bridge import (
    Inbox,
    Policy,
    RawQueue,
    RawSample,
    RawSubscription,
    Received,
    Subscription,
    TooLarge,
    call_soon,
    decoder,
    too_large,
)
from services.runtime.counters import Counters
from services.runtime.logs import RateLimitedLog
from services.runtime.manifest import Declared, Manifest, Role
from services.runtime.memory import Trimmer
from services.runtime.meters import RateMeter
from services.runtime.session import open_session
from services.runtime.shm import ShmWriter
from services.runtime.staleness import Staleness, describe
from settings import Settings

M = TypeVar("M", bound=Message)
T = TypeVar("T")
log = logging.getLogger(__name__)


class _Undeclarable(Protocol):
    def undeclare(self) -> None: ...


class QueryError(Exception):
    """Raised by a queryable handler to answer with a Zenoh error reply carrying this text."""


@dataclass(frozen=True, slots=True)
class QueryIn:
    """What a queryable handler sees: the key, the selector parameters and the payload."""

    key: str
    parameters: str
    payload: bytes
    encoding: str


QueryHandler = Callable[[QueryIn], Awaitable[Message | None]]


class Publisher:
    """Encodes, validates and puts one message type on one key, counting what it published."""

    def __init__(self, node: Node, key: str, zpub: zenoh.Publisher) -> None:
        self._node = node
        self.key = key
        self._zpub = zpub
        self._typed = False

    def put(self, msg: Message) -> None:
        self._note(type(msg))
        self.put_raw(*encode(msg))

    def put_threadsafe(self, msg: Message) -> None:
        """`put` from a worker thread (a capture thread publishes as soon as it has a frame,
        without waiting for the loop); the note and the count are made on the loop."""
        self.put_raw_threadsafe(*encode(msg), type(msg))

    def put_raw_threadsafe(self, payload: bytes, encoding: str, cls: type[Message]) -> None:
        """An encoded `cls` message from a worker thread (`put_threadsafe` without encoding)."""
        self._send(payload, encoding)
        call_soon(self._node.loop, self._sent_from_thread, cls)

    def _note(self, cls: type[Message]) -> None:
        if not self._typed:  # the message type is known from the first put
            self._typed = True
            self._node.note("publish", self.key, message=cls)

    def _sent_from_thread(self, cls: type[Message]) -> None:
        self._note(cls)
        self._count()

    def put_raw(self, payload: bytes, encoding: str) -> None:
        self._send(payload, encoding)
        self._count()

    def _send(self, payload: bytes, encoding: str) -> None:
        self._zpub.put(self._node.shm.payload(payload), encoding=zenoh.Encoding(encoding))

    def _count(self) -> None:
        self._node.counters.published[self.key] += 1

    def has_subscribers(self) -> bool:
        """Whether a matching subscriber is known (one-shot tools wait for it before a put)."""
        status = self._zpub.matching_status  # a MatchingStatus at run time, a bool in the stubs
        return bool(getattr(status, "matching", status))


class Node:
    """One service instance's Zenoh presence. Create inside a running event loop."""

    def __init__(
        self,
        service: str,
        settings: Settings,
        instance: str | None = None,
        *,
        announce: bool = True,
        session: zenoh.Session | None = None,
        manifest: Manifest | None = None,
    ) -> None:
        """`announce=False` for command-line tools: no liveliness token, no status key, and a
        session that opens without waiting out Zenoh's multicast scouting delay.

        `session`: one already open (the lifecycle opens it, retrying an absent router).
        `manifest`: the service's declared keys, to check every declaration against.
        """
        self.service = keys.chunk(service, "service")
        self.settings = settings
        self.cell = settings.cell
        self.instance = instance or f"{os.uname().nodename.split('.')[0]}-{os.getpid()}"
        self.instance = "".join(c if c.isalnum() or c in "_.-" else "-" for c in self.instance)
        self.loop = asyncio.get_running_loop()
        self._loop_thread = threading.get_ident()  # made on its loop: the counters' writer
        self.counters = Counters()
        self.metrics: dict[str, float] = {}
        #: Rates reported as metrics at each status, so they fall when the events stop.
        self.rates: dict[str, RateMeter] = {}
        self.state = "starting"
        self.detail = ""
        #: The manifest's required streams (`KeyUse.stream`) and the ones silent too long now.
        self.inputs = Staleness(
            settings.health.stale_after_s(settings.camera.fps), settings.health.stale_periods
        )
        self.stale: dict[str, float] = {}
        self.started = time.monotonic()
        self._bad_log = RateLimitedLog(
            logging.getLogger(service), settings.log.bad_input_interval_s
        )
        self._declared: list[_Undeclarable] = []
        self._trimmer = Trimmer(self.loop)
        if announce:  # a service runs for months; a tool's session is over before a trim
            self._trimmer.every()
        self.manifest = manifest
        #: Every distinct declaration so far, in order -> whether the manifest has it.
        self.declarations: dict[Declared, bool] = {}
        self._queries: set[asyncio.Task[None]] = set()
        #: The subscription queues alive now, for their depths in the status metrics.
        self._queues: weakref.WeakSet[RawQueue[Any]] = weakref.WeakSet()
        self.session: zenoh.Session = (
            session if session is not None else open_session(settings.zenoh, tool=not announce)
        )
        self.shm = ShmWriter(settings.zenoh.shared_memory)
        self._closed = False
        self._ready = asyncio.Event()
        self._status_pub = (
            self.publisher(keys.status(self.cell, self.service)) if announce else None
        )
        self._token: zenoh.LivelinessToken | None = None
        if announce:
            alive_key = keys.alive(self.cell, self.service, self.instance)
            self.note("token", alive_key)
            self._token = self.session.liveliness().declare_token(alive_key)

    # --- readiness ------------------------------------------------------------------------------

    def ready(self) -> None:
        """Say the service's keys are declared (systemd READY=1, state "running"); idempotent.

        Called implicitly when the service first waits on a subscription; a service that
        serves without subscribing (the camera) calls it once its publishers are declared.
        """
        if not self._ready.is_set():
            self.state = "running"
            self._ready.set()

    @property
    def is_ready(self) -> bool:
        return self._ready.is_set()

    async def wait_ready(self) -> None:
        await self._ready.wait()

    # --- counting -------------------------------------------------------------------------------

    def reject(self, key: str, err: DecodeError) -> None:
        """A bad message: count it per key and reason, log once per kind and key, move on."""
        self.counters.reject(key, err.kind)
        self._bad_log.warn(err.kind, key, err.detail)
        if err.kind == "too_large":
            self._trimmer.soon()  # what Zenoh reassembled for it goes back to the OS

    def reject_kind(self, key: str, kind: str, detail: str) -> None:
        self.reject(key, DecodeError(kind, detail))

    def drop(self, key: str, count: int = 1) -> None:
        self.counters.dropped[key] += count

    def overflow(self, key: str, count: int) -> None:
        """Samples a full inbox refused (the loop fell behind): dropped, counted and logged."""
        self.drop(key, count)
        self._bad_log.warn(
            "backlog", key, f"{count} sample(s) dropped: the loop is behind", what="input"
        )

    def rate_meter(self, name: str) -> RateMeter:
        """A rate reported as `metrics[name]`, computed at each status (0 once events stop)."""
        return self.rates.setdefault(name, RateMeter())

    def check_inputs(self, now: float | None = None) -> dict[str, float]:
        """running <-> degraded as the required streams go silent and come back (logged once
        each way); the stale ones go into the status."""
        self.stale = self.inputs.stale(now)
        if self.stale and self.state == "running":
            self.state = "degraded"
            log.warning("%s degraded: %s", self.service, describe(self.stale))
        elif not self.stale and self.state == "degraded":
            self.state = "running"
            log.info("%s running again: its inputs flow", self.service)
        return self.stale

    def payload_limit(self, cls: type[Message] | None) -> int:
        """The largest payload taken for `cls`: a frame's size for messages carrying images and
        for raw payloads (JPEGs, anything), `zenoh.max_payload_bytes` for every other message,
        whose fields are numbers, names and short lists."""
        z = self.settings.zenoh
        if cls is None or blob_layout(cls):
            return z.frame_limit(self.settings.camera.width, self.settings.camera.height)
        return z.max_payload_bytes

    # --- declarations ---------------------------------------------------------------------------

    def note(
        self,
        role: Role,
        key: str,
        *,
        message: type[Message] | None = None,
        policy: Policy | None = None,
        queue: int | None = None,
    ) -> bool:
        """Record a declaration once; False when the manifest has no such key (logged, counted)."""
        d = Declared(role, key, None if message is None else message.schema_name, policy, queue)
        known = self.declarations.get(d)
        if known is not None:
            return known
        ok = self.manifest is None or self.manifest.match(d, self.cell, self.settings) is not None
        self.declarations[d] = ok
        log.debug("declared %s", d.to_text())
        if not ok:
            assert self.manifest is not None
            self.metrics["manifest_mismatches"] = self.metrics.get("manifest_mismatches", 0) + 1
            log.warning(
                "%s: %s is not in the %s manifest (services/%s/manifest.py): declare it there",
                self.service,
                d.to_text(),
                self.manifest.service,
                self.manifest.service,
            )
        return ok

    def publisher(self, key: str, *, block: bool = False) -> Publisher:
        """`block=True` for commands that must not be dropped under congestion."""
        self.note("publish", key)
        congestion = zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
        zpub = self.session.declare_publisher(key, congestion_control=congestion)
        self._declared.append(zpub)
        return Publisher(self, key, zpub)

    def subscribe(
        self, key_expr: str, cls: type[M], policy: Policy = Policy.FIFO, maxsize: int = 256
    ) -> Subscription[M]:
        """Validated messages; bad ones are counted, logged and skipped as they arrive."""
        self.note("subscribe", key_expr, message=cls, policy=policy, queue=_size(policy, maxsize))
        self._watch_stream(
            Declared("subscribe", key_expr, cls.schema_name, policy, _size(policy, maxsize))
        )

        received, bad = self._counting(key_expr)
        convert = decoder(cls, bad, received)
        limit = self.payload_limit(cls)
        queue = RawQueue(
            self.loop, policy, maxsize, self.drop, convert, limit, bad, on_overflow=self.overflow
        )
        self._queues.add(queue)
        zsub = self.session.declare_subscriber(key_expr, queue.feed)
        self._declared.append(zsub)
        return Subscription(queue, lambda: self._undeclare(zsub), on_iterate=self.ready)

    def _counting(
        self, key_expr: str
    ) -> tuple[Callable[[str], None], Callable[[str, DecodeError], None]]:
        """What a subscription calls on the loop for a good sample and for a bad one."""

        def received(key: str) -> None:
            self.counters.received[key] += 1
            self.inputs.seen(key_expr)

        def bad(key: str, err: DecodeError) -> None:
            self.counters.received[key] += 1
            self.reject(key, err)

        return received, bad

    def _watch_stream(self, d: Declared) -> None:
        """Watch a subscription for staleness when the manifest marks it a required stream."""
        if self.manifest is None:
            return
        use = self.manifest.match(d, self.cell, self.settings)
        if use is not None and use.stream:
            self.inputs.watch(d.key)

    def subscribe_raw(
        self, key_expr: str, policy: Policy = Policy.FIFO, maxsize: int = 1024
    ) -> RawSubscription:
        self.note("subscribe", key_expr, policy=policy, queue=_size(policy, maxsize))
        limit = self.payload_limit(None)
        queue: RawQueue[RawSample] = RawQueue(
            self.loop, policy, maxsize, self.drop, _as_is, limit, self.reject, self.overflow
        )
        self._queues.add(queue)
        zsub = self.session.declare_subscriber(key_expr, queue.feed)
        self._declared.append(zsub)
        return RawSubscription(queue, lambda: self._undeclare(zsub))

    def subscribe_callback(self, key_expr: str, callback: Callable[[RawSample], None]) -> None:
        """Run `callback` on the loop for every sample, no queue (for small control streams:
        `zenoh.max_payload_bytes` at most, a bigger one is counted too_large)."""
        self.note("subscribe", key_expr)
        limit = self.settings.zenoh.max_payload_bytes

        def deliver(item: RawSample | TooLarge) -> None:
            if isinstance(item, TooLarge):
                self.reject(item.key, item.err)
            else:
                callback(item)

        inbox = Inbox(self.loop, deliver, self.overflow)

        def feed(sample: zenoh.Sample) -> None:
            inbox.offer(sample, limit)

        self._declared.append(self.session.declare_subscriber(key_expr, feed))

    def subscribe_in_thread(
        self, key_expr: str, cls: type[M], handler: Callable[[Received[M]], None]
    ) -> None:
        """Decode, validate and run `handler` on Zenoh's receiving thread, off the loop: for a
        relay whose added latency is what it is judged by (the ROS 2 node), the loop's wake-up
        and queue hop are most of it. The handler must be thread-safe and must not block; the
        counting and any reject go to the loop (the counters' only writer), as does a crash of
        the handler (logged with the key). No queue, so nothing to drop: Zenoh's own delivery
        order per key is kept. It does not make the node ready: its loop-side work does."""
        self.note("subscribe", key_expr, message=cls)
        self._watch_stream(Declared("subscribe", key_expr, cls.schema_name, None, None))
        limit = self.payload_limit(cls)
        received, bad = self._counting(key_expr)

        def feed(sample: zenoh.Sample) -> None:
            key = str(sample.key_expr)
            err = too_large(sample.payload, limit)
            if err is not None:
                call_soon(self.loop, bad, key, err)
                return
            try:
                msg = decode(sample.payload.to_bytes(), cls, str(sample.encoding))
            except DecodeError as exc:
                call_soon(self.loop, bad, key, exc)
                return
            try:
                handler(Received(key, msg, time.time()))
            except Exception:
                log.exception("%s: handling a sample on %s failed", self.service, key)
            call_soon(self.loop, received, key)

        self._declared.append(self.session.declare_subscriber(key_expr, feed))

    def count_published(self, key: str, count: int = 1) -> None:
        """Count a publication from any thread: on the loop at once, from another thread (see
        subscribe_in_thread) through the loop, the counters' only writer."""
        if threading.get_ident() == self._loop_thread:
            self._count_published(key, count)
        else:
            call_soon(self.loop, self._count_published, key, count)

    def _count_published(self, key: str, count: int) -> None:
        self.counters.published[key] += count

    def queryable(self, key_expr: str, handler: QueryHandler) -> None:
        """Answer queries on the loop; the handler returns a message, None (no reply) or raises."""
        self.note("serve", key_expr)
        limit = self.settings.zenoh.max_payload_bytes

        def on_query(query: zenoh.Query) -> None:
            err = too_large(query.payload, limit)
            if err is not None:
                call_soon(self.loop, self._refuse, query, str(query.key_expr), err)
                return
            payload = query.payload.to_bytes() if query.payload is not None else b""
            encoding = str(query.encoding) if query.encoding is not None else ""
            item = QueryIn(str(query.key_expr), str(query.parameters), payload, encoding)
            call_soon(self.loop, self._start_query, query, item, handler)

        qable = self.session.declare_queryable(key_expr, on_query)
        self._declared.append(qable)

    def _refuse(self, query: zenoh.Query, key: str, err: DecodeError) -> None:
        """A request over the size limit: counted, answered with an error, never copied."""
        self.reject(key, err)
        try:
            query.reply_err(f"{err.kind}: {err.detail}".encode())
        finally:
            query.drop()  # type: ignore[no-untyped-call]

    def _start_query(self, query: zenoh.Query, item: QueryIn, handler: QueryHandler) -> None:
        task = self.loop.create_task(self._answer(query, item, handler))
        self._queries.add(task)
        task.add_done_callback(self._queries.discard)

    async def _answer(self, query: zenoh.Query, item: QueryIn, handler: QueryHandler) -> None:
        try:
            reply = await handler(item)
            if reply is not None:
                payload, encoding = encode(reply)
                query.reply(query.key_expr, payload, encoding=zenoh.Encoding(encoding))
        except QueryError as exc:
            query.reply_err(str(exc).encode())
        except DecodeError as exc:
            self.reject(item.key, exc)
            query.reply_err(f"{exc.kind}: {exc.detail}".encode())
        except asyncio.CancelledError:
            query.reply_err(b"service shutting down")
            raise
        except Exception as exc:
            log.exception("queryable %s failed", item.key)
            query.reply_err(f"internal error: {exc}".encode())
        finally:
            query.drop()  # type: ignore[no-untyped-call]

    async def get(
        self,
        selector: str,
        payload: bytes | None = None,
        encoding: str | None = None,
        timeout_s: float = 2.0,
        every_reply: bool = False,
    ) -> list[RawSample]:
        """Query and gather the replies (error replies are skipped); resolves when Zenoh is done.

        Zenoh keeps one reply per key by default; `every_reply` keeps all (to count the
        services that answer on one key)."""
        self.note("query", selector.split("?", 1)[0])
        done: asyncio.Future[list[RawSample]] = self.loop.create_future()
        replies: list[RawSample] = []
        limit = self.payload_limit(None)

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                sample = reply.ok
                big = too_large(sample.payload, limit)
                if big is not None:
                    call_soon(self.loop, self.reject, str(sample.key_expr), big)
                    return
                raw = RawSample(
                    str(sample.key_expr),
                    sample.payload.to_bytes(),
                    str(sample.encoding),
                    time.time(),
                )
                call_soon(self.loop, replies.append, raw)
            else:
                err = reply.err
                text = err.payload.to_bytes().decode(errors="replace") if err else "?"
                call_soon(self.loop, log.debug, "error reply on %s: %s", selector, text)

        def on_done() -> None:
            call_soon(self.loop, _resolve, done, replies)

        kwargs: dict[str, Any] = {"timeout": timeout_s}
        if every_reply:
            kwargs["consolidation"] = zenoh.ConsolidationMode.NONE
        if payload is not None:
            kwargs["payload"] = payload
        if encoding is not None:
            kwargs["encoding"] = zenoh.Encoding(encoding)
        self.session.get(selector, zenoh.handlers.Callback(on_reply, on_done), **kwargs)
        return await asyncio.wait_for(done, timeout_s + 1.0)

    async def get_message(
        self, selector: str, cls: type[M], request: Message | None = None, timeout_s: float = 2.0
    ) -> M | None:
        """First valid reply decoded as `cls`, or None when nobody answered in time."""
        self.note("query", selector.split("?", 1)[0], message=cls)
        payload, encoding = encode(request) if request is not None else (None, None)
        for raw in await self.get(selector, payload, encoding, timeout_s):
            try:
                return decode(raw.payload, cls, raw.encoding)
            except DecodeError as err:
                self.reject(raw.key, err)
        return None

    def liveliness_watch(
        self, key_expr: str, callback: Callable[[str, bool], None], history: bool = True
    ) -> None:
        """callback(key, alive) on the loop for tokens appearing (True) and vanishing (False)."""
        self.note("watch_tokens", key_expr)

        def feed(sample: zenoh.Sample) -> None:
            alive = sample.kind == zenoh.SampleKind.PUT
            call_soon(self.loop, callback, str(sample.key_expr), alive)

        sub = self.session.liveliness().declare_subscriber(key_expr, feed, history=history)
        self._declared.append(sub)

    def liveliness_token(self, key: str) -> _Undeclarable:
        """Declare a liveliness token that lives until `undeclare(token)` or `close()`."""
        self.note("token", key)
        token: _Undeclarable = self.session.liveliness().declare_token(key)
        self._declared.append(token)
        return token

    def undeclare(self, entity: _Undeclarable) -> None:
        """Undeclare one entity this node declared (a token, a publisher) before `close()`."""
        self._undeclare(entity)

    async def alive(self, key_expr: str, timeout_s: float = 1.0) -> list[str]:
        """Keys of the liveliness tokens alive now."""
        self.note("query_tokens", key_expr)
        done: asyncio.Future[None] = self.loop.create_future()
        found: list[str] = []

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                call_soon(self.loop, found.append, str(reply.ok.key_expr))

        def on_done() -> None:
            call_soon(self.loop, _resolve, done, None)

        self.session.liveliness().get(
            key_expr, zenoh.handlers.Callback(on_reply, on_done), timeout=timeout_s
        )
        await asyncio.wait_for(done, timeout_s + 1.0)
        return found

    def _undeclare(self, entity: _Undeclarable) -> None:
        if entity in self._declared:
            self._declared.remove(entity)
            entity.undeclare()

    # --- status ---------------------------------------------------------------------------------

    def queue_depths(self) -> dict[str, float]:
        """The deepest subscription queue and all of them together (a soak watches them grow)."""
        depths = [q.pending() for q in list(self._queues)]
        return {
            "queue_depth_max": float(max(depths, default=0)),
            "queue_depth_total": float(sum(depths)),
        }

    def status(self) -> ServiceStatus:
        c = self.counters
        for name, meter in self.rates.items():
            self.metrics[name] = meter.rate()
        detail = "; ".join(d for d in (describe(self.stale), self.detail) if d)
        return ServiceStatus(
            service=self.service,
            instance=self.instance,
            stamp=time.time(),
            uptime_s=time.monotonic() - self.started,
            state=self.state,
            received=dict(c.received),
            rejected=dict(c.rejected),
            rejected_reasons=dict(c.rejected_reasons),
            dropped=dict(c.dropped),
            published=dict(c.published),
            metrics={**{k: float(v) for k, v in self.metrics.items()}, **self.queue_depths()},
            detail=detail,
            stale={k: round(v, 3) for k, v in self.stale.items()},
        )

    def publish_status(self) -> None:
        if self._status_pub is not None:
            self._status_pub.put(self.status())

    async def publish_status_forever(self) -> None:
        interval = self.settings.status_interval_s
        while True:
            self.publish_status()
            await asyncio.sleep(interval)

    # --- shutdown -------------------------------------------------------------------------------

    async def close(self) -> None:
        """Cancel open queries, undeclare in reverse order, close the session."""
        if self._closed:
            return
        self._closed = True
        self.state = "stopping"
        self._trimmer.cancel()
        for task in list(self._queries):
            task.cancel()
        if self._queries:
            await asyncio.wait(self._queries, timeout=0.5)
        for entity in reversed(self._declared):
            try:
                entity.undeclare()
            except Exception as exc:  # already gone with its session
                log.debug("undeclare failed: %s", exc)
        self._declared.clear()
        if self._token is not None:
            try:
                self._token.undeclare()  # type: ignore[no-untyped-call]
            except Exception as exc:
                log.debug("token undeclare failed: %s", exc)
        self.session.close()  # type: ignore[no-untyped-call]


def _size(policy: Policy, maxsize: int) -> int:
    """A subscription queue's real size (a latest-only queue holds one)."""
    return 1 if policy is Policy.LATEST else maxsize


def _as_is(raw: RawSample) -> RawSample:
    return raw


def _resolve(future: asyncio.Future[T], value: T) -> None:
    if not future.done():
        future.set_result(value)


def new_goal_id() -> str:
    return str(uuid.uuid4())
