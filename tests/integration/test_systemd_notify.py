"""A real service process talking systemd's notify protocol to a socket the test binds.

READY=1 once the keys are declared, WATCHDOG=1 at half WATCHDOG_USEC, STATUS= with counters,
STOPPING=1 on SIGTERM, in that order; a client whose router is absent says so in STATUS and
retries until the router appears.
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.helpers.net import Net, free_port
from tests.helpers.paths import ROOT
from tests.helpers.processes import deixis_cmd, wait_until

pytestmark = pytest.mark.integration


class NotifyListener:
    """A bound Unix datagram socket, as systemd's; collects every datagram in a thread."""

    def __init__(self, address: str) -> None:
        self.value = address  # what goes into NOTIFY_SOCKET
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind("\0" + address[1:] if address.startswith("@") else address)
        self.sock.settimeout(0.1)
        self.datagrams: list[list[str]] = []
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._done.is_set():
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            self.datagrams.append(data.decode().split("\n"))

    def lines(self) -> list[str]:
        return [line for dgram in list(self.datagrams) for line in dgram]

    def index(self, line: str) -> int:
        found = self.lines()
        return found.index(line) if line in found else -1

    def close(self) -> None:
        self._done.set()
        self._thread.join(timeout=2)
        self.sock.close()


def _address(kind: str, tmp_path: Path) -> str:
    return str(tmp_path / "notify.sock") if kind == "path" else f"@deixis-test-{uuid.uuid4().hex}"


@pytest.fixture
def path_listener(tmp_path: Path) -> Iterator[NotifyListener]:
    lst = NotifyListener(str(tmp_path / "notify.sock"))
    yield lst
    lst.close()


def _start(service: str, env: dict[str, str]) -> subprocess.Popen[str]:
    return subprocess.Popen(
        deixis_cmd("run", service),
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        stdin=subprocess.DEVNULL,
    )


def _stop(proc: subprocess.Popen[str]) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err


# camera says ready explicitly, pointer implicitly (its first wait on a subscription).
@pytest.mark.parametrize(("service", "socket_kind"), [("camera", "path"), ("pointer", "abstract")])
def test_ready_watchdog_status_stopping_in_order(
    net: Net, hub: object, tmp_path: Path, service: str, socket_kind: str
) -> None:
    listener = NotifyListener(_address(socket_kind, tmp_path))
    try:
        _check_order(net, listener, service)
    finally:
        listener.close()


def _check_order(net: Net, listener: NotifyListener, service: str) -> None:
    env = dict(
        net.env,
        NOTIFY_SOCKET=listener.value,
        WATCHDOG_USEC="300000",  # pet every 0.15 s
        DEIXIS_STATUS_INTERVAL_S="0.2",
    )
    proc = _start(service, env)
    try:
        assert wait_until(lambda: listener.lines().count("WATCHDOG=1") >= 3, timeout=40), (
            listener.lines(),
            proc.poll(),
        )
        assert proc.poll() is None
    finally:
        err = _stop(proc)
    assert proc.returncode == 0, err[-2000:]
    assert wait_until(lambda: listener.index("STOPPING=1") >= 0, timeout=2)
    lines = listener.lines()
    ready, stopping = lines.index("READY=1"), lines.index("STOPPING=1")
    watchdogs = [i for i, line in enumerate(lines) if line == "WATCHDOG=1"]
    assert ready < watchdogs[0] and watchdogs[-1] < stopping, lines
    statuses = [line for line in lines if line.startswith("STATUS=")]
    assert any(s.startswith("STATUS=running: received") for s in statuses), statuses
    assert "published" in statuses[-1] and "stopping" in statuses[-1], statuses[-1]


def test_unreachable_router_is_reported_and_retried(
    net: Net, path_listener: NotifyListener
) -> None:
    listener = path_listener
    env = dict(
        net.env,
        NOTIFY_SOCKET=listener.value,
        DEIXIS_ZENOH__MODE="client",
        DEIXIS_ZENOH__RETRY_INITIAL_S="0.2",
        DEIXIS_ZENOH__RETRY_MAX_S="0.4",
    )
    proc = _start("pointer", env)
    router = None
    try:
        waiting = f"cannot reach Zenoh router {net.endpoint} (attempt 3)"
        assert wait_until(lambda: any(waiting in line for line in listener.lines()), timeout=40), (
            listener.lines()
        )
        assert any(line.startswith("EXTEND_TIMEOUT_USEC=") for line in listener.lines())
        assert "READY=1" not in listener.lines()
        assert proc.poll() is None
        # The router comes up late (a router PC that boots after the camera PC).
        import zenoh

        conf = zenoh.Config()
        conf.insert_json5("mode", '"router"')
        conf.insert_json5("listen/endpoints", json.dumps([net.endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        router = zenoh.open(conf)
        assert wait_until(lambda: listener.index("READY=1") >= 0, timeout=20), listener.lines()
    finally:
        err = _stop(proc)
        if router is not None:
            router.close()  # type: ignore[no-untyped-call]
    assert proc.returncode == 0, err[-2000:]
    assert f"cannot reach Zenoh router {net.endpoint}" in err
    assert "retrying in" in err


def test_stop_while_waiting_for_the_router_exits_0(net: Net) -> None:
    env = dict(net.env, DEIXIS_ZENOH__MODE="client")
    env["DEIXIS_ZENOH__CONNECT"] = json.dumps([f"tcp/127.0.0.1:{free_port()}"])
    proc = _start("pose", env)
    try:
        time.sleep(3.0)
        assert proc.poll() is None
    finally:
        err = _stop(proc)
    assert proc.returncode == 0, err[-2000:]
    assert "cannot reach Zenoh router" in err


def test_a_peer_cut_off_from_its_hub_says_so_until_it_is_back(
    net: Net, path_listener: NotifyListener
) -> None:
    listener = path_listener
    env = dict(net.env, NOTIFY_SOCKET=listener.value, DEIXIS_STATUS_INTERVAL_S="0.2")
    proc = _start("pointer", env)  # a peer: opens at once, Zenoh keeps dialling the hub
    hub = None
    try:
        cut_off = "no Zenoh router or peer reachable"
        assert wait_until(lambda: any(cut_off in line for line in listener.lines()), timeout=40), (
            listener.lines()
        )
        import zenoh

        conf = zenoh.Config()
        conf.insert_json5("mode", '"router"')
        conf.insert_json5("listen/endpoints", json.dumps([net.endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        hub = zenoh.open(conf)
        seen = len(listener.lines())

        def back() -> bool:
            later = [line for line in listener.lines()[seen:] if line.startswith("STATUS=")]
            return any(cut_off not in line for line in later)

        assert wait_until(back, timeout=30), listener.lines()[seen:]
    finally:
        err = _stop(proc)
        if hub is not None:
            hub.close()  # type: ignore[no-untyped-call]
    assert proc.returncode == 0, err[-2000:]
    assert "reaches the Zenoh network again" in err
