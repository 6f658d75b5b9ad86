"""The pose service process: unusable models stop it at start (exit 3, file named); bad frames
are counted and dropped while it keeps serving good ones; track ids and status metrics."""

from __future__ import annotations

import subprocess
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import zenoh
from onnx import TensorProto

from schemas import keys
from schemas.camera import CameraInfo, Frame, Image
from schemas.codec import decode, encode, packb
from schemas.pose import People2D
from schemas.status import ServiceStatus
from tests.helpers.net import Net
from tests.helpers.paths import DATA, ROOT
from tests.helpers.pose_graphs import identity_graph
from tests.helpers.processes import deixis_cmd, run_deixis, wait_until

pytestmark = pytest.mark.integration

CAM = "cam0"


#: Per backend: a graph of the wrong signature, and what its error must spell out.
UNUSABLE = {
    "movenet": (TensorProto.UINT8, None, ["uint8 [1, ?, ?, 3]"]),
    "blazepose": (
        TensorProto.FLOAT,
        [1, 3, 256, 256],
        ["BlazePose landmark", "float [1, 256, 256, 3]"],
    ),
}


@pytest.mark.parametrize("backend", sorted(UNUSABLE))
@pytest.mark.parametrize("kind", ["missing", "corrupt", "wrong_signature"])
def test_unusable_model_stops_the_service_at_start(
    net: Net, hub: object, tmp_path: Path, backend: str, kind: str
) -> None:
    dtype, shape, needs = UNUSABLE[backend]
    path = tmp_path / f"{backend}-{kind}.onnx"
    if kind == "corrupt":
        path.write_bytes(bytes(range(256)) * 40)
    elif kind == "wrong_signature":
        identity_graph(path, dtype, shape)
    result = run_deixis(
        "run",
        "pose",
        "--set",
        f"pose.backend={backend}",
        "--set",
        f"pose.model={path}",
        env=net.env,
        timeout=60,
    )
    assert result.returncode == 3, result.stderr[-2000:]
    expected = {
        "missing": "does not exist",
        "corrupt": "not a loadable ONNX model",
        "wrong_signature": "wrong signature",
    }[kind]
    assert str(path) in result.stderr and expected in result.stderr, result.stderr[-2000:]
    for need in needs:  # what the model needs, spelled out
        assert need in result.stderr, result.stderr[-2000:]


def _info(width: int, height: int) -> CameraInfo:
    return CameraInfo(
        camera_id=CAM,
        width=width,
        height=height,
        fx=500,
        fy=500,
        ppx=width / 2,
        ppy=height / 2,
        depth_scale=0.001,
        fps=30,
    )


def _frame(seq: int, color: Image, info: CameraInfo | None = None) -> Frame:
    return Frame(
        camera_id=CAM,
        seq=seq,
        stamp=time.time(),
        info=info or _info(color.width, color.height),
        color=color,
    )


class Watch:
    """People2D and pose status seen by the test's own session."""

    def __init__(self, hub: zenoh.Session, cell: str) -> None:
        self.people: dict[int, People2D] = {}
        self.status: ServiceStatus | None = None
        self._lock = threading.Lock()
        self._subs = [
            hub.declare_subscriber(keys.pose_people(cell, CAM), self._on_people),
            hub.declare_subscriber(keys.status(cell, "pose"), self._on_status),
        ]

    def _on_people(self, sample: zenoh.Sample) -> None:
        msg = decode(sample.payload.to_bytes(), People2D)
        with self._lock:
            self.people[msg.frame_seq] = msg

    def _on_status(self, sample: zenoh.Sample) -> None:
        self.status = decode(sample.payload.to_bytes(), ServiceStatus)

    def reasons(self) -> dict[str, int]:
        return dict(self.status.rejected_reasons) if self.status else {}

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


def test_bad_frames_are_counted_and_dropped_and_good_ones_served(
    net: Net, hub: zenoh.Session
) -> None:
    bgr = cv2.imread(str(DATA / "basketball1.png"), cv2.IMREAD_COLOR)
    rgb = np.ascontiguousarray(bgr[:, :, ::-1])
    good = Image(encoding="rgb8", width=640, height=480, data=rgb.tobytes())
    ok, jpeg = cv2.imencode(".jpg", bgr)
    assert ok
    frame_key = keys.camera_frame("demo", CAM)
    watch = Watch(hub, "demo")
    proc = subprocess.Popen(
        deixis_cmd(
            "run", "pose", "--set", "pose.backend=movenet", "--set", "status_interval_s=0.2"
        ),
        cwd=ROOT,
        env=net.env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        stdin=subprocess.DEVNULL,
    )

    def put(frame: Frame | bytes, encoding: str | None = None) -> None:
        if isinstance(frame, Frame):
            payload, encoding = encode(frame)
        else:
            payload = frame
        hub.put(frame_key, payload, encoding=zenoh.Encoding(encoding or ""))

    def rejected(kind: str, payload: Frame | bytes, encoding: str | None = None) -> None:
        before = watch.reasons().get(kind, 0)
        put(payload, encoding)
        assert wait_until(lambda: watch.reasons().get(kind, 0) > before, 10), (
            kind,
            watch.reasons(),
        )

    try:
        # Until the service has its model and subscription, frames go nowhere: keep offering one.
        seq = 0
        deadline = time.monotonic() + 40
        while not watch.people and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()[1][-2000:]
            put(_frame(seq, good))
            seq += 1
            time.sleep(0.3)
        assert watch.people, "pose never answered"
        first = next(iter(watch.people.values()))
        assert first.backend == "movenet" and len(first.people) == 2
        assert sorted(p.track_id for p in first.people if p.track_id) == [1, 2]

        rejected(
            "bad_jpeg",
            _frame(100, Image(encoding="jpeg", width=640, height=480, data=b"\xff\xd8 not a jpeg")),
        )
        rejected(
            "size_mismatch",
            _frame(101, Image(encoding="jpeg", width=320, height=240, data=jpeg.tobytes())),
        )
        # Raw pixels that do not fill the stated size: refused by the Frame schema itself.
        raw = _frame(102, good).model_dump(mode="python")
        raw["color"]["data"] = raw["color"]["data"][:1000]
        before = sum(watch.status.rejected.values()) if watch.status else 0
        put(packb(raw), encode(_frame(0, good))[1])
        assert wait_until(
            lambda: watch.status is not None and sum(watch.status.rejected.values()) > before, 10
        )
        rejected(
            "wrong_camera",
            Frame(
                camera_id="other",
                seq=103,
                stamp=time.time(),
                info=_info(640, 480).model_copy(update={"camera_id": "other"}),
                color=good,
            ),
        )

        # Still serving: a JPEG frame of the right size, and the same people keep their ids.
        put(_frame(200, Image(encoding="jpeg", width=640, height=480, data=jpeg.tobytes())))
        assert wait_until(lambda: 200 in watch.people, 10)
        later = watch.people[200]
        assert {p.track_id for p in later.people} == {p.track_id for p in first.people}
        assert not ({100, 101, 102, 103} & set(watch.people))
        assert proc.poll() is None
        assert wait_until(
            lambda: watch.status is not None and watch.status.metrics.get("processed", 0) >= 2, 5
        )
        m = watch.status.metrics if watch.status else {}
        assert {"fps", "inference_ms_p50", "inference_ms_p99", "dropped_frames"} <= set(m)
        assert m["rejected_frames"] >= 4
    finally:
        watch.close()
        proc.send_signal(2)
        try:
            proc.wait(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0, proc.stderr.read() if proc.stderr else ""


def test_blazepose_service_serves_the_blazepose_layout_and_drops_lost_people(
    net: Net, hub: zenoh.Session
) -> None:
    """Two people in blazepose33 with hand points and stable ids; a frame with nobody gets no
    people (nothing carried over from the last frame), and they are found again after it."""
    bgr = cv2.imread(str(DATA / "basketball1.png"), cv2.IMREAD_COLOR)
    assert bgr is not None
    rgb = np.ascontiguousarray(bgr[:, :, ::-1])
    good = Image(encoding="rgb8", width=640, height=480, data=rgb.tobytes())
    blank = Image(encoding="rgb8", width=640, height=480, data=bytes(640 * 480 * 3))
    frame_key = keys.camera_frame("demo", CAM)
    watch = Watch(hub, "demo")
    proc = subprocess.Popen(
        deixis_cmd(
            "run",
            "pose",
            "--set",
            "pose.backend=blazepose",
            "--set",
            "pose.blazepose.bystander_every=1",
            "--set",
            "status_interval_s=0.2",
        ),
        cwd=ROOT,
        env=net.env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        stdin=subprocess.DEVNULL,
    )

    def put(seq: int, color: Image) -> None:
        payload, encoding = encode(_frame(seq, color))
        hub.put(frame_key, payload, encoding=zenoh.Encoding(encoding))

    try:
        seq = 0
        deadline = time.monotonic() + 40
        while not watch.people and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()[1][-2000:]
            put(seq, good)
            seq += 1
            time.sleep(0.3)
        assert watch.people, "pose never answered"
        first = next(iter(watch.people.values()))
        assert first.backend == "blazepose" and first.layout == "blazepose33"
        assert len(first.people) == 2
        ids = {p.track_id for p in first.people}
        assert None not in ids and len(ids) == 2
        assert any("right_index" in p.keypoints for p in first.people)
        for s, color in ((300, good), (301, blank), (302, good)):
            put(s, color)
            assert wait_until(lambda s=s: s in watch.people, 10), s
            time.sleep(0.2)  # one at a time: latest-only would skip a frame sent too soon
        assert len(watch.people[300].people) == 2
        assert watch.people[301].people == []
        assert len(watch.people[302].people) == 2
        assert {p.track_id for p in watch.people[302].people} == ids  # within max_misses
    finally:
        watch.close()
        proc.send_signal(2)
        try:
            proc.wait(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0, proc.stderr.read() if proc.stderr else ""
