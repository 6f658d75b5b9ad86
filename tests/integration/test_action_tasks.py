"""Strategies and the orchestrator as real processes over real Zenoh, fed by a fake cell.

Processes (one set for the module): snap hosting the speech strategies and gesture-place,
a second snap hosting gesture-pick alone (so it can be killed mid-goal), the orchestrator.
The test process plays camera + pose + pointer + detector (tests/helpers/cellfeed.py).
"""

from __future__ import annotations

import asyncio
import signal
import subprocess
import time
import uuid
from collections.abc import Awaitable, Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import msgpack
import pytest

from schemas import keys
from schemas.action import (
    GoalResponse,
    GoalState,
    TaskFeedback,
    TaskGoal,
    TaskResult,
)
from schemas.codec import decode
from schemas.pointer import PointingConfirmation
from schemas.status import ServiceStatus
from services.runtime.actions import ActionClient
from services.runtime.node import Node
from services.runtime.session import open_hub
from tests.helpers.cellfeed import CELL, FakeCell
from tests.helpers.net import Net, free_port
from tests.helpers.paths import ROOT
from tests.helpers.processes import deixis_cmd

pytestmark = pytest.mark.integration

FUSION_LAYOUT = [
    ("bolt_a", "small bolt", "small_bolt", 0.30, 0.30),
    ("bolt_b", "small bolt", "small_bolt", 0.38, 0.30),
    ("driver", "screwdriver", "screwdriver", 0.34, 0.36),
]


@dataclass
class Cell:
    net: Net
    procs: dict[str, subprocess.Popen[str]]


def _start(net: Net, logs: Path, name: str, *extra: str) -> subprocess.Popen[str]:
    """A service process; its output goes to a file pytest keeps for a failed run."""
    with open(logs / f"{name}.log", "w") as log:
        return subprocess.Popen(
            deixis_cmd("run", *extra, "--set", "status_interval_s=0.3"),
            cwd=ROOT,
            env=net.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            text=True,
            stdin=subprocess.DEVNULL,
        )


@pytest.fixture(scope="module")
def cell(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cell]:
    net = Net(free_port())
    logs = tmp_path_factory.mktemp("services")
    hub = open_hub(net.settings().zenoh)
    procs = {
        "snap": _start(
            net,
            logs,
            "snap",
            "snap",
            "--set",
            'snap.strategies=["speech-object","speech-location","gesture-place"]',
        ),
        # A second snap process serves gesture-pick: a second instance needs its own name.
        "gesture": _start(
            net,
            logs,
            "gesture",
            *("snap", "--name", "snap-gesture", "--set", 'snap.strategies=["gesture-pick"]'),
        ),
        "orchestrator": _start(
            net,
            logs,
            "orchestrator",
            "orchestrator",
            "--set",
            "pointer.online_correction.enabled=true",  # it confirms gesture picks
        ),
    }
    try:
        yield Cell(net, procs)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        hub.close()


Body = Callable[[FakeCell, ActionClient[TaskResult, TaskFeedback]], Awaitable[None]]


def run(cell: Cell, body: Body) -> None:
    async def main() -> None:
        node = Node("tester", cell.net.settings(), announce=False)
        feed = FakeCell(node)
        feed.start()
        client: ActionClient[TaskResult, TaskFeedback] = ActionClient(
            node, keys.orchestrator_action(CELL), TaskResult, TaskFeedback, poll_s=1.0
        )
        try:
            await _ready(node, client)
            await body(feed, client)
        finally:
            await feed.stop()
            await node.close()

    asyncio.run(main())


async def _ready(node: Node, client: ActionClient[TaskResult, TaskFeedback]) -> None:
    """Every strategy server and the orchestrator hold their tokens (startup under load)."""
    want = [keys.snap_action(CELL, n) for n in ("speech-object", "gesture-pick", "gesture-place")]
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        found = [bool(await node.alive(f"{p}/_action/alive/*", 0.5)) for p in want]
        if all(found) and await client.server_alive(0.5):
            await asyncio.sleep(0.3)
            return
        await asyncio.sleep(0.2)
    raise AssertionError("services did not come up in 60 s")


async def until(predicate: Callable[[], bool], timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        await asyncio.sleep(0.05)
    return predicate()


def test_race_won_by_speech_and_the_gesture_goal_reaches_canceled(cell: Cell) -> None:
    async def body(feed: FakeCell, client: ActionClient[TaskResult, TaskFeedback]) -> None:
        g = await client.send_goal(TaskGoal(task="pick", timeout_s=20))
        assert g.status is GoalState.ACCEPTED, g.reason
        await asyncio.sleep(0.5)
        feed.say("pick the big bolt")
        await g.wait(15)
        assert g.status is GoalState.SUCCEEDED, g.reason
        assert g.result is not None
        assert (g.result.target_id, g.result.strategy) == ("bolt_b1", "speech-object")
        assert g.result.command is not None and g.result.command.action == "pick"
        assert await until(lambda: any(c.task_id == g.goal_id for c in feed.record.commands))
        assert await until(lambda: "Picking the big bolt." in feed.record.says)
        assert await until(
            lambda: any(
                states[-1] is GoalState.CANCELED
                for states in feed.record.states("gesture-pick").values()
            )
        ), feed.record.states("gesture-pick")

    run(cell, body)


def test_race_won_by_gesture_and_speech_is_canceled(cell: Cell) -> None:
    async def body(feed: FakeCell, client: ActionClient[TaskResult, TaskFeedback]) -> None:
        feed.aim = (0.48, 0.22)
        g = await client.send_goal(TaskGoal(task="pick", timeout_s=20))
        await g.wait(15)
        assert g.status is GoalState.SUCCEEDED, g.reason
        assert g.result is not None
        assert (g.result.target_id, g.result.strategy) == ("bolt_s2", "gesture-pick")
        assert g.result.time_to_select_s < 5.0
        assert await until(
            lambda: any(
                states[-1] is GoalState.CANCELED
                for states in feed.record.states("speech-object").values()
            )
        )

    run(cell, body)


def test_a_commanded_gesture_pick_confirms_the_pointing_for_the_online_correction(
    cell: Cell,
) -> None:
    async def body(feed: FakeCell, client: ActionClient[TaskResult, TaskFeedback]) -> None:
        got: list[PointingConfirmation] = []
        sub = feed.node.subscribe(keys.pointer_confirm(CELL, "cam0"), PointingConfirmation)

        async def collect() -> None:
            async for item in sub:
                got.append(item.msg)

        task = asyncio.create_task(collect())
        await asyncio.sleep(0.3)
        feed.aim = (0.48, 0.22)
        g = await client.send_goal(TaskGoal(task="pick", timeout_s=20))
        await g.wait(15)
        assert g.status is GoalState.SUCCEEDED, g.reason
        assert g.result is not None and g.result.strategy == "gesture-pick"
        try:
            assert await until(lambda: any(c.task_id == g.goal_id for c in got))
        finally:
            task.cancel()
        c = next(c for c in got if c.task_id == g.goal_id)
        assert c.source == "grasp" and c.camera_id == "cam0"
        assert (c.target.x, c.target.y) == pytest.approx((0.49, 0.215), abs=0.01)  # bolt_s2
        assert abs(c.gesture_point.x - 0.48) < 0.02 and abs(c.gesture_point.y - 0.22) < 0.02

    run(cell, body)


def test_spoken_group_starts_a_gesture_pick_within_the_group(cell: Cell) -> None:
    async def body(feed: FakeCell, client: ActionClient[TaskResult, TaskFeedback]) -> None:
        # The big bolt is nearer the pointing than either small bolt, but a small bolt was asked.
        feed.aim = (0.29, 0.31)
        commands = len(feed.record.commands)
        # The first thing this test does is speak: wait for the new feed's transcript publisher
        # to match, and for points at the new aim to flow, as the other spoken tests do.
        assert await until(feed.can_be_heard, 10)
        await asyncio.sleep(0.5)
        feed.say("Pick the small bolt.")
        assert await until(lambda: len(feed.record.commands) > commands, 15)
        cmd = feed.record.commands[-1]
        assert (cmd.action, cmd.target_id, cmd.strategy) == ("pick", "bolt_s1", "gesture-pick")
        assert "Which small bolt? Point at it." in feed.record.says
        final = [s[-1] for s in feed.record.states("gesture-pick").values()]
        assert GoalState.SUCCEEDED in final and GoalState.CANCELED in final, final
        result = await client.result_of(cmd.task_id)
        assert result is not None and result.status is GoalState.SUCCEEDED

    run(cell, body)


def test_fusion_resolves_a_spoken_category_with_an_ambiguous_gesture(cell: Cell) -> None:
    async def body(feed: FakeCell, client: ActionClient[TaskResult, TaskFeedback]) -> None:
        feed.layout = FUSION_LAYOUT
        feed.aim = (0.35, 0.325)  # screwdriver 3.6 cm, bolt_b 3.9 cm, bolt_a 5.6 cm
        await asyncio.sleep(1.5)  # the standard layout's detections go stale
        g = await client.send_goal(TaskGoal(task="pick", criterion="fusion", timeout_s=20))
        await asyncio.sleep(0.3)
        feed.say("the bolt")
        await g.wait(15)
        assert g.status is GoalState.SUCCEEDED, g.reason
        assert g.result is not None
        assert (g.result.target_id, g.result.strategy) == ("bolt_b", "fusion")
        assert g.result.strategies == ["speech-object", "gesture-pick"]

    run(cell, body)


def test_fusion_asks_again_when_speech_and_gesture_disagree(cell: Cell) -> None:
    async def body(feed: FakeCell, client: ActionClient[TaskResult, TaskFeedback]) -> None:
        feed.aim = (0.31, 0.22)  # at bolt_s1
        await asyncio.sleep(1.2)
        g = await client.send_goal(TaskGoal(task="pick", criterion="fusion", timeout_s=25))
        await asyncio.sleep(0.3)
        feed.say("the screwdriver")
        asked = "I heard the screwdriver but you pointed at the small bolt. Please say it again."
        assert await until(lambda: asked in feed.record.says, 10), feed.record.says
        await asyncio.sleep(0.2)
        feed.say("the small bolt")
        await g.wait(15)
        assert g.status is GoalState.SUCCEEDED, g.reason
        assert g.result is not None and g.result.target_id == "bolt_s1"

    run(cell, body)


def test_a_task_nobody_answers_times_out_aborted_and_says_so(cell: Cell) -> None:
    async def body(feed: FakeCell, client: ActionClient[TaskResult, TaskFeedback]) -> None:
        g = await client.send_goal(TaskGoal(task="pick", timeout_s=2.0))
        await g.wait(10)
        assert g.status is GoalState.ABORTED
        assert g.reason.startswith("timed out"), g.reason
        assert "gesture-pick: no pointing" in g.reason, g.reason
        assert await until(lambda: "I did not catch that." in feed.record.says)
        assert not any(c.task_id == g.goal_id for c in feed.record.commands)

    run(cell, body)


def test_wrong_schema_goals_are_rejected_with_the_reason_and_unknown_ids_answered(
    cell: Cell,
) -> None:
    async def body(feed: FakeCell, client: ActionClient[TaskResult, TaskFeedback]) -> None:
        g = await client.send_goal({"task": "juggle", "timeout_s": -1})
        assert g.status is GoalState.REJECTED
        assert "deixis.TaskGoal/1" in g.reason and "task" in g.reason, g.reason
        node = client.node
        raw = await node.get(
            keys.action_key(keys.snap_action(CELL, "gesture-pick"), "send_goal"),
            payload=msgpack.packb({"goal_id": str(uuid.uuid4()), "goal": {"group": 7}}),
        )
        resp = decode(raw[0].payload, GoalResponse, raw[0].encoding)
        assert not resp.accepted and "group" in resp.reason, resp
        assert await client.cancel(str(uuid.uuid4())) == "UNKNOWN_GOAL_ID"
        unknown = await client.result_of(str(uuid.uuid4()))
        assert unknown is not None and unknown.status is GoalState.UNKNOWN

    run(cell, body)


def test_a_duplicate_goal_id_is_rejected_and_cancel_reaches_the_strategies(cell: Cell) -> None:
    async def body(feed: FakeCell, client: ActionClient[TaskResult, TaskFeedback]) -> None:
        gid = str(uuid.uuid4())
        g = await client.send_goal(TaskGoal(task="give", timeout_s=20), goal_id=gid)
        assert g.status is GoalState.ACCEPTED
        dup = await client.send_goal(TaskGoal(task="pick"), goal_id=gid)
        assert dup.status is GoalState.REJECTED and "duplicate goal id" in dup.reason
        await asyncio.sleep(0.5)
        before = set(feed.record.states("gesture-pick"))
        assert await g.cancel() == "NONE"
        await g.wait(5)
        assert g.status is GoalState.CANCELED, g.reason
        assert await until(
            lambda: all(
                feed.record.states("gesture-pick")[k][-1] is GoalState.CANCELED
                for k in before
                if feed.record.states("gesture-pick")[k][0] is not GoalState.SUCCEEDED
            )
        )

    run(cell, body)


def test_foreign_empty_and_partial_transcripts_are_ignored_and_counted(cell: Cell) -> None:
    async def body(feed: FakeCell, client: ActionClient[TaskResult, TaskFeedback]) -> None:
        statuses: dict[str, ServiceStatus] = {}
        client.node.subscribe_callback(
            keys.status(CELL, "orchestrator"),
            lambda raw: statuses.__setitem__("o", decode(raw.payload, ServiceStatus)),
        )
        active_before = set(feed.record.states("orchestrator"))
        feed.say("nimm den kleinen Bolzen", language="de")
        feed.say("   ")
        feed.say("pick the", is_final=False)
        feed.say("pick the big bolt", confidence=0.1)

        def counted() -> bool:
            d = statuses["o"].dropped if "o" in statuses else {}
            return all(
                d.get(f"transcript_{k}", 0) >= 1
                for k in ("other_language", "empty", "not_final", "low_confidence")
            )

        assert await until(counted, 10), statuses.get("o")
        assert set(feed.record.states("orchestrator")) == active_before  # no task started

    run(cell, body)


def test_a_strategy_server_killed_mid_goal_aborts_the_task_within_2_s(cell: Cell) -> None:
    async def body(feed: FakeCell, client: ActionClient[TaskResult, TaskFeedback]) -> None:
        g = await client.send_goal(TaskGoal(task="pick", timeout_s=30))
        assert g.status is GoalState.ACCEPTED
        await asyncio.sleep(1.0)
        cell.procs["gesture"].kill()
        t0 = time.monotonic()
        await g.wait(10)
        took = time.monotonic() - t0
        print(f"killed strategy server -> task ABORTED in {took:.3f} s")
        assert g.status is GoalState.ABORTED, (g.status, g.reason)
        assert "gesture-pick LOST" in g.reason, g.reason
        assert took < 2.0, f"took {took:.2f} s"
        assert await until(
            lambda: "The gesture-pick strategy stopped responding." in feed.record.says
        )

    run(cell, body)
