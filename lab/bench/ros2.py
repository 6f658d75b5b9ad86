"""`deixis bench ros2`: what ROS 2 adds to a pointed point's way to a subscriber.

The cell runs the ros2 service, as a real process around the benchmark's hub. A publisher session
(the pointer's stand-in) puts a PointedPoint on the pointer key 30 times a second; a second
session, the subscriber, stamps both the PointedPoint and its PointStamped (matched by the header
stamp). Both reach the subscriber over the network, as they would a ROS user's PC, so the added
latency (the PointStamped's arrival minus the PointedPoint's) is what ROS 2 puts on the pipeline.

`--via pointer` (the default, as `ros2.points_from`): the stand-in does what the pointer does,
the PointStamped put by the same session right after the PointedPoint
(`services/pointer/ros_points.py`): the CDR, the put and nothing else. `--via node`: the ros2
node relays them: its decode, convert, CDR, put and the one hop more.

`--pipeline`: the points are the pointer's own, from camera, pose and pointer running (the
cell's pose backend) beside the node, so the node shares the host with the pipeline it serves;
a point counts when it was valid (an invalid one has no PointStamped).

With `--via node`, then, with the node stopped (with `--pipeline`, the pipeline still running),
the same hop through a relay that only puts the bytes back from its Zenoh callback
(`lab/bench/zenoh_floor.py`'s pong), numbered payloads of a PointedPoint's size at the same rate:
the floor any relay process pays on this machine, so the node's own share is the difference.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import struct
import sys
import time
from collections.abc import Callable
from typing import Any

import zenoh

from lab.bench.stats import stats
from lab.bench.zenoh_floor import READY, ping_key, pong_key, settings_args, start_role, stop_role
from schemas import keys
from schemas.base import Point3
from schemas.codec import decode, encode
from schemas.pointer import PointedPoint
from schemas.status import ServiceStatus
from services.launch import LocalCell
from services.pointer.ros_points import RosPoints
from services.rmw.names import resolve, topic_key
from services.ros2 import types as t
from services.ros2.convert import seconds
from services.runtime.session import open_session
from settings import Settings, load_settings

RATE_HZ = 30.0
START_TIMEOUT_S = 30.0
#: `--pipeline`: the services that make the pointed points, and the node.
PIPELINE = ["camera", "pose", "pointer", "ros2"]
#: `--pipeline`: a pose model loads, the scripted operator starts pointing.
PIPELINE_START_S = 120.0
WARMUP_S = 1.0


def _point(cam: str, stamp: float, seq: int) -> PointedPoint:
    return PointedPoint(
        camera_id=cam,
        hand="right",
        valid=True,
        point=Point3(frame=f"camera:{cam}", x=0.1, y=0.2, z=1.1),
        point_workplane=Point3(frame="workplane", x=0.3, y=0.2, z=0.0),
        shoulder=Point3(frame=f"camera:{cam}", x=0.2, y=-0.5, z=0.6),
        frame_seq=seq,
        frame_stamp=stamp,
        stamp=stamp,
    )


async def _measure(settings: Settings, args: argparse.Namespace) -> dict[str, Any]:
    s = settings
    cell = LocalCell(s, args.cell, list(args.overrides), args.log_level, echo=False)
    cell.open_hub()
    session = open_session(s.zenoh)
    #: A session apart from the subscriber's: its points travel the network, like the pointer's.
    pub_session = open_session(s.zenoh)
    deixis_key = keys.pointer_hand(s.cell, s.camera.id, "right")
    ros_topic = resolve(f"{s.ros2.topics.pointed}/right/camera", s.ros2.namespace)
    ros_key = topic_key(s.ros2.domain_id, ros_topic, t.ros_type(t.POINT_STAMPED))
    # Keyed by the frame stamp to the microsecond: the PointStamped carries it in whole
    # nanoseconds, so the float that comes back need not be the float that went out.
    got_deixis: dict[int, float] = {}
    got_ros: dict[int, float] = {}
    status: dict[str, ServiceStatus] = {}

    def on_deixis(sample: zenoh.Sample) -> None:
        now = time.perf_counter()
        got_deixis[round(_stamp_of(sample) * 1e6)] = now

    def on_ros(sample: zenoh.Sample) -> None:
        now = time.perf_counter()
        msg = t.deserialize(sample.payload.to_bytes(), t.POINT_STAMPED)
        got_ros[round(seconds(msg.header.stamp) * 1e6)] = now

    def on_status(sample: zenoh.Sample) -> None:
        st = decode(sample.payload.to_bytes(), ServiceStatus)
        status[st.service] = st

    subs = [
        session.declare_subscriber(deixis_key, on_deixis),
        session.declare_subscriber(ros_key, on_ros),
        session.declare_subscriber(keys.status_all(s.cell), on_status),
    ]
    pub = pub_session.declare_publisher(deixis_key)
    #: The pointer's own ROS 2 publication, on the stand-in's session, when it is the pointer's.
    ros_points = RosPoints(pub_session, s) if s.pointer_publishes_ros2 else None

    def put_point(seq: int) -> None:
        pp = _point(s.camera.id, time.time(), seq)
        payload, encoding = encode(pp)
        pub.put(payload, encoding=zenoh.Encoding(encoding))
        if ros_points is not None:
            ros_points.publish(pp)

    payload, _ = encode(_point(s.camera.id, time.time(), 0))
    await cell.start(PIPELINE if args.pipeline else ["ros2"])
    try:
        deadline = time.monotonic() + (PIPELINE_START_S if args.pipeline else START_TIMEOUT_S)
        seq = 0
        while not got_ros and time.monotonic() < deadline:  # the node is up once it answers
            if not args.pipeline:
                put_point(seq)
                seq += 1
            await asyncio.sleep(1.0 / RATE_HZ)
        await asyncio.sleep(WARMUP_S)
        got_deixis.clear()
        got_ros.clear()
        end = time.monotonic() + args.seconds
        sent = 0
        while time.monotonic() < end:
            if not args.pipeline:
                put_point(seq)
                seq += 1
                sent += 1
            await asyncio.sleep(1.0 / RATE_HZ)
        await asyncio.sleep(0.5)
        window_deixis, window_ros = dict(got_deixis), dict(got_ros)
        if args.pipeline:  # the floor under the same load: with the pipeline still running
            sent = len(window_deixis)
        else:
            await cell.stop()
        floor = (
            None
            if ros_points is not None  # no relay: nothing a relay's floor would compare with
            else await _relay_floor(s, args, session, pub_session, len(payload))
        )
    finally:
        for sub in subs:
            sub.undeclare()  # type: ignore[no-untyped-call]
        if ros_points is not None:
            ros_points.close()
        pub.undeclare()  # type: ignore[no-untyped-call]
        await cell.stop()
        session.close()  # type: ignore[no-untyped-call]
        pub_session.close()  # type: ignore[no-untyped-call]
        cell.close_hub()
    added = [(window_ros[k] - window_deixis[k]) * 1000.0 for k in window_ros if k in window_deixis]
    ros2 = status.get("ros2")
    return {
        "via": s.ros2.points_from,
        "sent": sent,
        "received_ros": len(window_ros),
        "added_ms": stats(added),
        "relay_floor_ms": None if floor is None else stats(floor),
        "exit_codes": {n: c.exit_code for n, c in cell.children.items()},
        "ros2_rejected": dict(ros2.rejected_reasons) if ros2 else None,
    }


async def _relay_floor(
    s: Settings,
    args: argparse.Namespace,
    session: zenoh.Session,
    pub_session: zenoh.Session,
    size: int,
) -> list[float]:
    """The same hop through a process that only puts the bytes back from its callback (the
    Zenoh floor's pong: no decode, no asyncio): what any relay on this machine adds. Numbered
    payloads of a PointedPoint's size at the same rate, for as long."""
    pong = await start_role("pong", settings_args(args.cell, list(args.overrides)))
    at_ping: dict[int, float] = {}
    at_pong: dict[int, float] = {}

    def stamp_into(into: dict[int, float]) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            now = time.perf_counter()
            into[struct.unpack_from("<Q", sample.payload.to_bytes())[0]] = now

        return on_sample

    subs = [
        session.declare_subscriber(ping_key(s), stamp_into(at_ping)),
        session.declare_subscriber(pong_key(s), stamp_into(at_pong)),
    ]
    pub = pub_session.declare_publisher(ping_key(s))
    body = bytearray(max(size, 8))
    try:
        assert pong.stdout is not None
        line = await asyncio.wait_for(pong.stdout.readline(), START_TIMEOUT_S)
        if line.decode().strip() != READY:
            raise RuntimeError(f"the relay floor's pong did not start: {line.decode()!r}")
        number = 0
        deadline = time.monotonic() + START_TIMEOUT_S
        while not at_pong and time.monotonic() < deadline:
            number += 1
            struct.pack_into("<Q", body, 0, number)
            pub.put(bytes(body))
            await asyncio.sleep(1.0 / RATE_HZ)
        await asyncio.sleep(WARMUP_S)
        first = number + 1
        end = time.monotonic() + args.seconds
        while time.monotonic() < end:
            number += 1
            struct.pack_into("<Q", body, 0, number)
            pub.put(bytes(body))
            await asyncio.sleep(1.0 / RATE_HZ)
        await asyncio.sleep(0.5)
    finally:
        for sub in subs:
            sub.undeclare()  # type: ignore[no-untyped-call]
        pub.undeclare()  # type: ignore[no-untyped-call]
        await stop_role(pong)
    return [
        (at_pong[n] - at_ping[n]) * 1000.0
        for n in range(first, number + 1)
        if n in at_pong and n in at_ping
    ]


def _stamp_of(sample: zenoh.Sample) -> float:
    return decode(sample.payload.to_bytes(), PointedPoint).frame_stamp


def run_bench_ros2(settings: Settings, args: argparse.Namespace) -> int:
    # The cell runs ros2 (so the pointer puts the points itself with --via pointer), for this
    # process and its children alike.
    services = [*dict.fromkeys([*settings.services, *PIPELINE])]
    args.overrides = [
        *args.overrides,
        f"services={json.dumps(services)}",
        f"ros2.points_from={args.via}",
    ]
    settings = load_settings(args.cell, args.overrides)
    report = asyncio.run(_measure(settings, args))
    if any(code != 0 for code in report["exit_codes"].values()):
        print(f"deixis bench ros2: the service failed: {report['exit_codes']}", file=sys.stderr)
        return 1
    a, f = report["added_ms"], report["relay_floor_ms"]
    if args.json:
        print(json.dumps(report))
    else:
        print(
            f"PointedPoint -> PointStamped via the {report['via']}, added: median "
            f"{a['median']} ms, p99 {a['p99']} ms over {a['n']} points "
            f"({report['received_ros']} of {report['sent']} arrived)"
        )
        if f is not None:
            print(
                f"the same hop through a relay that only puts the bytes back (the floor): "
                f"median {f['median']} ms, p99 {f['p99']} ms over {f['n']}"
            )
    return 0
