"""Every service that uses the workspace follows a published one: the pointer, the
orchestrator, the view and the ROS 2 node each answer the workspace query with the new table,
so a calibrator's count says all of them (the camera's own simulated table steps aside)."""

from __future__ import annotations

import asyncio
from functools import partial

import numpy as np
import pytest

from services.calibrate.publish import publish_workspace
from services.runtime.node import Node
from services.sim import SimConfig
from services.sim.scene import board_corners_camera
from services.workspace.model import WorkspaceModel
from tests.helpers.net import Net
from tests.helpers.processes import (
    last_json_line,
    run_deixis,
    start_deixis,
    stop_deixis,
    wait_until,
)

pytestmark = pytest.mark.integration

FOLLOWERS = ["pointer", "orchestrator", "view", "ros2"]


def _healthy(net: Net, service: str) -> bool:
    return run_deixis("health", service, env=net.env, timeout=60).returncode == 0


async def _publish(net: Net, model: WorkspaceModel) -> int:
    node = Node("test-calibrator", net.settings(), announce=False)
    try:
        return await publish_workspace(node, model, confirm_s=10.0)
    finally:
        await node.close()


def test_a_published_workspace_is_taken_by_every_service_that_uses_it(net: Net) -> None:
    services = '["camera", "pointer", "orchestrator", "view", "ros2"]'
    up = start_deixis(
        "up", "--seconds", "120", "--json", "--quiet",
        "--set", f"services={services}", "--set", "view.port=0",
        env=net.env,
    )  # fmt: skip
    try:
        for name in FOLLOWERS:  # each is up (the hub first: up takes seconds under load)
            assert wait_until(partial(_healthy, net, name), 90, interval=1.0), name
        moved = WorkspaceModel.from_corners(
            "cam0", board_corners_camera(SimConfig()) + np.array([0.0, 0.0, 0.01]), "aruco"
        )
        counted = 0
        for _ in range(5):  # the last follower may still be fetching the sim's table
            counted = asyncio.run(_publish(net, moved))
            if counted == len(FOLLOWERS):
                break
        assert counted == len(FOLLOWERS)
    finally:
        code, out, err = stop_deixis(up, timeout=60)
    assert code == 0, err[-3000:]
    assert last_json_line(out)["workspace"]["source"] == "aruco"
    assert "Traceback" not in err
