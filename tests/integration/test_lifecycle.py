"""One service as systemd runs it: clean stop on signals, clear refusals of bad settings."""

from __future__ import annotations

import signal
import time

import pytest

from tests.helpers.net import Net
from tests.helpers.processes import run_deixis, start_deixis

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
@pytest.mark.parametrize("service", ["pointer", "camera"])
def test_service_stops_on_signal_with_exit_0_within_2s(net: Net, service: str, sig: int) -> None:
    proc = start_deixis("run", service, env=net.env)
    try:
        time.sleep(4.0)
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        t0 = time.monotonic()
        proc.send_signal(sig)
        proc.wait(timeout=10)
        elapsed = time.monotonic() - t0
        assert proc.returncode == 0, proc.stderr.read() if proc.stderr else ""
        assert elapsed < 2.0, f"took {elapsed:.2f} s to stop"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_bad_setting_stops_with_the_field_named(net: Net) -> None:
    result = run_deixis("run", "camera", "--set", "camera.fps=fast", env=net.env, timeout=30)
    assert result.returncode == 2
    assert "camera.fps" in result.stderr
    result = run_deixis("up", "--set", "pointer.filter=kalman", "--seconds", "1", env=net.env)
    assert result.returncode == 2 and "pointer.filter" in result.stderr
    result = run_deixis("run", "camera", "--cell", "/nonexistent/cell.toml", env=net.env)
    assert result.returncode == 2 and "/nonexistent/cell.toml" in result.stderr
    result = run_deixis("run", "teleporter", env=net.env)
    assert result.returncode == 2 and "unknown service" in result.stderr


def test_missing_camera_says_so_and_exits_non_zero(net: Net) -> None:
    result = run_deixis(
        "run", "camera", "--set", "camera.source=realsense", env=net.env, timeout=60
    )
    assert result.returncode == 3, result.stderr
    assert "RealSense" in result.stderr


def test_playback_without_a_path_is_refused(net: Net) -> None:
    result = run_deixis("run", "camera", "--set", "camera.source=playback", env=net.env, timeout=30)
    assert result.returncode == 3 and "camera.playback.path" in result.stderr
