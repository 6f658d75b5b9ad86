"""`deixis view` during a demo run, seen through a real Foxglove WebSocket client: the channels
it advertises, a SceneUpdate with the table and a ray decoded by the schema it sent, a colour
JPEG; garbage on its keys is counted and it keeps serving. And without the view extra, one line."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import time
from typing import Any

import cv2
import numpy as np
import pytest
import zenoh

from lab.view.client import SUBPROTOCOL, FoxgloveClient
from schemas import keys
from schemas.codec import decode
from schemas.status import ServiceStatus
from services.geometry import quat_to_matrix
from services.view.channels import topics
from tests.helpers.net import Net, free_port
from tests.helpers.paths import ROOT
from tests.helpers.processes import start_deixis, stop_deixis

pytestmark = pytest.mark.integration

TOPICS = topics("cam0")
SCHEMAS = {
    "tf": "foxglove.FrameTransforms",
    "scene": "foxglove.SceneUpdate",
    "color": "foxglove.CompressedImage",
    "depth": "foxglove.CompressedImage",
    "calibration": "foxglove.CameraCalibration",
    "projection": "foxglove.CompressedImage",
    "feedback": "foxglove.Log",
}


def _session(net: Net) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([net.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


async def _connect(url: str, timeout_s: float) -> FoxgloveClient:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return await FoxgloveClient(url).__aenter__()
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.3)


def _scene_with_ray(client: FoxgloveClient, payload: bytes) -> dict[str, Any] | None:
    update = client.decoder(TOPICS["scene"]).decode(payload)
    entities = {e.id: e for e in update.entities}
    hands = [e for i, e in entities.items() if i in ("hand/left", "hand/right")]
    rays = [e for e in hands if len(e.lines) >= 2]  # the arm, then the ray to the hit
    if "table" not in entities or not rays:
        return None
    return {"update": update, "table": entities["table"], "ray": rays[0]}


async def _watch(url: str, garbage: Any) -> dict[str, Any]:
    client = await _connect(url, 60)
    try:
        assert client.subprotocol == SUBPROTOCOL
        assert await client.wait_for(TOPICS.values(), 30), sorted(client.channels)
        await client.subscribe([TOPICS["scene"], TOPICS["color"], TOPICS["tf"]])
        found: dict[str, Any] = {}
        deadline = time.monotonic() + 60
        while {"scene", "color", "tf"} - set(found) and time.monotonic() < deadline:
            m = await client.next_message(1.0)
            if m is None:
                continue
            if m.topic == TOPICS["scene"] and "scene" not in found:
                got = _scene_with_ray(client, m.payload)
                if got is not None:
                    found["scene"] = got
            elif m.topic == TOPICS["tf"]:
                found["tf"] = client.decoder(m.topic).decode(m.payload).transforms[0]  # never empty
            elif m.topic == TOPICS["color"]:
                found["color"] = client.decoder(m.topic).decode(m.payload)
        await asyncio.to_thread(garbage)
        after = 0
        deadline = time.monotonic() + 10
        while after < 5 and time.monotonic() < deadline:
            m = await client.next_message(1.0)
            after += m is not None and m.topic == TOPICS["scene"]
        found["scenes_after_garbage"] = after
        found["channels"] = dict(client.channels)
        return found
    finally:
        await client.__aexit__()


def test_a_foxglove_client_sees_the_cell_and_garbage_is_counted(net: Net) -> None:
    port = free_port()
    up = start_deixis("up", "--seconds", "90", "--quiet", env=net.env)
    view = start_deixis("view", "--port", str(port), env=net.env)
    session = _session(net)
    statuses: list[ServiceStatus] = []
    sub = session.declare_subscriber(
        keys.status(net.settings().cell, "view"),
        lambda s: statuses.append(decode(s.payload.to_bytes(), ServiceStatus)),
    )
    right = keys.pointer_hand("demo", "cam0", "right")
    projection = keys.pointer_projection("demo", "cam0")

    def garbage() -> None:
        for _ in range(3):
            session.put(
                right, b"\x00not msgpack", encoding="application/msgpack;deixis.PointedPoint/3"
            )
            session.put(projection, b"not a jpeg", encoding="image/jpeg")
            time.sleep(0.05)

    try:
        found = asyncio.run(_watch(f"ws://127.0.0.1:{port}", garbage))
        time.sleep(2.5)  # a status after the garbage
    finally:
        sub.undeclare()
        session.close()
        code, _, err = stop_deixis(view)
        stop_deixis(up)
    assert code == 0, err[-3000:]
    channels = found["channels"]
    for name, topic in TOPICS.items():
        assert channels[topic].encoding == "protobuf", topic
        assert channels[topic].schema_name == SCHEMAS[name], topic
    scene = found["scene"]
    table = scene["table"]
    assert table.frame_id == "workplane"
    corners = [(p.x, p.y) for p in table.lines[0].points]
    np.testing.assert_allclose(corners, [(0, 0), (0, 0.6), (0.8, 0.6), (0.8, 0)], atol=0.03)
    ray = scene["ray"]
    assert ray.frame_id == "camera:cam0"
    arm, line = ray.lines[0], ray.lines[1]
    start, hit = line.points
    assert (start.x, start.y, start.z) == (arm.points[0].x, arm.points[0].y, arm.points[0].z)
    tf = found["tf"]
    assert (tf.parent_frame_id, tf.child_frame_id) == ("camera:cam0", "workplane")
    q = tf.rotation
    rot = quat_to_matrix(np.array([q.x, q.y, q.z, q.w]))
    offset = np.array([hit.x, hit.y, hit.z]) - [
        tf.translation.x,
        tf.translation.y,
        tf.translation.z,
    ]
    assert abs((rot.T @ offset)[2]) < 0.01  # the ray ends on the table the transform puts there
    color = found["color"]
    assert color.format == "jpeg" and color.frame_id == "camera:cam0"
    image = cv2.imdecode(np.frombuffer(color.data, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (480, 640, 3)
    assert found["scenes_after_garbage"] >= 5  # it kept serving
    last = statuses[-1]
    assert last.rejected.get(right, 0) >= 3, last.rejected
    assert last.rejected.get(projection, 0) >= 3, last.rejected
    assert last.rejected_reasons, last
    assert last.dropped.get(keys.camera_frame("demo", "cam0"), 0) > 0  # the 10 Hz throttle


HIDE_FOXGLOVE = """
import importlib.util, sys
real = importlib.util.find_spec
importlib.util.find_spec = lambda name, *a: None if name == "foxglove" else real(name, *a)
from cli.main import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("argv", [["view"], ["run", "view"]])
def test_without_the_view_extra_it_says_so_in_one_line(argv: list[str]) -> None:
    result = subprocess.run(
        [sys.executable, "-c", HIDE_FOXGLOVE, *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'deixis[view]'" in lines[0], result.stderr
    assert "foxglove-sdk" in lines[0]
