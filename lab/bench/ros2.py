"""`deixis bench ros2`: what the ROS 2 node adds to a pointed point's way to a subscriber.

The ros2 service runs as a real process around the benchmark's hub. A publisher session (the
pointer's stand-in) puts a PointedPoint on the pointer key 30 times a second; a second session,
the subscriber, stamps both the PointedPoint and the PointStamped the node makes of it (matched by
the header stamp). Both reach the subscriber over the network, as they would a ROS user's PC, so
the added latency (the PointStamped's arrival minus the PointedPoint's) is what the node puts on
the pipeline: its decode, convert, CDR, put and the one hop more.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import time
from typing import Any

import zenoh

from lab.bench.stats import stats
from schemas import keys
from schemas.base import Point3
from schemas.codec import decode, encode
from schemas.pointer import PointedPoint
from schemas.status import ServiceStatus
from services.launch import LocalCell
from services.ros2 import types as t
from services.ros2.convert import seconds
from services.ros2.names import resolve, topic_key
from services.runtime.session import open_session
from settings import Settings

RATE_HZ = 30.0
START_TIMEOUT_S = 30.0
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
    got_deixis: dict[float, float] = {}
    got_ros: dict[float, float] = {}
    status: dict[str, ServiceStatus] = {}

    def on_deixis(sample: zenoh.Sample) -> None:
        now = time.perf_counter()
        got_deixis[_stamp_of(sample)] = now

    def on_ros(sample: zenoh.Sample) -> None:
        now = time.perf_counter()
        msg = t.deserialize(sample.payload.to_bytes(), t.POINT_STAMPED)
        got_ros[seconds(msg.header.stamp)] = now

    def on_status(sample: zenoh.Sample) -> None:
        st = decode(sample.payload.to_bytes(), ServiceStatus)
        status[st.service] = st

    subs = [
        session.declare_subscriber(deixis_key, on_deixis),
        session.declare_subscriber(ros_key, on_ros),
        session.declare_subscriber(keys.status_all(s.cell), on_status),
    ]
    pub = pub_session.declare_publisher(deixis_key)
    await cell.start(["ros2"])
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        seq = 0
        while not got_ros and time.monotonic() < deadline:  # the node is up once it answers
            payload, encoding = encode(_point(s.camera.id, time.time(), seq))
            pub.put(payload, encoding=zenoh.Encoding(encoding))
            seq += 1
            await asyncio.sleep(1.0 / RATE_HZ)
        await asyncio.sleep(WARMUP_S)
        got_deixis.clear()
        got_ros.clear()
        end = time.monotonic() + args.seconds
        sent = 0
        while time.monotonic() < end:
            payload, encoding = encode(_point(s.camera.id, time.time(), seq))
            pub.put(payload, encoding=zenoh.Encoding(encoding))
            seq += 1
            sent += 1
            await asyncio.sleep(1.0 / RATE_HZ)
        await asyncio.sleep(0.5)
    finally:
        for sub in subs:
            sub.undeclare()  # type: ignore[no-untyped-call]
        pub.undeclare()  # type: ignore[no-untyped-call]
        await cell.stop()
        session.close()  # type: ignore[no-untyped-call]
        pub_session.close()  # type: ignore[no-untyped-call]
        cell.close_hub()
    added = [(got_ros[k] - got_deixis[k]) * 1000.0 for k in got_ros if k in got_deixis]
    ros2 = status.get("ros2")
    return {
        "sent": sent,
        "received_ros": len(got_ros),
        "added_ms": stats(added),
        "exit_codes": {n: c.exit_code for n, c in cell.children.items()},
        "ros2_rejected": dict(ros2.rejected_reasons) if ros2 else None,
    }


def _stamp_of(sample: zenoh.Sample) -> float:
    return decode(sample.payload.to_bytes(), PointedPoint).frame_stamp


def run_bench_ros2(settings: Settings, args: argparse.Namespace) -> int:
    report = asyncio.run(_measure(settings, args))
    if any(code != 0 for code in report["exit_codes"].values()):
        print(f"deixis bench ros2: the service failed: {report['exit_codes']}", file=sys.stderr)
        return 1
    a = report["added_ms"]
    if args.json:
        print(json.dumps(report))
    else:
        print(
            f"PointedPoint -> PointStamped, added: median {a['median']} ms, p99 {a['p99']} ms "
            f"over {a['n']} points ({report['received_ros']} of {report['sent']} arrived)"
        )
    return 0
