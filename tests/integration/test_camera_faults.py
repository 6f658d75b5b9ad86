"""A camera that loses frames, sends one depth frame of the wrong size and goes away for 3 s,
under `deixis up` (camera.faults on the synthetic source): the camera says `waiting` with the
reason while it reconnects with backoff, the pointer rejects the bad frame by name and never
points from a stale frame, and pointing resumes by itself once the camera is back."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh

from schemas import keys
from schemas.camera import Frame
from schemas.codec import decode
from schemas.pointer import PointedPoint
from schemas.status import ServiceStatus
from services.runtime.session import build_config
from settings.zenoh import ZenohSettings
from tests.helpers.net import Net
from tests.helpers.processes import last_json_line, start_deixis, stop_deixis

pytestmark = pytest.mark.integration


def rs_available() -> None:
    """Skip without pyrealsense2, unless a CI job requires it (DEIXIS_REQUIRE_REALSENSE=1)."""
    if os.environ.get("DEIXIS_REQUIRE_REALSENSE") != "1":
        pytest.importorskip("pyrealsense2", exc_type=ImportError)


DISCONNECT_AT_S = 8.0
DISCONNECT_S = 3.0
#: Points must come back this soon after the camera's frames do.
RESUME_S = 2.0


class Watch:
    """Arrival times of frames and points, and every camera and pointer status."""

    def __init__(self, endpoint: str) -> None:
        self.session = zenoh.open(
            build_config(ZenohSettings(mode="peer", connect=[endpoint], listen=[]))
        )
        self.lock = threading.Lock()
        self.frames: list[float] = []
        self.points: list[tuple[float, PointedPoint]] = []
        self.status: list[tuple[float, ServiceStatus]] = []
        self.subs = [
            self.session.declare_subscriber(keys.camera_frame("demo", "cam0"), self._frame),
            self.session.declare_subscriber(keys.pointer_hand("demo", "cam0", "right"), self._pt),
            self.session.declare_subscriber(keys.status_all("demo"), self._status),
        ]

    def _frame(self, sample: zenoh.Sample) -> None:
        decode(sample.payload.to_bytes(), Frame, str(sample.encoding))
        with self.lock:
            self.frames.append(time.monotonic())

    def _pt(self, sample: zenoh.Sample) -> None:
        pt = decode(sample.payload.to_bytes(), PointedPoint, str(sample.encoding))
        with self.lock:
            self.points.append((time.monotonic(), pt))

    def _status(self, sample: zenoh.Sample) -> None:
        st = decode(sample.payload.to_bytes(), ServiceStatus, str(sample.encoding))
        with self.lock:
            self.status.append((time.monotonic(), st))

    def of(self, service: str) -> list[tuple[float, ServiceStatus]]:
        with self.lock:
            return [(t, st) for t, st in self.status if st.service == service]

    def close(self) -> None:
        for sub in self.subs:
            sub.undeclare()
        self.session.close()  # type: ignore[no-untyped-call]


def test_camera_faults_are_survived_and_reported(net: Net) -> None:
    faults = [
        "camera.faults.drop_every=40",
        "camera.faults.wrong_depth_size_at=[45]",
        f"camera.faults.disconnect_at=[{DISCONNECT_AT_S}]",
        f"camera.faults.disconnect_s={DISCONNECT_S}",
        'services=["camera", "pose", "pointer"]',
    ]
    sets = [a for f in faults for a in ("--set", f)]
    up = start_deixis("up", "--seconds", "26", "--json", *sets, env=net.env)
    watch = Watch(net.endpoint)
    try:
        out, err = up.communicate(timeout=120)  # `up --seconds` ends by itself
        code = up.returncode
    finally:
        if up.poll() is None:
            stop_deixis(up)
        watch.close()
    assert code == 0, err[-3000:]
    summary: dict[str, Any] = last_json_line(out)
    assert all(s["exit_code"] == 0 for s in summary["services"].values()), summary["services"]

    # The outage: the longest gap between frames is the disconnect (and the backoff after it).
    gaps = [(b - a, b) for a, b in zip(watch.frames, watch.frames[1:], strict=False)]
    gap, back = max(gaps)
    assert DISCONNECT_S - 0.5 <= gap <= DISCONNECT_S + 3.0, gap
    # The camera said so while it lasted, with the reason, and counted it after.
    camera = watch.of("camera")
    waiting = [st for t, st in camera if st.state == "waiting" and back - gap < t < back]
    assert waiting, [(st.state, st.detail) for _, st in camera]
    assert any("injected disconnect" in st.detail for st in waiting), waiting[-1].detail
    assert any("reconnecting" in st.detail or "reopen" in st.detail for st in waiting)
    last = camera[-1][1]
    assert last.state in ("running", "stopping"), last
    assert last.metrics["camera_outages"] >= 1, last.metrics
    assert last.metrics["reconnects"] >= 1, last.metrics
    assert last.metrics["camera_last_outage_s"] >= DISCONNECT_S - 0.5, last.metrics
    assert last.metrics["fault_drop"] >= 1, last.metrics
    assert last.metrics["fault_wrong_depth_size"] == 1, last.metrics

    # Pointing resumed by itself, and no point was made from a frame older than a few periods.
    after = [t for t, _ in watch.points if t > back]
    assert after, "no point after the camera came back"
    resumed = after[0] - back
    print(f"camera gap {gap:.2f} s; first point {resumed:.2f} s after the first frame back")
    assert resumed <= RESUME_S, resumed
    ages = [pt.stamp - pt.frame_stamp for _, pt in watch.points]
    assert max(ages) < 1.0, max(ages)
    # The half-size depth frame reached pose and the pointer, which rejected it by kind.
    frame_key = keys.camera_frame("demo", "cam0")
    for name in ("pose", "pointer"):
        st = watch.of(name)[-1][1]
        assert st.rejected.get(frame_key) == 1, (name, st.rejected)
        assert st.rejected_reasons.get("size_mismatch") == 1, (name, st.rejected_reasons)


def test_a_realsense_recording_closed_and_reopened_by_the_camera_service(
    net: Net, hub: object, tmp_path: Path
) -> None:
    """The RealSense code path (librealsense playback of a software-device recording): the
    camera's pipeline is stopped at a disconnect and started again by the service's reopen."""
    rs_available()
    from services.camera.sources.recording import write_recording

    w, h = 64, 48
    frames = [
        (np.full((h, w, 3), i, np.uint8), np.full((h, w), 1000 + i, np.uint16)) for i in range(30)
    ]
    path = tmp_path / "rec.db3"
    write_recording(
        path, frames, fx=50.0, fy=50.0, ppx=32.0, ppy=24.0, depth_scale=0.001, fps=30.0, pace=False
    )
    watch = Watch(net.endpoint)
    sets = [
        "camera.source=playback",
        f"camera.playback.path={path}",
        "camera.playback.loop=true",
        f"camera.width={w}",
        f"camera.height={h}",
        "camera.faults.disconnect_at=[2.0]",
        "camera.faults.disconnect_s=1.5",
    ]
    cam = start_deixis("run", "camera", *[a for x in sets for a in ("--set", x)], env=net.env)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            camera = watch.of("camera")
            if camera and camera[-1][1].metrics.get("camera_outages", 0) >= 1:
                break
            time.sleep(0.2)
        time.sleep(1.0)
    finally:
        code, _, err = stop_deixis(cam)
        watch.close()
    assert code == 0, err[-3000:]
    camera = watch.of("camera")
    assert any(st.state == "waiting" and "injected disconnect" in st.detail for _, st in camera), [
        (st.state, st.detail) for _, st in camera
    ]
    last = camera[-1][1]
    assert last.metrics["reconnects"] >= 1 and last.metrics["camera_outages"] >= 1, last.metrics
    gaps = [(b - a, b) for a, b in zip(watch.frames, watch.frames[1:], strict=False)]
    gap, back = max(gaps)
    assert gap >= 1.0, gap
    assert sum(1 for t in watch.frames if t > back) >= 10  # replaying again
    assert "reopened after" in err
