"""A PC whose clock is off: a real `deixis run snap` process, and this test playing the pointer's
PC with its clock 2 s ahead (its ServiceStatus and its PointedPoint stamps carry the offset, as
they would from that PC). Snap warns with the offset it measured, reads the fresh points as
fresh, does not take 1 s old points stamped in its future as fresh, and drops the points of a
PC it has not measured yet that are stamped in its future, counting them."""

from __future__ import annotations

import asyncio
import re
import subprocess
import time

import pytest

from schemas import keys
from schemas.action import SelectionFeedback, SelectionGoal, SelectionResult
from schemas.base import WORKPLANE_FRAME, Point3, camera_frame
from schemas.codec import decode
from schemas.pointer import PointedPoint
from schemas.status import ServiceStatus
from services.runtime.actions import ActionClient
from services.runtime.node import Node
from tests.helpers.net import Net
from tests.helpers.processes import start_deixis, stop_deixis, wait_until

pytestmark = pytest.mark.integration

OFFSET_S = 2.0
CELL = "demo"
POINT_KEY = keys.pointer_hand(CELL, "cam0", "right")


def point(seq: int, frame_stamp: float) -> PointedPoint:
    x, y = 0.1 + 0.001 * (seq % 2), 0.2
    return PointedPoint(
        camera_id="cam0",
        hand="right",
        valid=True,
        point=Point3(frame=camera_frame("cam0"), x=x, y=y, z=1.0),
        point_workplane=Point3(frame=WORKPLANE_FRAME, x=x, y=y, z=0.0),
        frame_seq=seq,
        frame_stamp=frame_stamp,
        stamp=frame_stamp,
    )


async def feedback_of(client: ActionClient[SelectionResult, SelectionFeedback]) -> list[str]:
    """The feedback texts of a 1.5 s gesture-pick goal (evidence of the last 3 s)."""
    goal = await client.send_goal(SelectionGoal(task="pick", timeout_s=1.5, since=None))
    texts: list[str] = []
    goal.on_feedback(lambda fb: texts.append(fb.text))
    await goal.wait(10)
    return texts


def test_snap_measures_a_pc_clock_ahead_and_keeps_its_old_points_old(net: Net, hub: object) -> None:
    env = net.env | {"DEIXIS_STATUS_INTERVAL_S": "0.2", "DEIXIS_SNAP__LOOKBACK_S": "3"}
    snap = start_deixis("run", "snap", "--log-level", "INFO", env=env, stdout=subprocess.DEVNULL)
    statuses: list[ServiceStatus] = []

    async def body() -> dict[str, list[str]]:
        node = Node("skewed-pc", net.settings())
        node.subscribe_callback(
            keys.status(CELL, "snap"),
            lambda raw: statuses.append(decode(raw.payload, ServiceStatus, raw.encoding)),
        )
        status_pub = node.publisher(keys.status(CELL, "pointer"))
        point_pub = node.publisher(POINT_KEY)
        client: ActionClient[SelectionResult, SelectionFeedback] = ActionClient(
            node, keys.snap_action(CELL, "gesture-pick"), SelectionResult, SelectionFeedback
        )
        for _ in range(100):
            if await client.server_alive(0.5):
                break
        seq = 0
        outcome: dict[str, list[str]] = {}

        async def send_points(age_s: float, seconds: float) -> None:
            """30 points a second, made `age_s` ago on the skewed PC's clock."""
            nonlocal seq
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                seq += 1
                point_pub.put(point(seq, time.time() + OFFSET_S - age_s))
                await asyncio.sleep(1 / 30)

        def received() -> int:
            return max((st.received.get(POINT_KEY, 0) for st in statuses), default=0)

        # Before snap has seen the PC's status: points stamped 1 s in its future are dropped.
        deadline = time.monotonic() + 10.0
        while received() < 10 and time.monotonic() < deadline:
            await send_points(age_s=1.0, seconds=0.2)
        assert received() >= 10, statuses[-1:]
        up = time.monotonic()

        async def pc_status() -> None:
            while True:
                status_pub.put(
                    ServiceStatus(
                        service="pointer",
                        instance="pointer",
                        stamp=time.time() + OFFSET_S,
                        uptime_s=time.monotonic() - up,
                        published={POINT_KEY: seq},
                    )
                )
                await asyncio.sleep(0.2)

        beat = asyncio.create_task(pc_status())
        await asyncio.sleep(1.5)  # a few statuses: the offset is measured
        for name, age in (("old", 1.0), ("fresh", 0.0)):
            feeding = asyncio.create_task(send_points(age_s=age, seconds=3.0))
            await asyncio.sleep(0.5)
            outcome[name] = await feedback_of(client)
            await feeding
        beat.cancel()
        await node.close()
        return outcome

    try:
        outcome = asyncio.run(body())
    finally:
        code, _, err = stop_deixis(snap)
    assert code == 0, err
    warned = re.search(r"clock of pointer is ([\d.]+) ms ahead of this host's", err)
    assert warned, err
    assert abs(float(warned.group(1)) - OFFSET_S * 1000.0) < 5.0, warned.group(0)
    future = re.search(
        re.escape(POINT_KEY) + r": stamp ([\d.]+) s in the future of its arrival", err
    )
    assert future and 0.9 <= float(future.group(1)) <= 1.0, err
    # Fresh points from the skewed PC are fresh; its 1 s old ones are 1 s old, not fresh.
    assert outcome["fresh"] and not any("no pointing" in t for t in outcome["fresh"]), outcome
    old = [
        float(m.group(1))
        for t in outcome["old"]
        if (m := re.search(r"no pointing for ([\d.]+) s", t))
    ]
    assert old and all(0.9 <= a <= 1.3 for a in old), outcome["old"]
    assert not any("stable" in t for t in outcome["old"]), outcome["old"]
    assert wait_until(lambda: bool(statuses), timeout=1)
    dropped = max(s.dropped.get("future_stamp", 0) for s in statuses)
    assert dropped >= 10, [st.dropped for st in statuses[-3:]]
    offset_ms = statuses[-1].metrics.get("peer_clock_offset_ms", 0.0)
    assert abs(offset_ms - OFFSET_S * 1000.0) < 5.0, statuses[-1].metrics
