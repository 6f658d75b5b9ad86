"""Multi-host layout on one machine: the services are Zenoh clients of a separate router process
(`deixis router`), with no hub and no peer links, and the `deixis up` scenario still works."""

from __future__ import annotations

import json
import os
import subprocess
from collections.abc import Iterator

import pytest

from schemas import keys
from tests.helpers.net import TEST_POSE_BACKEND, free_port
from tests.helpers.paths import ROOT
from tests.helpers.processes import deixis_cmd, last_json_line, run_deixis

pytestmark = pytest.mark.integration


@pytest.fixture
def router() -> Iterator[str]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen(
        deixis_cmd("router", "--listen", endpoint),
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()
        assert endpoint in line, line + proc.stderr.read()
        yield endpoint
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0


def test_up_with_every_service_a_client_of_one_router(router: str) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("DEIXIS_")}
    env.update(
        PYTHONUNBUFFERED="1",
        DEIXIS_POSE__BACKEND=TEST_POSE_BACKEND,
        DEIXIS_ZENOH__MODE="client",
        DEIXIS_ZENOH__CONNECT=json.dumps([router]),
        DEIXIS_ZENOH__LISTEN="[]",
        # Were a hub opened by mistake, it would not collide with another test's.
        DEIXIS_ZENOH__HUB=f"tcp/127.0.0.1:{free_port()}",
    )
    result = run_deixis("up", "--seconds", "14", "--json", env=env, timeout=90)
    assert result.returncode == 0, result.stderr[-3000:]
    assert f"router ['{router}']" in result.stderr
    summary = last_json_line(result.stdout)
    assert all(s["exit_code"] == 0 for s in summary["services"].values()), summary["services"]
    assert {"camera", "pose", "pointer"} <= set(summary["services"])
    stats = summary["pointer"]["right"]
    assert stats["samples"] >= 50, stats
    assert stats["evaluated"] >= 20, stats
    assert 0.0 < stats["mean_error_m"] < 0.12, stats
    messages = summary["messages"]
    assert messages[keys.camera_frame("demo", "cam0")] >= 100
    assert messages[keys.pointer_hand("demo", "cam0", "right")] >= 50
    # Every service published its status through the router.
    for service in summary["services"]:
        assert messages.get(keys.status("demo", service), 0) >= 3, service
