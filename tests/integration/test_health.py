"""`deixis health SERVICE` (the containers' health check): 0 for a running service, else 1."""

from __future__ import annotations

import json
import signal
import subprocess
import time

import pytest

from tests.helpers.net import Net, free_port
from tests.helpers.paths import ROOT
from tests.helpers.processes import deixis_cmd, last_json_line, run_deixis

pytestmark = pytest.mark.integration


def test_running_service_is_healthy_absent_one_is_not(net: Net, hub: object) -> None:
    proc = subprocess.Popen(
        deixis_cmd("run", "pointer"),
        cwd=ROOT,
        env=net.env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 40
        while True:
            result = run_deixis("health", "pointer", env=net.env, timeout=30)
            if result.returncode == 0 or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        assert result.returncode == 0, result.stdout + result.stderr
        report = last_json_line(result.stdout)
        assert report["healthy"] is True and report["state"] == "running"
        absent = run_deixis("health", "camera", "--timeout", "1", env=net.env, timeout=30)
        assert absent.returncode == 1
        assert "no status on deixis/demo/status/camera" in last_json_line(absent.stdout)["reason"]
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=15)
    assert proc.returncode == 0


def test_no_router_is_unhealthy(net: Net) -> None:
    env = dict(net.env, DEIXIS_ZENOH__MODE="client")
    env["DEIXIS_ZENOH__CONNECT"] = json.dumps([f"tcp/127.0.0.1:{free_port()}"])
    result = run_deixis("health", "pointer", env=env, timeout=30)
    assert result.returncode == 1
    assert "cannot open a Zenoh session" in last_json_line(result.stdout)["reason"]
