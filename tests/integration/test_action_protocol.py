"""The action protocol over real Zenoh sessions: server and client on two nodes, and a plain
zenoh-python + msgpack client to show any language can drive it."""

from __future__ import annotations

import asyncio
import json
import time
import uuid

import msgpack
import pytest
import zenoh

from schemas import keys
from schemas.action import (
    GoalState,
    GoalStatusArray,
    SelectionFeedback,
    SelectionGoal,
    SelectionResult,
)
from schemas.codec import decode
from services.runtime.actions import ActionClient, ActionServer, GoalAborted, ServerGoal
from services.runtime.node import Node
from tests.helpers.net import Net

pytestmark = pytest.mark.integration

PREFIX = keys.snap_action("demo", "test-strategy")


async def handler(goal: ServerGoal[SelectionGoal, SelectionFeedback]) -> SelectionResult | None:
    """The goal's text says what to do: ok, boom, abort, none, wait."""
    what = goal.goal.text
    if what == "boom":
        raise ValueError("the handler fell over")
    if what == "abort":
        raise GoalAborted("nothing to select")
    if what == "none":
        return None
    if what == "wait":
        for i in range(200):
            goal.publish_feedback(SelectionFeedback(text=f"waiting {i}", samples=i))
            await asyncio.sleep(0.05)
    goal.publish_feedback(SelectionFeedback(text="done"))
    return SelectionResult(
        strategy="test-strategy",
        kind="object",
        target_id="t1",
        target_name="t one",
        stamp=time.time(),
    )


async def pair(net: Net, keep_s: float = 30.0) -> tuple[Node, Node, ActionServer, ActionClient]:  # type: ignore[type-arg]
    settings = net.settings("status_interval_s=0.2")
    a = Node("alpha", settings)
    b = Node("beta", settings)
    server: ActionServer[SelectionGoal, SelectionResult, SelectionFeedback] = ActionServer(
        a,
        PREFIX,
        SelectionGoal,
        SelectionFeedback,
        handler,
        keep_results_s=keep_s,
        status_interval_s=0.2,
    )
    server.start()
    client: ActionClient[SelectionResult, SelectionFeedback] = ActionClient(
        b, PREFIX, SelectionResult, SelectionFeedback, poll_s=1.0
    )
    for _ in range(50):
        if await client.server_alive(0.5):
            break
        await asyncio.sleep(0.1)
    return a, b, server, client


async def close(*nodes: Node) -> None:
    for n in nodes:
        await n.close()


def test_success_feedback_and_results_kept_for_a_while(net: Net, hub: object) -> None:
    async def body() -> None:
        a, b, _, client = await pair(net, keep_s=1.0)
        seen: list[str] = []
        g = await client.send_goal(SelectionGoal(text="ok"))
        g.on_feedback(lambda fb: seen.append(fb.text))
        await g.wait(10)
        assert g.status is GoalState.SUCCEEDED, (g.status, g.reason)
        assert g.result is not None and g.result.target_id == "t1"
        assert g.server == keys.action_alive(PREFIX, a.instance)
        again = await client.result_of(g.goal_id)
        assert again is not None and again.status is GoalState.SUCCEEDED
        await asyncio.sleep(2.0)  # longer than keep_results_s (purged every status interval)
        gone = await client.result_of(g.goal_id)
        assert gone is not None and gone.status is GoalState.UNKNOWN
        w = await client.send_goal(SelectionGoal(text="wait"))
        for _ in range(100):
            if w.feedback is not None:
                break
            await asyncio.sleep(0.05)
        assert w.feedback is not None and w.feedback.text.startswith("waiting")
        await w.cancel()
        await w.wait(5)
        assert w.status is GoalState.CANCELED
        await close(b, a)

    asyncio.run(body())


def test_failures_end_aborted_with_the_reason(net: Net, hub: object) -> None:
    async def body() -> None:
        a, b, _, client = await pair(net)
        outcomes = {}
        for what in ("boom", "abort", "none"):
            g = await client.send_goal(SelectionGoal(text=what))
            await g.wait(10)
            outcomes[what] = (g.status, g.reason)
        assert outcomes["boom"] == (GoalState.ABORTED, "ValueError: the handler fell over")
        assert outcomes["abort"] == (GoalState.ABORTED, "nothing to select")
        assert outcomes["none"] == (GoalState.ABORTED, "the handler ended without a result")
        await close(b, a)

    asyncio.run(body())


def test_cancel_codes_duplicates_and_statuses(net: Net, hub: object) -> None:
    async def body() -> None:
        a, b, _, client = await pair(net)
        statuses: list[GoalStatusArray] = []
        b.subscribe_callback(
            keys.action_key(PREFIX, "status"),
            lambda raw: statuses.append(decode(raw.payload, GoalStatusArray, raw.encoding)),
        )
        assert await client.cancel(str(uuid.uuid4())) == "UNKNOWN_GOAL_ID"
        gid = str(uuid.uuid4())
        g = await client.send_goal(SelectionGoal(text="wait"), goal_id=gid)
        assert g.status is GoalState.ACCEPTED
        dup = await client.send_goal(SelectionGoal(text="ok"), goal_id=gid)
        assert dup.status is GoalState.REJECTED and "duplicate goal id" in dup.reason
        assert await client.cancel(gid) == "NONE"
        await g.wait(5)
        assert g.status is GoalState.CANCELED
        assert await client.cancel(gid) == "GOAL_TERMINATED"
        await asyncio.sleep(0.5)
        seen = [s.status for arr in statuses for s in arr.statuses if s.goal_id == gid]
        for state in (GoalState.EXECUTING, GoalState.CANCELING, GoalState.CANCELED):
            assert state in seen, seen
        await close(b, a)

    asyncio.run(body())


def test_no_server_is_rejected_and_a_vanished_server_is_lost(net: Net, hub: object) -> None:
    async def body() -> None:
        a, b, _, client = await pair(net)
        nobody: ActionClient[SelectionResult, SelectionFeedback] = ActionClient(
            b, keys.snap_action("demo", "nobody"), SelectionResult, SelectionFeedback
        )
        r = await nobody.send_goal(SelectionGoal(), timeout_s=1.0)
        assert r.status is GoalState.REJECTED and "no action server" in r.reason
        g = await client.send_goal(SelectionGoal(text="wait"))
        assert g.status is GoalState.ACCEPTED
        t0 = time.monotonic()
        await a.close()  # the server's node goes away mid-goal, token and all
        await g.wait(5)
        assert g.status is GoalState.LOST, (g.status, g.reason)
        assert time.monotonic() - t0 < 2.0
        await b.close()

    asyncio.run(body())


def test_a_plain_zenoh_client_drives_the_protocol_with_msgpack(net: Net, hub: object) -> None:
    """What a C++ or Rust program would do: msgpack maps in queries, nothing from deixis."""

    async def body() -> None:
        a, b, _, _ = await pair(net)
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("connect/endpoints", json.dumps([net.endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        session = zenoh.open(conf)
        await asyncio.sleep(0.5)

        def query(part: str, request: dict) -> dict:  # type: ignore[type-arg]
            replies = session.get(
                keys.action_key(PREFIX, part), payload=msgpack.packb(request), timeout=5.0
            )
            for reply in replies:
                if reply.ok is not None:
                    return msgpack.unpackb(reply.ok.payload.to_bytes())  # type: ignore[no-any-return]
            raise AssertionError(f"no reply on {part}")

        gid = str(uuid.uuid4())
        ok = await asyncio.to_thread(query, "send_goal", {"goal_id": gid, "goal": {"text": "ok"}})
        assert ok["accepted"] is True and ok["goal_id"] == gid and ok["server"]
        res = await asyncio.to_thread(query, "get_result", {"goal_id": gid, "wait_s": 3.0})
        assert res["status"] == "SUCCEEDED" and res["result"]["target_id"] == "t1"
        bad = await asyncio.to_thread(
            query, "send_goal", {"goal_id": str(uuid.uuid4()), "goal": {"task": "fly", "x": 1}}
        )
        assert bad["accepted"] is False
        assert "deixis.SelectionGoal/1" in bad["reason"] and "task" in bad["reason"], bad
        junk = await asyncio.to_thread(query, "send_goal", {"hello": "world"})
        assert junk["accepted"] is False and "wrong_schema" in junk["reason"]
        unknown = await asyncio.to_thread(query, "cancel_goal", {"goal_id": "no-such-goal"})
        assert unknown["return_code"] == "UNKNOWN_GOAL_ID"
        session.close()
        await close(b, a)

    asyncio.run(body())
