"""The whole foundation as a user runs it: `deixis up` with real processes over real Zenoh."""

from __future__ import annotations

import json
import signal
import time
from collections.abc import Callable

import msgpack
import pytest
import zenoh

from schemas import keys
from schemas.camera import Frame
from schemas.codec import decode, encode, encoding_of
from schemas.examples import example_messages
from schemas.pointer import PointedPoint
from schemas.status import ServiceStatus
from tests.helpers.net import Net
from tests.helpers.processes import last_json_line, run_deixis, start_deixis, wait_until

pytestmark = pytest.mark.integration


def _client(net: Net) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([net.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


@pytest.mark.parametrize(
    "extra",
    [[], ["--set", "sim.seed=7", "--set", "sim.operator.handedness=left"]],
    ids=["default", "seed7-left-handed"],
)
def test_up_runs_the_pipeline_and_reports_errors_against_truth(net: Net, extra: list[str]) -> None:
    result = run_deixis("up", "--seconds", "14", "--json", *extra, env=net.env, timeout=90)
    assert result.returncode == 0, result.stderr[-3000:]
    summary = last_json_line(result.stdout)
    assert {"camera", "pose", "pointer"} <= set(summary["services"])
    pids = {s["pid"] for s in summary["services"].values()}
    assert len(pids) == len(summary["services"])
    assert all(s["exit_code"] == 0 for s in summary["services"].values())
    hand = "left" if extra else "right"
    stats = summary["pointer"][hand]
    assert stats["samples"] >= 60, stats
    assert stats["evaluated"] >= 20, stats
    assert 0.0 < stats["mean_error_m"] < 0.12, stats
    assert stats["workplane_mean_error_m"] is not None
    messages = summary["messages"]
    # Rates depend on the machine's load; these only say the pipeline ran end to end.
    assert messages[keys.camera_frame("demo", "cam0")] >= 150
    assert messages[keys.pose_people("demo", "cam0")] >= 100
    assert messages[keys.pointer_hand("demo", "cam0", hand)] >= 100


def test_garbage_on_the_frame_key_does_not_stop_the_pointer(net: Net) -> None:
    proc = start_deixis("up", "--seconds", "40", "--json", "--quiet", env=net.env)
    closers: list[Callable[[], None]] = []
    try:
        session = _client(net)
        closers.append(session.close)
        points: list[tuple[float, PointedPoint]] = []
        statuses: dict[str, ServiceStatus] = {}

        def on_point(sample: zenoh.Sample) -> None:
            points.append((time.time(), decode(sample.payload.to_bytes(), PointedPoint)))

        def on_status(sample: zenoh.Sample) -> None:
            st = decode(sample.payload.to_bytes(), ServiceStatus)
            statuses[st.service] = st

        subs = [
            session.declare_subscriber(keys.pointer_hand("demo", "cam0", "right"), on_point),
            session.declare_subscriber(keys.status_all("demo"), on_status),
        ]
        closers[:0] = [sub.undeclare for sub in subs]
        assert wait_until(lambda: len(points) >= 20 and "pose" in statuses, timeout=40)
        frame_key = keys.camera_frame("demo", "cam0")
        good = next(m for m in example_messages() if isinstance(m, Frame))
        bad_payloads = [b"\x00\xffnot msgpack", msgpack.packb({"hello": "world"})]
        d = msgpack.unpackb(encode(good)[0])
        d["stamp"] = float("nan")
        bad_payloads.append(msgpack.packb(d))
        d = msgpack.unpackb(encode(good)[0])
        d["color"]["width"] = 640  # header says 640 wide, data is 4x2
        d["info"]["width"] = 640
        d["depth"]["width"] = 640
        bad_payloads.append(msgpack.packb(d))
        d = msgpack.unpackb(encode(good)[0])
        d["depth"]["data"] = bytes(len(d["depth"]["data"]))  # all-zero depth
        bad_payloads.append(msgpack.packb(d))
        people_key = keys.pose_people("demo", "cam0")
        people = msgpack.unpackb(
            encode(next(m for m in example_messages() if m.schema_name == "People2D"))[0]
        )
        people["people"][0]["keypoints"]["right_wrist"]["u"] = float("inf")
        bad_people = [b"garbage", msgpack.packb(people)]
        garbage_at = time.time()
        for _ in range(3):
            for payload in bad_payloads:
                session.put(frame_key, payload)
            for payload in bad_people:
                session.put(people_key, payload)
            time.sleep(0.05)
        time.sleep(4.0)
        after = [p for t, p in points if t > garbage_at + 0.5]
        assert len(after) > 20, f"pointer stopped publishing after garbage ({len(after)} points)"
        pointer = statuses["pointer"]
        assert pointer.rejected.get(frame_key, 0) >= 5, pointer
        for kind in (
            "not_msgpack",
            "wrong_schema",
            "non_finite",
            "size_mismatch",
            "all_zero_depth",
        ):
            assert pointer.rejected_reasons.get(kind, 0) >= 1, (kind, pointer.rejected_reasons)
        # Latest-only streams validate on arrival too: every kind is seen and counted.
        pose = statuses["pose"]
        assert pose.rejected.get(frame_key, 0) >= 5, pose
        assert pose.published.get(keys.pose_people("demo", "cam0"), 0) > 100, pose
        for close in closers:
            close()
        closers.clear()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=40)
        assert proc.returncode == 0, err[-3000:]
        assert "dropped bad input on deixis/demo/camera/cam0/frame" in err
        summary = last_json_line(out)
        assert all(s["exit_code"] == 0 for s in summary["services"].values())
    finally:
        for close in closers:
            close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_plain_zenoh_session_and_echo_join_a_running_up(net: Net) -> None:
    proc = start_deixis("up", "--seconds", "12", "--quiet", env=net.env)
    try:
        time.sleep(4.0)
        echo = run_deixis(
            "echo",
            "deixis/demo/pointer/cam0/right",
            "--count",
            "5",
            "--seconds",
            "6",
            env=net.env,
            timeout=30,
        )
        assert echo.returncode == 0, echo.stderr
        lines = [json.loads(line) for line in echo.stdout.splitlines()]
        assert len(lines) == 5
        assert all(line["message"]["hand"] == "right" for line in lines)
        assert lines[0]["encoding"] == encoding_of(PointedPoint)
        session = _client(net)
        try:
            got: list[bytes] = []
            sub = session.declare_subscriber(
                "deixis/demo/pose/cam0/people", lambda s: got.append(b"1")
            )
            time.sleep(2.0)
            sub.undeclare()
        finally:
            session.close()
        assert len(got) > 10
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0
