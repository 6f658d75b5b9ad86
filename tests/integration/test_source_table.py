"""A camera source that knows its table (the simulated cell) publishes it as a Workspace; the
pointer, with no workspace configured, takes it from the network, and a calibrator's table
supersedes the source's. With no table anywhere the pointer waits and says how to give it one."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import zenoh

from schemas import keys
from schemas.codec import decode, encode
from schemas.status import ServiceStatus
from schemas.workspace import Workspace
from services.sim import SimConfig
from services.sim.scene import board_corners_camera
from services.workspace.model import WorkspaceModel
from services.workspace.startup import FIRST_LOG_S
from tests.helpers.net import Net
from tests.helpers.processes import start_deixis, stop_deixis, wait_until

pytestmark = pytest.mark.integration

CELL = "demo"
TRUE_CORNERS = board_corners_camera(SimConfig())


def _client(net: Net) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([net.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def _answers(session: zenoh.Session) -> list[Workspace]:
    return [
        decode(r.ok.payload.to_bytes(), Workspace)
        for r in session.get(keys.workspace(CELL), timeout=1.5)
        if r.ok is not None
    ]


def test_the_simulated_camera_serves_its_table_until_a_calibrator_publishes_one(
    net: Net, hub: object
) -> None:
    camera = start_deixis("run", "camera", env=net.env)
    session = _client(net)
    try:
        assert wait_until(lambda: bool(_answers(session)), 30), "the camera served no table"
        (table,) = _answers(session)
        assert table.source == "sim" and table.camera_id == "cam0"
        assert np.allclose([c.as_tuple() for c in table.corners], TRUE_CORNERS)
        calibrated = WorkspaceModel.from_corners(
            "cam0", np.add(TRUE_CORNERS, [0.0, 0.0, 0.01]), "aruco"
        )
        payload, encoding = encode(calibrated.to_message())
        session.put(keys.workspace(CELL), payload, encoding=zenoh.Encoding(encoding))
        # The source's own table steps aside: nobody but a calibrated service answers now.
        assert wait_until(lambda: not _answers(session), 10)
    finally:
        session.close()
        code, _, err = stop_deixis(camera)
    assert code == 0, err[-2000:]


def test_a_pointer_with_no_table_anywhere_waits_says_why_then_takes_a_published_one(
    net: Net, hub: object
) -> None:
    pointer = start_deixis(
        "run", "pointer", "--set", "camera.source=playback", "--set", "status_interval_s=0.3",
        env=net.env,
    )  # fmt: skip
    session = _client(net)
    statuses: list[ServiceStatus] = []
    sub = session.declare_subscriber(
        keys.status(CELL, "pointer"),
        lambda s: statuses.append(decode(s.payload.to_bytes(), ServiceStatus)),
    )
    try:
        assert wait_until(lambda: bool(statuses), 30), "the pointer published no status"
        time.sleep(FIRST_LOG_S + 1.0)  # long enough to say what it waits for
        # Up and counting input, but with no table to point on.
        assert statuses[-1].state == "running"
        assert statuses[-1].metrics.get("workspace") == 0.0
        table = WorkspaceModel.from_corners("cam0", TRUE_CORNERS, "aruco").to_message()
        payload, encoding = encode(table)

        def offered() -> bool:
            session.put(keys.workspace(CELL), payload, encoding=zenoh.Encoding(encoding))
            return statuses[-1].metrics.get("workspace") == 1.0

        assert wait_until(offered, 20, interval=0.5), "the pointer never started"
        (served,) = _answers(session)
        assert served.source == "aruco"
    finally:
        sub.undeclare()
        session.close()
        code, _, err = stop_deixis(pointer)
    assert code == 0, err[-2000:]
    assert "no workspace for camera cam0 after" in err
    assert "deixis calibrate aruco" in err
