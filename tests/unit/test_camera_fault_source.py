"""camera.faults over a real RealSense recording (made camera-free with rs.software_device and
replayed by librealsense): lost captures, a depth frame of half the size, stalls, and a
disconnect that fails reads and reopens until it is over, then replays again."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

if os.environ.get("DEIXIS_REQUIRE_REALSENSE") != "1":
    pytest.importorskip("pyrealsense2", exc_type=ImportError)

from services.camera.sources.base import SourceError, SourceLost
from services.camera.sources.faults import CaptureDropped, FaultySource
from services.camera.sources.playback import PlaybackSource
from services.camera.sources.recording import write_recording
from settings.camera import CameraFaults

W, H, N = 64, 48, 12


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Depth pixel (0, 0) carries the frame's index."""
    frames = []
    for i in range(N):
        color = np.full((H, W, 3), i * 10, np.uint8)
        depth = np.full((H, W), 1000, np.uint16)
        depth[0, 0] = i
        frames.append((color, depth))
    path = tmp_path_factory.mktemp("faults") / "rec.db3"
    write_recording(
        path, frames, fx=50.0, fy=50.0, ppx=32.0, ppy=24.0, depth_scale=0.001, fps=30.0, pace=False
    )
    return path


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def playback(path: Path) -> PlaybackSource:
    return PlaybackSource(path, "cam0", realtime=False, loop=True)


def test_no_faults_is_not_enabled() -> None:
    assert not CameraFaults().enabled
    assert not CameraFaults(stall_s=1.0).enabled  # a stall needs its period too
    assert CameraFaults(stall_s=1.0, every_s=5.0).enabled
    assert CameraFaults(drop_every=3).enabled
    assert CameraFaults(disconnect_at=[4.0]).enabled


def test_every_third_capture_is_lost(recording: Path) -> None:
    source = FaultySource(playback(recording), CameraFaults(drop_every=3))
    source.open()
    got: list[int] = []
    try:
        for _ in range(8):
            try:
                capture = source.read()
            except CaptureDropped:
                continue
            assert capture.depth is not None
            got.append(int(capture.depth[0, 0]))
    finally:
        source.close()
    assert got == [0, 1, 3, 4, 6, 7]
    assert source.injected == {"drop": 2}


def test_one_depth_frame_comes_at_half_the_size(recording: Path) -> None:
    source = FaultySource(playback(recording), CameraFaults(wrong_depth_size_at=[2]))
    source.open()
    try:
        shapes = [c.depth.shape for c in (source.read() for _ in range(3)) if c.depth is not None]
    finally:
        source.close()
    assert shapes == [(H, W), (H // 2, W // 2), (H, W)]


def test_a_stall_blocks_the_read(recording: Path) -> None:
    clock = Clock()
    source = FaultySource(playback(recording), CameraFaults(stall_s=0.3, every_s=5.0), clock)
    source.open()
    try:
        start = time.monotonic()
        source.read()
        assert time.monotonic() - start < 0.3  # not yet
        clock.t += 5.0
        start = time.monotonic()
        source.read()
        assert time.monotonic() - start >= 0.3
        start = time.monotonic()
        source.read()
        assert time.monotonic() - start < 0.3  # the next one is 5 s later
    finally:
        source.close()
    assert source.injected == {"stall": 1}


def test_a_disconnect_fails_reads_and_reopens_until_it_is_over(recording: Path) -> None:
    clock = Clock()
    faults = CameraFaults(disconnect_at=[2.0], disconnect_s=3.0)
    source = FaultySource(playback(recording), faults, clock)
    source.open()
    try:
        source.read()
        clock.t += 2.5
        with pytest.raises(SourceLost, match="injected disconnect"):
            source.read()
        source.close()  # as the camera service does before reopening
        with pytest.raises(SourceError, match="unreachable"):
            source.open()
        clock.t += 2.6  # past the end of the disconnect
        info = source.open()
        assert (info.width, info.height) == (W, H)
        capture = source.read()
        assert capture.depth is not None and capture.depth.shape == (H, W)
    finally:
        source.close()


def test_close_ends_a_stall_at_once(recording: Path) -> None:
    import threading

    source = FaultySource(playback(recording), CameraFaults(stall_s=30.0, every_s=0.001))
    source.open()
    errors: list[BaseException] = []

    def reader() -> None:
        try:
            time.sleep(0.01)
            source.read()
        except BaseException as exc:
            errors.append(exc)

    thread = threading.Thread(target=reader)
    thread.start()
    time.sleep(0.3)
    source.close()
    thread.join(timeout=5)
    assert not thread.is_alive()
    assert len(errors) == 1 and isinstance(errors[0], SourceError)
