"""Honest status and supervision with real processes on a real loopback Zenoh network: a
pointer whose pose died says `degraded` (key and age) and `deixis health` fails; `deixis up`
restarts the dead pose and the pointer is `running` again by itself; `up` stops when a service
cannot start, unless `--keep-going`; a second pose in the cell is refused naming both."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import threading
from pathlib import Path

import pytest
import zenoh

from schemas import keys
from schemas.codec import decode
from schemas.status import ServiceStatus
from services.runtime.node import Node
from services.runtime.unique import TWIN_GRACE_S, TwinWatch
from tests.helpers.net import Net
from tests.helpers.processes import (
    last_json_line,
    run_deixis,
    start_deixis,
    stop_deixis,
    wait_until,
)

pytestmark = pytest.mark.integration

CELL = "demo"
PEOPLE = keys.pose_people(CELL, "cam0")
FAST_STATUS = "status_interval_s=0.3"


class Statuses:
    """Every ServiceStatus of the cell, by service, as a plain Zenoh peer hears them."""

    def __init__(self, net: Net) -> None:
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("connect/endpoints", json.dumps([net.endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        self.session = zenoh.open(conf)
        self.seen: dict[str, list[ServiceStatus]] = {}
        self._lock = threading.Lock()
        self._sub = self.session.declare_subscriber(f"{keys.cell_prefix(CELL)}/status/*", self._add)

    def _add(self, sample: zenoh.Sample) -> None:
        st = decode(sample.payload.to_bytes(), ServiceStatus)
        with self._lock:
            self.seen.setdefault(st.service, []).append(st)

    def of(self, service: str) -> list[ServiceStatus]:
        with self._lock:
            return list(self.seen.get(service, []))

    def last(self, service: str) -> ServiceStatus | None:
        got = self.of(service)
        return got[-1] if got else None

    def close(self) -> None:
        self._sub.undeclare()
        self.session.close()


def _flowing(st: ServiceStatus | None) -> bool:
    return st is not None and st.state == "running" and st.metrics.get("fps", 0.0) > 0


def _pid(st: ServiceStatus) -> int:
    return int(st.instance.rsplit("-", 1)[1])


def _parent(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])


@pytest.fixture
def statuses(net: Net, hub: object) -> object:
    s = Statuses(net)
    yield s
    s.close()


def test_dead_pose_degrades_the_pointer_health_fails_and_a_second_pose_is_refused(
    net: Net, statuses: Statuses
) -> None:
    env = dict(net.env)
    procs = {
        name: start_deixis("run", name, "--set", FAST_STATUS, env=env)
        for name in ("camera", "pose", "pointer")
    }
    try:
        assert wait_until(lambda: _flowing(statuses.last("pointer")), 90), statuses.last("pointer")
        pose = procs["pose"]
        # A second pose in the same cell: refused, naming both PIDs and hosts.
        second = run_deixis("run", "pose", env=env, timeout=60)
        host = os.uname().nodename.split(".")[0]
        assert second.returncode == 3, second.stderr[-2000:]
        assert f"another pose is running in cell {CELL} (pid {pose.pid} on {host})" in second.stderr
        assert "this one is pid" in second.stderr and "--name" in second.stderr
        assert pose.poll() is None  # the first one serves on
        # kill -9 pose: the pointer says degraded, naming the people key and its age.
        pose.kill()
        pose.wait()
        assert wait_until(lambda: statuses.last("pointer").state == "degraded", 10)  # type: ignore[union-attr]
        st = statuses.last("pointer")
        assert st is not None and PEOPLE in st.stale and st.stale[PEOPLE] > 5 / 30
        assert f"no sample on {PEOPLE}" in st.detail
        assert wait_until(lambda: statuses.last("pointer").metrics["fps"] == 0.0, 5)  # type: ignore[union-attr]
        health = run_deixis("health", "pointer", env=env, timeout=60)
        assert health.returncode == 1, health.stdout + health.stderr
        report = last_json_line(health.stdout)
        assert report["state"] == "degraded" and PEOPLE in report["stale"]
        assert f"no sample on {PEOPLE} for" in health.stderr
        # A new pose: the pointer is running again by itself.
        procs["pose"] = start_deixis("run", "pose", "--set", FAST_STATUS, env=env)
        assert wait_until(lambda: _flowing(statuses.last("pointer")), 60), statuses.last("pointer")
        assert statuses.last("pointer").stale == {}  # type: ignore[union-attr]
    finally:
        errs = {name: stop_deixis(p) for name, p in reversed(procs.items())}
    for name in ("camera", "pointer"):
        code, _, err = errs[name]
        assert code == 0, err[-3000:]
    assert "pointer degraded: no sample on" in errs["pointer"][2]
    assert "pointer running again" in errs["pointer"][2]


def test_up_restarts_a_killed_pose_and_the_pointer_recovers_by_itself(net: Net) -> None:
    statuses = Statuses(net)
    up = start_deixis(
        "up", "--seconds", "120", "--json", "--quiet",
        "--set", 'services=["camera","pose","pointer"]', "--set", FAST_STATUS,
        env=net.env,
    )  # fmt: skip
    try:
        assert wait_until(lambda: _flowing(statuses.last("pointer")), 90), statuses.last("pointer")
        first = statuses.last("pose")
        assert first is not None and _parent(_pid(first)) == up.pid  # our own child
        os.kill(_pid(first), signal.SIGKILL)
        assert wait_until(lambda: statuses.last("pointer").state == "degraded", 10)  # type: ignore[union-attr]
        assert PEOPLE in statuses.last("pointer").stale  # type: ignore[union-attr]
        assert wait_until(
            lambda: (st := statuses.last("pose")) is not None and st.instance != first.instance,
            30,
        )
        assert wait_until(lambda: _flowing(statuses.last("pointer")), 60), statuses.last("pointer")
    finally:
        statuses.close()
        code, out, err = stop_deixis(up, timeout=60)
    assert code == 0, err[-3000:]
    assert "pose exited early with code -9" in err and "restarting pose in 0.5 s" in err
    summary = last_json_line(out)["services"]
    assert summary["pose"]["restarts"] == 1 and summary["pose"]["exit_code"] == 0
    assert summary["pointer"]["restarts"] == 0 and summary["pose"]["cannot_start"] is None


def test_up_stops_when_a_service_cannot_start_unless_keep_going(net: Net) -> None:
    bad_model = ["--set", "pose.backend=movenet", "--set", "pose.model=/nonexistent/model.onnx"]
    cell = ["--set", 'services=["camera","pose","pointer"]']
    result = run_deixis("up", "--seconds", "60", "--json", *cell, *bad_model, env=net.env)
    assert result.returncode == 1, result.stderr[-3000:]
    assert "pose cannot start: missing hardware" in result.stderr
    assert "/nonexistent/model.onnx does not exist" in result.stderr
    summary = last_json_line(result.stdout)
    assert summary["seconds"] < 50  # stopped at the failure, not after --seconds
    assert summary["services"]["pose"]["exit_code"] == 3
    assert summary["services"]["pose"]["restarts"] == 0  # exit 3: no restart loop
    kept = run_deixis(
        "up", "--seconds", "8", "--json", "--keep-going", *cell, *bad_model, env=net.env
    )
    assert kept.returncode == 0, kept.stderr[-3000:]
    assert "running on without pose (--keep-going)" in kept.stderr
    services = last_json_line(kept.stdout)["services"]
    assert "does not exist" in services["pose"]["cannot_start"]
    assert services["camera"]["exit_code"] == 0 and services["pointer"]["exit_code"] == 0


def test_of_two_instances_started_together_the_one_sorting_last_leaves(
    net: Net, hub: object
) -> None:
    """A true race: both watch before either token is visible, so the start-up query found
    neither; each sees the other's token appear, and exactly one (the later host-pid) leaves."""

    async def race() -> tuple[bool, bool]:
        s = net.settings()
        later = Node("pose", s, instance="pc-b-200", announce=False)
        earlier = Node("pose", s, instance="pc-a-100", announce=False)
        try:
            watches = [TwinWatch(later, refuse=True), TwinWatch(earlier, refuse=True)]
            for w in watches:
                w.start()
            await asyncio.sleep(0.5)
            for node in (later, earlier):
                node.liveliness_token(keys.alive(CELL, "pose", node.instance))
            await asyncio.wait(
                {w.conflict for w in watches},
                timeout=TWIN_GRACE_S + 5,
                return_when=asyncio.FIRST_COMPLETED,
            )
            await asyncio.sleep(1.0)  # had the other one left too, it would by now
            return watches[0].conflict.done(), watches[1].conflict.done()
        finally:
            await later.close()
            await earlier.close()

    assert asyncio.run(race()) == (True, False)


def test_a_newcomer_whose_start_up_query_missed_the_running_one_leaves_on_the_recheck(
    net: Net, hub: object
) -> None:
    """The start-up query can miss a token when the router answers late (a loaded host). The
    running instance's token never appears in the newcomer's watch (it was there before), so the
    recheck after the grace finds it and the newcomer leaves, whichever sorts last; the running
    one stays."""

    async def missed() -> tuple[str | None, bool]:
        s = net.settings()
        running = Node("pose", s, instance="pc-b-200", announce=False)
        newcomer = Node("pose", s, instance="pc-a-100", announce=False)
        try:
            old_watch = TwinWatch(running, refuse=True)
            old_watch.start()
            running.liveliness_token(keys.alive(CELL, "pose", running.instance))
            await asyncio.sleep(TWIN_GRACE_S + 0.5)  # the running one is past its start
            new_watch = TwinWatch(newcomer, refuse=True)
            new_watch.start()  # and no start-up query: as if it had timed out empty
            newcomer.liveliness_token(keys.alive(CELL, "pose", newcomer.instance))
            await asyncio.wait_for(new_watch.recheck(), TWIN_GRACE_S + 10)
            await asyncio.sleep(TWIN_GRACE_S + 1.0)  # had the running one left, it would by now
            text = new_watch.conflict.result() if new_watch.conflict.done() else None
            return text, old_watch.conflict.done()
        finally:
            await newcomer.close()
            await running.close()

    text, running_left = asyncio.run(missed())
    assert text is not None and "another pose is running in cell demo (pid 200 on pc-b)" in text
    assert not running_left
