"""A RealSense recording (made camera-free with rs.software_device) played through the camera service."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from schemas import keys
from schemas.camera import Frame
from schemas.codec import decode
from services.sim.cell import SimulatedCell
from settings.sim import SimConfig
from tests.helpers.net import Net
from tests.helpers.paths import ROOT
from tests.helpers.processes import deixis_cmd

if os.environ.get("DEIXIS_REQUIRE_REALSENSE") != "1":
    pytest.importorskip("pyrealsense2", exc_type=ImportError)

pytestmark = pytest.mark.integration

W, H, N = 160, 120, 12


@pytest.fixture(scope="module")
def recording(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[Path, list[np.ndarray], list[np.ndarray]]:
    from services.camera.sources.recording import write_recording

    cell = SimulatedCell(SimConfig(), W, H, 30.0)
    frames = [cell.render(seq * 5) for seq in range(N)]
    path = tmp_path_factory.mktemp("rec") / "sim.db3"
    intr = cell.intrinsics
    write_recording(
        path,
        [(f.color, f.depth) for f in frames],
        fx=intr.fx,
        fy=intr.fy,
        ppx=intr.ppx,
        ppy=intr.ppy,
        depth_scale=cell.depth_scale,
        fps=30.0,
        pace=False,
    )
    return path, [f.color for f in frames], [f.depth for f in frames]


def test_playback_source_through_the_camera_service(net: Net, hub: object, recording) -> None:  # type: ignore[no-untyped-def]
    path, colors, depths = recording
    conf = zenoh.Config()
    conf.insert_json5("connect/endpoints", json.dumps([net.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    got: list[Frame] = []
    sub = session.declare_subscriber(
        keys.camera_frame("demo", "cam0"),
        lambda s: got.append(decode(s.payload.to_bytes(), Frame, str(s.encoding))),
    )
    proc = subprocess.run(
        deixis_cmd(
            "run",
            "camera",
            "--set",
            "camera.source=playback",
            "--set",
            f"camera.playback.path={path}",
            "--set",
            "camera.playback.realtime=false",
            "--set",
            f"camera.width={W}",
            "--set",
            f"camera.height={H}",
        ),
        cwd=ROOT,
        env=net.env,
        capture_output=True,
        text=True,
        timeout=60,
        stdin=subprocess.DEVNULL,
    )
    time.sleep(0.5)
    sub.undeclare()
    session.close()
    # A non-looping recording ends the service normally.
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "end of recording" in proc.stderr
    assert len(got) == N, f"{len(got)} of {N} frames"
    for i, frame in enumerate(got):
        assert frame.seq == i
        assert frame.info.source.startswith("playback")
        assert abs(frame.info.fx - 500.0 * min(W / 640, H / 480)) < 1e-3
        rgb = np.frombuffer(frame.color.data, np.uint8).reshape(H, W, 3)
        assert frame.depth is not None
        depth = np.frombuffer(frame.depth.data, "<u2").reshape(H, W)
        assert np.array_equal(rgb, colors[i])
        assert np.array_equal(depth, depths[i])
