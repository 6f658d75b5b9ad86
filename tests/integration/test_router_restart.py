"""A router that dies under running services: every service, a Zenoh client of `deixis router`,
publishes again soon after the router is back on the same endpoint, and says in its
ServiceStatus that it went through an outage.

The observer is one more client of the same router (a plain zenoh-python session with the
services' own config), so a resume time here is from the restarted router's "listening" line
to the first sample of each key reaching a client on the other side: the services' reconnect,
the observer's, and up to one period of a 1 Hz stream (the status and action-status keys).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import psutil
import pytest
import zenoh

from schemas import keys
from schemas.codec import decode
from schemas.status import ServiceStatus
from services.runtime.session import build_config
from settings.zenoh import ZenohSettings
from tests.helpers.net import TEST_POSE_BACKEND, free_port
from tests.helpers.paths import ROOT
from tests.helpers.processes import (
    deixis_cmd,
    last_json_line,
    run_deixis,
    start_deixis,
    stop_deixis,
)

pytestmark = pytest.mark.integration

CELL = "demo"
SERVICES = ("camera", "pose", "pointer", "snap", "orchestrator")
#: What each service publishes besides its status (snap and the orchestrator: the 1 Hz
#: action status of their servers).
DATA_KEYS = {
    "camera": keys.camera_frame(CELL, "cam0"),
    "pose": keys.pose_people(CELL, "cam0"),
    "pointer": keys.pointer_hand(CELL, "cam0", "right"),
    "snap": keys.action_key(keys.snap_action(CELL, "gesture-pick"), "status"),
    "orchestrator": keys.action_key(keys.orchestrator_action(CELL), "status"),
}
STATUS_PREFIX = keys.status_all(CELL)[:-1]
RESUME_S = 2.0
START_S = 60.0
WARMUP_S = 15.0


class Router:
    """`deixis router` on one endpoint, killed with SIGKILL and started again there."""

    def __init__(self, endpoint: str, log_dir: Path) -> None:
        self.endpoint = endpoint
        self.log_dir = log_dir
        self.proc: subprocess.Popen[bytes] | None = None
        self.starts = 0

    def start(self, timeout_s: float = 20.0) -> float:
        """Start it; the monotonic time its listening line appeared."""
        self.starts += 1
        log = self.log_dir / f"router{self.starts}.log"
        with log.open("wb") as err:
            self.proc = subprocess.Popen(
                deixis_cmd("router", "--listen", self.endpoint),
                cwd=ROOT,
                stdout=subprocess.DEVNULL,
                stderr=err,
                stdin=subprocess.DEVNULL,
            )
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.endpoint in log.read_text(errors="replace"):
                return time.monotonic()
            assert self.proc.poll() is None, log.read_text()
            time.sleep(0.01)
        raise AssertionError(f"router did not listen in {timeout_s} s: {log.read_text()}")

    def kill(self) -> None:
        assert self.proc is not None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


class Observer:
    """Arrival times per key (monotonic) and the last ServiceStatus per service."""

    def __init__(self, endpoint: str) -> None:
        conf = build_config(ZenohSettings(mode="client", connect=[endpoint], listen=[]))
        self.session = zenoh.open(conf)
        self.lock = threading.Lock()
        self.arrivals: dict[str, list[float]] = {}
        self.status: dict[str, ServiceStatus] = {}
        self.sub = self.session.declare_subscriber(f"{keys.cell_prefix(CELL)}/**", self.on_sample)

    def on_sample(self, sample: zenoh.Sample) -> None:
        key, now = str(sample.key_expr), time.monotonic()
        status = None
        if key.startswith(STATUS_PREFIX):
            status = decode(sample.payload.to_bytes(), ServiceStatus, str(sample.encoding))
        with self.lock:
            self.arrivals.setdefault(key, []).append(now)
            if status is not None:
                self.status[status.service] = status

    def first_after(self, key: str, t: float) -> float | None:
        with self.lock:
            later = [a for a in self.arrivals.get(key, []) if a > t]
        return min(later) - t if later else None

    def wait_all(self, t: float, timeout_s: float) -> dict[str, float | None]:
        """Per service and key: seconds from `t` to its first sample (None: none in time)."""
        deadline = time.monotonic() + timeout_s
        watched = [k for s in SERVICES for k in (keys.status(CELL, s), DATA_KEYS[s])]
        while time.monotonic() < deadline:
            if all(self.first_after(k, t) is not None for k in watched):
                break
            time.sleep(0.05)
        return {k: self.first_after(k, t) for k in watched}

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()  # type: ignore[no-untyped-call]


@pytest.fixture
def cell(tmp_path: Path) -> Iterator[tuple[Router, Observer, subprocess.Popen[str]]]:
    router = Router(f"tcp/127.0.0.1:{free_port()}", tmp_path)
    router.start()
    observer = Observer(router.endpoint)
    env = {k: v for k, v in os.environ.items() if not k.startswith("DEIXIS_")}
    env.update(
        PYTHONUNBUFFERED="1",
        DEIXIS_POSE__BACKEND=TEST_POSE_BACKEND,
        DEIXIS_ZENOH__MODE="client",
        DEIXIS_ZENOH__CONNECT=json.dumps([router.endpoint]),
        DEIXIS_ZENOH__LISTEN="[]",
        DEIXIS_ZENOH__HUB=f"tcp/127.0.0.1:{free_port()}",
    )
    up = start_deixis("up", "--seconds", "600", "--quiet", env=env, stdout=subprocess.DEVNULL)
    try:
        resumed = observer.wait_all(time.monotonic() - 1.0, START_S)
        assert all(v is not None for v in resumed.values()), (resumed, up.poll())
        yield router, observer, up
    finally:
        code, _, err = stop_deixis(up)
        observer.close()
        router.stop()
    assert code == 0, err[-3000:]


def service_rss(up_pid: int) -> dict[str, int]:
    """RSS per service process of `deixis up` (by its `run NAME` command line)."""
    out: dict[str, int] = {}
    for child in psutil.Process(up_pid).children():
        cmd = child.cmdline()
        if "run" in cmd:
            out[cmd[cmd.index("run") + 1]] = int(child.memory_info().rss)
    return out


def settled_rss(up_pid: int, seconds: float = 5.0) -> dict[str, int]:
    """The least RSS per service over `seconds` of samples: the camera's heap swings by tens of
    MB between its once-a-minute trims (frame buffers freed on several threads), so one sample
    can land on a swing; memory that was kept, a buffered backlog, is in every sample."""
    least: dict[str, int] = {}
    deadline = time.monotonic() + seconds
    while True:
        for name, rss in service_rss(up_pid).items():
            least[name] = min(rss, least.get(name, rss))
        if time.monotonic() >= deadline:
            return least
        time.sleep(0.25)


def outage_and_back(
    router: Router, observer: Observer, outage_s: float, during: dict[str, int] | None = None
) -> tuple[float, dict[str, float | None]]:
    """Kill the router, wait `outage_s`, start it again; `during` gets the services' settled
    RSS over the outage's last 5 s (given the `up` process in `up_pid`)."""
    router.kill()
    if during is None:
        time.sleep(outage_s)
    else:
        time.sleep(max(0.0, outage_s - 5.0))
        during.update(settled_rss(during.pop("up_pid"), min(5.0, outage_s)))
    back = router.start()
    return back, observer.wait_all(back, RESUME_S + 8.0)


def check_resumed(resumed: dict[str, float | None], observer: Observer, back: float) -> None:
    print("resume after the router came back (s):", json.dumps(resumed, indent=1))
    late = {k: v for k, v in resumed.items() if v is None or v > RESUME_S}
    assert not late, late
    # Every service's status after the outage says there was one.
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        with observer.lock:
            seen = {s: st.metrics.get("zenoh_outages", 0) for s, st in observer.status.items()}
        if all(seen.get(s, 0) >= 1 for s in SERVICES):
            break
        time.sleep(0.1)
    assert all(seen.get(s, 0) >= 1 for s in SERVICES), seen


def test_services_resume_after_a_router_sigkill_and_restart(
    cell: tuple[Router, Observer, subprocess.Popen[str]],
) -> None:
    router, observer, _ = cell
    back, resumed = outage_and_back(router, observer, 0.5)
    check_resumed(resumed, observer, back)
    # `deixis health` on the other side of the router says it too.
    env = dict(os.environ, DEIXIS_ZENOH__MODE="client", DEIXIS_ZENOH__LISTEN="[]")
    env["DEIXIS_ZENOH__CONNECT"] = json.dumps([router.endpoint])
    result = run_deixis("health", "pointer", env=env, timeout=30)
    assert result.returncode == 0, result.stderr
    assert last_json_line(result.stdout)["zenoh_outages"] >= 1, result.stdout


@pytest.mark.slow
def test_a_30_s_router_outage_buffers_nothing(
    cell: tuple[Router, Observer, subprocess.Popen[str]],
) -> None:
    router, observer, up = cell
    time.sleep(WARMUP_S)  # the camera's RSS settles over its first seconds
    before = service_rss(up.pid)
    during: dict[str, int] = {"up_pid": up.pid}
    back, resumed = outage_and_back(router, observer, 30.0, during)
    check_resumed(resumed, observer, back)
    time.sleep(2.0)
    after = settled_rss(up.pid)
    mb = {s: [round(r[s] / 1e6, 1) for r in (before, during, after)] for s in before}
    print("RSS MB before, at the end of the outage, after:", mb)
    grown = {s: v for s, v in mb.items() if max(v[1:]) > 1.10 * v[0]}
    assert not grown, grown
    with observer.lock:
        status = dict(observer.status)
    for name in SERVICES:
        st = status[name]
        assert st.metrics["zenoh_last_outage_s"] >= 25.0, (name, st.metrics)
        assert st.metrics["queue_depth_max"] <= 256, (name, st.metrics)
