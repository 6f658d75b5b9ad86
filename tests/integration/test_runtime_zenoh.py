"""The runtime over real Zenoh sessions on loopback: queues, bad input, queries, liveliness."""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from collections.abc import AsyncIterator

import msgpack
import pytest
import zenoh

from schemas import keys
from schemas.base import Point3
from schemas.codec import encode
from schemas.interaction import Say, Transcript
from schemas.status import ServiceStatus
from services.runtime.bridge import Policy, Received
from services.runtime.node import Node, QueryIn
from tests.helpers.net import Net


def say(text: str) -> Say:
    return Say(text=text, stamp=time.time())


@contextlib.asynccontextmanager
async def _pair(net: Net) -> AsyncIterator[tuple[Node, Node]]:
    """Two nodes on the test's hub, always closed (an open session can hang interpreter exit)."""
    settings = net.settings("status_interval_s=0.2")
    a = Node("alpha", settings)
    b = Node("beta", settings)
    try:
        await asyncio.sleep(0.5)  # let the peers find each other through the hub
        yield a, b
    finally:
        await a.close()  # closing twice is harmless
        await b.close()


async def _collect(sub, n: int, timeout: float = 3.0) -> list:  # type: ignore[no-untyped-def]
    out = []

    async def take() -> None:
        async for item in sub:
            out.append(item)
            if len(out) >= n:
                return

    try:
        await asyncio.wait_for(take(), timeout)
    except TimeoutError:
        pass
    return out


def test_publish_subscribe_fifo_and_bad_input(net: Net, hub: object) -> None:
    async def body() -> None:
        async with _pair(net) as (a, b):
            key = keys.feedback_say("demo")
            sub = b.subscribe(key, Say, Policy.FIFO)
            pub = a.publisher(key)
            await asyncio.sleep(0.3)
            raw = a.session.declare_publisher(key)
            pub.put(say("one"))
            raw.put(b"\xc1 garbage")  # not msgpack
            raw.put(
                encode(Transcript(text="x", stamp=1.0))[0],
                encoding=zenoh.Encoding("application/msgpack;deixis.Transcript/1"),
            )  # wrong schema
            raw.put(msgpack.packb({"text": "nan", "stamp": float("nan")}))  # NaN
            pub.put(say("two"))
            got = await _collect(sub, 2)
            assert [g.msg.text for g in got] == ["one", "two"]
            assert b.counters.rejected[key] == 3
            assert b.counters.rejected_reasons["not_msgpack"] == 1
            assert b.counters.rejected_reasons["wrong_schema"] == 1
            assert b.counters.rejected_reasons["non_finite"] == 1
            assert b.counters.received[key] == 5
            assert a.counters.published[key] == 2
            raw.undeclare()

    asyncio.run(body())


def test_subscribe_in_thread_handles_off_the_loop_and_counts_bad_input_on_it(
    net: Net, hub: object
) -> None:
    """The relay path: good samples reach the handler on a Zenoh thread, not the loop's; bad
    ones are counted as on a queued subscription; a handler that raises is logged, and the
    next sample is handled still; off-loop publications are counted on the loop."""

    async def body() -> None:
        async with _pair(net) as (a, b):
            key = keys.feedback_say("demo")
            loop_thread = threading.get_ident()
            handled: list[tuple[str, int]] = []

            def handler(rx: Received[Say]) -> None:
                handled.append((rx.msg.text, threading.get_ident()))
                if rx.msg.text == "boom":
                    raise RuntimeError("a handler bug")
                b.count_published("relayed/" + rx.key)

            b.subscribe_in_thread(key, Say, handler)
            pub = a.publisher(key)
            await asyncio.sleep(0.3)
            raw = a.session.declare_publisher(key)
            pub.put(say("one"))
            raw.put(b"\xc1 garbage")
            pub.put(say("boom"))
            pub.put(say("two"))
            for _ in range(30):
                await asyncio.sleep(0.1)
                if len(handled) == 3 and b.counters.received[key] == 4:
                    break
            assert [text for text, _ in handled] == ["one", "boom", "two"]
            assert all(thread != loop_thread for _, thread in handled)
            assert b.counters.rejected_reasons["not_msgpack"] == 1
            assert b.counters.received[key] == 4
            assert b.counters.published["relayed/" + key] == 2
            b.count_published("on-loop")  # on the loop: counted at once, no loop turn needed
            assert b.counters.published["on-loop"] == 1
            raw.undeclare()

    asyncio.run(body())


def test_latest_policy_drops_stale_messages_and_counts_them(net: Net, hub: object) -> None:
    async def body() -> None:
        async with _pair(net) as (a, b):
            key = keys.feedback_say("demo")
            sub = b.subscribe(key, Say, Policy.LATEST)
            pub = a.publisher(key)
            await asyncio.sleep(0.3)
            for i in range(20):
                pub.put(say(str(i)))
            await asyncio.sleep(0.5)  # the consumer was not reading: only the newest survives
            got = await _collect(sub, 1, timeout=1.0)
            assert [g.msg.text for g in got] == ["19"]
            assert b.counters.dropped[key] == 19

    asyncio.run(body())


def test_queryable_get_timeout_and_error_reply(net: Net, hub: object) -> None:
    async def body() -> None:
        async with _pair(net) as (a, b):
            key = "deixis/demo/test/echo"

            async def handler(q: QueryIn) -> Say:
                if q.payload == b"fail":
                    from services.runtime.node import QueryError

                    raise QueryError("asked to fail")
                await asyncio.sleep(0.05)  # answered later, from the loop
                return say(q.payload.decode())

            a.queryable(key, handler)
            await asyncio.sleep(0.3)
            reply = await b.get_message(key, Say, None, timeout_s=2.0)
            assert reply is not None and reply.text == ""
            raws = await b.get(key, b"hello", None, timeout_s=2.0)
            assert len(raws) == 1
            assert (await b.get(key, b"fail", None, timeout_s=1.0)) == []
            t0 = time.monotonic()
            assert await b.get("deixis/demo/test/nobody", None, None, timeout_s=0.5) == []
            assert time.monotonic() - t0 < 1.6

    asyncio.run(body())


def test_liveliness_and_status(net: Net, hub: object) -> None:
    async def body() -> None:
        async with _pair(net) as (a, b):
            events: list[tuple[str, bool]] = []
            b.liveliness_watch(
                keys.alive_all("demo", "alpha"), lambda k, alive: events.append((k, alive))
            )
            statuses = b.subscribe(keys.status("demo", "alpha"), ServiceStatus, Policy.FIFO)
            status_task = asyncio.create_task(a.publish_status_forever())
            got = await _collect(statuses, 1)
            assert got and got[0].msg.service == "alpha" and got[0].msg.instance == a.instance
            token = keys.alive("demo", "alpha", a.instance)
            for _ in range(10):  # the token propagates asynchronously after the peers connect
                alive = await b.alive(keys.alive_all("demo"))
                if token in alive:
                    break
                await asyncio.sleep(0.2)
            assert token in alive
            status_task.cancel()
            await a.close()
            await asyncio.sleep(0.5)
            assert (keys.alive("demo", "alpha", a.instance), True) in events
            assert (keys.alive("demo", "alpha", a.instance), False) in events

    asyncio.run(body())


def test_point3_names_its_frame() -> None:
    with pytest.raises(ValueError):
        Point3(frame="", x=0, y=0, z=0)


def test_a_payload_over_the_limit_is_counted_too_large_on_every_receive_path(
    net: Net, hub: object
) -> None:
    """Subscriptions (queued, raw, callback), queryables and query replies all refuse it."""

    async def body() -> None:
        settings = net.settings("zenoh.max_payload_bytes=1000", "zenoh.max_frame_bytes=5000")
        a, b = Node("alpha", settings), Node("beta", settings)
        try:
            await asyncio.sleep(0.5)
            assert b.payload_limit(Say) == 1000
            from schemas.camera import Frame

            assert b.payload_limit(Frame) == b.payload_limit(None) == 5000
            key = keys.feedback_say("demo")
            sub = b.subscribe(key, Say, Policy.FIFO)
            raw_key, cb_key = "deixis/demo/test/raw", "deixis/demo/test/callback"
            raw_sub = b.subscribe_raw(raw_key)
            calls: list[int] = []
            b.subscribe_callback(cb_key, lambda raw: calls.append(len(raw.payload)))
            big = say("x" * 2000)

            async def echo(q: QueryIn) -> Say:
                return big if q.payload == b"big" else say("ok")

            b.queryable("deixis/demo/test/echo", echo)
            await asyncio.sleep(0.3)
            pub = a.publisher(key)
            pub.put(big)
            pub.put(say("small"))
            a.session.put(raw_key, b"\x00" * 6000)
            a.session.put(raw_key, b"\x00" * 10)
            a.session.put(cb_key, b"\x00" * 1001)
            a.session.put(cb_key, b"\x00" * 1000)
            got = await _collect(sub, 1)
            assert [g.msg.text for g in got] == ["small"]
            raws = await _collect(raw_sub, 1)
            assert [len(r.payload) for r in raws] == [10]
            assert await b.get("deixis/demo/test/echo", b"\x00" * 1001) == []  # request too big
            assert len(await a.get("deixis/demo/test/echo", b"small")) == 1
            assert await a.get("deixis/demo/test/echo", b"big") != []  # 2 kB < 5000 for replies
            # Replies are taken up to the frame limit: a querier with a smaller one refuses it.
            small = net.settings("zenoh.max_frame_bytes=1500")
            c = Node("gamma", small, announce=False)
            try:
                await asyncio.sleep(0.3)
                assert await c.get("deixis/demo/test/echo", b"big") == []
                assert c.counters.rejected_reasons["too_large"] == 1
            finally:
                await c.close()
            await asyncio.sleep(0.2)
            assert calls == [1000]
            assert b.counters.rejected[key] == 1 and b.counters.received[key] == 2
            assert b.counters.rejected[raw_key] == 1
            assert b.counters.rejected[cb_key] == 1
            assert b.counters.rejected["deixis/demo/test/echo"] == 1
            assert b.counters.rejected_reasons["too_large"] == 4
        finally:
            await a.close()
            await b.close()

    asyncio.run(body())


def test_a_flood_of_too_large_payloads_trims_the_heap_once_per_delay() -> None:
    """The trim after oversized payloads is coalesced: a flood costs one malloc_trim, not one each."""
    from services.runtime.memory import _TRIM, Trimmer

    async def body() -> int:
        t = Trimmer(asyncio.get_running_loop(), delay_s=0.05)
        for _ in range(100):
            t.soon()
        await asyncio.sleep(0.2)
        t.soon()
        await asyncio.sleep(0.2)
        return t.trims

    assert asyncio.run(body()) == (2 if _TRIM is not None else 0)


def test_the_periodic_trim_runs_every_period_until_cancelled() -> None:
    """A service trims its heap once a period (memory.PERIOD_S), so frame-sized holes left in
    its arenas do not add up to an RSS that climbs for an hour; cancel() stops it."""
    from services.runtime.memory import _TRIM, Trimmer

    async def body() -> tuple[int, int]:
        t = Trimmer(asyncio.get_running_loop())
        t.every(0.05)
        await asyncio.sleep(0.33)
        ran = t.trims
        t.cancel()
        await asyncio.sleep(0.2)
        return ran, t.trims - ran

    ran, after_cancel = asyncio.run(body())
    if _TRIM is None:
        assert ran == 0
    else:
        assert 4 <= ran <= 7 and after_cancel == 0, (ran, after_cancel)


def test_a_loop_that_falls_behind_a_flood_holds_a_bounded_inbox_and_counts_the_rest(
    net: Net, hub: object
) -> None:
    """The Zenoh thread stops copying at the inbox bound; what it refused is counted as dropped
    on the key and logged, and the subscription serves on once the loop catches up."""
    from services.runtime import bridge

    async def body() -> None:
        async with _pair(net) as (a, b):
            key = keys.feedback_say("demo")
            sub = b.subscribe(key, Say, Policy.FIFO, maxsize=100_000)
            pub = a.publisher(key, block=True)  # Zenoh itself must not drop: only the inbox may
            await asyncio.sleep(0.3)
            sent = bridge.INBOX_MAX_ITEMS + 3000
            for i in range(sent):  # the loop is busy here: nothing is drained meanwhile
                pub.put(say(str(i)))
            time.sleep(1.5)  # still blocking the loop while Zenoh delivers
            (queue,) = list(b._queues)
            assert queue.inbox.high_water == bridge.INBOX_MAX_ITEMS
            got = await _collect(sub, bridge.INBOX_MAX_ITEMS, timeout=10.0)
            assert [g.msg.text for g in got[:2]] == ["0", "1"]  # the oldest are kept, in order
            assert len(got) == bridge.INBOX_MAX_ITEMS
            assert b.counters.dropped[key] == sent - bridge.INBOX_MAX_ITEMS
            assert b.counters.received[key] == bridge.INBOX_MAX_ITEMS
            pub.put(say("after"))
            assert [g.msg.text for g in await _collect(sub, 1)] == ["after"]
            assert queue.pending() == 0

    asyncio.run(body())


def test_the_inbox_byte_bound_refuses_uncopied_and_always_takes_one(net: Net, hub: object) -> None:
    """Past the byte bound a sample is counted, not copied; an empty inbox takes any sample."""
    from services.runtime.bridge import RawQueue, RawSample

    async def body() -> None:
        loop = asyncio.get_running_loop()
        settings = net.settings()
        a = Node("alpha", settings, announce=False)
        dropped: list[tuple[str, int]] = []
        queue: RawQueue[RawSample] = RawQueue(
            loop,
            Policy.FIFO,
            100,
            lambda k, n: dropped.append((k, n)),
            lambda raw: raw,
            inbox_bytes=25_000,
        )
        zsub = a.session.declare_subscriber("deixis/demo/test/bytes", queue.feed)
        try:
            await asyncio.sleep(0.5)
            for size in (30_000, 10, 20_000, 10):  # the first is over the bound but alone
                a.session.put("deixis/demo/test/bytes", b"\x00" * size)
            time.sleep(1.0)  # the loop is blocked: all four wait for the drain
            assert queue.inbox.pending() == 1 and queue.inbox.high_water == 1
            await asyncio.sleep(0.3)
            a.session.put("deixis/demo/test/bytes", b"\x00" * 20_000)
            a.session.put("deixis/demo/test/bytes", b"\x00" * 10)
            await asyncio.sleep(0.5)
            sizes = [len((await queue.get()).payload) for _ in range(queue.pending())]
            assert sizes == [30_000, 20_000, 10]
            assert sum(n for _, n in dropped) == 3
        finally:
            zsub.undeclare()
            queue.close()
            await a.close()

    asyncio.run(body())
