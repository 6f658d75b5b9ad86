"""Camera source `mcap`: the camera service plays a recording's frames (the recorded images, its
own seq and stamps) and offers the recording's workspace, published and answered to queries."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest
import zenoh

from schemas import keys
from schemas.camera import CameraInfo, Frame
from schemas.codec import decode, encode
from schemas.workspace import Workspace
from services.camera.sources.synthetic import SyntheticSource
from services.mcaplog.writer import McapLogWriter
from services.runtime.images import depth_image, rgb_image
from settings.sim import SimConfig
from tests.helpers.net import Net
from tests.helpers.paths import ROOT
from tests.helpers.processes import deixis_cmd

pytestmark = pytest.mark.integration

W, H, N = 160, 120, 10
#: A recorded cell with another name: the source plays it into this cell's keys.
RECORDED_CELL = "lab"


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Frame], Workspace]:
    source = SyntheticSource(SimConfig(), "cam0", W, H, 30.0)
    info = source.open()
    table = source.workspace()
    frames = []
    path = tmp_path_factory.mktemp("rec") / "cell.mcap"
    t0 = time.time_ns()
    with McapLogWriter(path) as writer:
        payload, enc = encode(table)
        writer.write(keys.workspace(RECORDED_CELL), enc, payload, t0)
        for seq in range(N):
            source.seek(seq * 7)
            capture = source.read()
            frame = Frame(
                camera_id="cam0",
                seq=100 + seq,
                stamp=capture.stamp,
                info=info,
                color=rgb_image(capture.color),
                depth=None if capture.depth is None else depth_image(capture.depth),
            )
            frame = decode(encode(frame)[0], Frame)  # own its bytes (the capture is reused)
            frames.append(frame)
            payload, enc = encode(frame)
            writer.write(
                keys.camera_frame(RECORDED_CELL, "cam0"), enc, payload, t0 + seq * 33_000_000
            )
    source.close()
    return path, frames, table


def test_the_camera_plays_the_recorded_frames_and_table(
    net: Net, hub: object, recording: tuple[Path, list[Frame], Workspace]
) -> None:
    path, recorded, table = recording
    conf = zenoh.Config()
    conf.insert_json5("connect/endpoints", json.dumps([net.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    got: list[Frame] = []
    tables: list[Workspace] = []
    sub = session.declare_subscriber(
        keys.camera_frame("demo", "cam0"),
        lambda s: got.append(decode(s.payload.to_bytes(), Frame, str(s.encoding))),
    )
    wsub = session.declare_subscriber(
        keys.workspace("demo"),
        lambda s: tables.append(decode(s.payload.to_bytes(), Workspace, str(s.encoding))),
    )
    proc = subprocess.Popen(
        deixis_cmd(
            "run", "camera",
            "--set", "camera.source=mcap",
            "--set", f"camera.mcap.path={path}",
            "--set", "camera.mcap.loop=true",
            "--set", f"camera.width={W}", "--set", f"camera.height={H}",
        ),
        cwd=ROOT, env=net.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        stdin=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while len(got) < 2 * N + 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        answered = [
            decode(r.ok.payload.to_bytes(), Workspace, str(r.ok.encoding))
            for r in session.get(keys.workspace("demo"), timeout=2.0)
            if r.ok is not None
        ]
        infos = [
            decode(r.ok.payload.to_bytes(), CameraInfo, str(r.ok.encoding))
            for r in session.get(keys.camera_info("demo", "cam0"), timeout=2.0)
            if r.ok is not None
        ]
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
        sub.undeclare()  # type: ignore[no-untyped-call]
        wsub.undeclare()  # type: ignore[no-untyped-call]
        session.close()  # type: ignore[no-untyped-call]
    assert proc.returncode == 0, err[-2000:]
    assert len(got) >= 2 * N + 2, f"{len(got)} frames"
    # its own seq from 0, the recorded images in order, looping
    assert [f.seq for f in got[: 2 * N]] == list(range(2 * N))
    for i, frame in enumerate(got[: 2 * N]):
        want = recorded[i % N]
        assert bytes(frame.color.data) == bytes(want.color.data)
        assert frame.depth is not None and want.depth is not None
        assert bytes(frame.depth.data) == bytes(want.depth.data)
        assert frame.info.source == f"mcap:{path}"
        assert frame.stamp > want.stamp  # restamped with the host clock when played
    # paced on the recorded 33 ms schedule (real time by default)
    span = got[N - 1].stamp - got[0].stamp
    assert span == pytest.approx((N - 1) * 0.033, abs=0.1)
    assert tables and tables[0].corners == table.corners
    assert answered and answered[0].corners == table.corners
    assert infos and infos[0].source == f"mcap:{path}"


def test_a_recording_without_the_camera_stops_the_service_saying_so(
    net: Net, tmp_path: Path
) -> None:
    path = tmp_path / "other.mcap"
    with McapLogWriter(path) as writer:
        writer.write("deixis/demo/x", "zenoh/bytes", b"x", 1)
    proc = subprocess.run(
        deixis_cmd("run", "camera", "--set", "camera.source=mcap", "--set", f"camera.mcap.path={path}"),
        cwd=ROOT, env=net.env, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert proc.returncode == 3, proc.stderr[-2000:]
    assert "has no frames of camera cam0" in proc.stderr
