"""Payloads over a key's size limit are counted `too_large` and dropped before they are copied
out of Zenoh: a flood of 30 MB payloads on the frame and people keys leaves pose's and the
pointer's memory where it was (within 10 %), and every one of them is counted."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator

import pytest
import zenoh

from schemas import keys
from schemas.codec import decode
from schemas.status import ServiceStatus
from tests.helpers.net import Net
from tests.helpers.processes import start_deixis, stop_deixis, wait_until

pytestmark = pytest.mark.integration

CELL = "demo"
FLOOD = 20
SIZE = 30 * 1024 * 1024


def _client(net: Net) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([net.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def rss_mb(pid: int) -> float:
    """Resident memory of a process, from the kernel's own count."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise AssertionError(f"no VmRSS for pid {pid}")


@pytest.fixture
def cell(net: Net) -> Iterator[tuple[zenoh.Session, dict[str, ServiceStatus]]]:
    proc = start_deixis("up", "--seconds", "240", "--quiet", env=net.env)
    session = _client(net)
    statuses: dict[str, ServiceStatus] = {}

    def on_status(sample: zenoh.Sample) -> None:
        st = decode(sample.payload.to_bytes(), ServiceStatus)
        statuses[st.service] = st

    sub = session.declare_subscriber(keys.status_all(CELL), on_status)
    try:
        yield session, statuses
    finally:
        sub.undeclare()  # type: ignore[no-untyped-call]
        session.close()  # type: ignore[no-untyped-call]
        code, _, err = stop_deixis(proc)
        assert code == 0, err[-3000:]


def test_a_flood_of_oversized_payloads_is_counted_and_leaves_memory_alone(
    cell: tuple[zenoh.Session, dict[str, ServiceStatus]],
) -> None:
    session, statuses = cell
    people_key = keys.pose_people(CELL, "cam0")

    def running() -> bool:
        return all(
            statuses.get(n) is not None and statuses[n].published.get(k, 0) > 30
            for n, k in (
                ("pose", people_key),
                ("pointer", keys.pointer_hand(CELL, "cam0", "right")),
            )
        )

    assert wait_until(running, 60), {n: s.published for n, s in statuses.items()}
    pids = {n: int(statuses[n].instance.rsplit("-", 1)[1]) for n in ("pose", "pointer")}
    time.sleep(3.0)  # past start-up allocations
    before = {n: rss_mb(pid) for n, pid in pids.items()}
    base = {n: dict(statuses[n].rejected) for n in pids}
    frame_key = keys.camera_frame(CELL, "cam0")
    junk = os.urandom(SIZE)
    pubs = {
        k: session.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK)
        for k in (frame_key, people_key)
    }
    for _ in range(FLOOD):
        for pub in pubs.values():
            pub.put(junk)
    # 1.8 GB to move through the hub: on a loaded machine this takes a while.
    # Who subscribes to what: pose the frames, the pointer the frames and the people.
    want = {"pose": {frame_key: FLOOD}, "pointer": {frame_key: FLOOD, people_key: FLOOD}}

    def counted() -> bool:
        return all(
            statuses[n].rejected.get(k, 0) - base[n].get(k, 0) >= c
            for n, per in want.items()
            for k, c in per.items()
        )

    assert wait_until(counted, 150), {n: statuses[n].rejected for n in pids}
    time.sleep(3.0)  # the trim comes 0.5 s after the last one
    after = {n: rss_mb(pid) for n, pid in pids.items()}
    for n in pids:
        st = statuses[n]
        for k, c in want[n].items():
            assert st.rejected.get(k, 0) - base[n].get(k, 0) == c, (n, k, st.rejected)
        assert st.rejected_reasons.get("too_large", 0) >= sum(want[n].values()), st
        assert after[n] <= before[n] * 1.10, f"{n}: RSS {before[n]:.0f} -> {after[n]:.0f} MB"
    print(f"RSS MB before {before} after {after}")
    for pub in pubs.values():
        pub.undeclare()  # type: ignore[no-untyped-call]
