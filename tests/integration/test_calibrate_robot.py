"""`deixis calibrate robot` as a user runs it: on the simulated cell against its robot base,
the frame then used by the running pointer and orchestrator; and bad input refused."""

from __future__ import annotations

import json
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from schemas import keys
from schemas.codec import decode
from schemas.interaction import RobotCommand
from schemas.pointer import PointedPoint
from services.geometry import RigidTransform
from services.rmw.names import topic_key
from services.ros2.convert import seconds
from services.ros2.types import POINT_STAMPED, deserialize, ros_type
from services.sim.robot import base_pose as base_matrix
from settings.sim import SimConfig
from tests.helpers.net import Net
from tests.helpers.processes import last_json_line, run_deixis, start_deixis, stop_deixis

pytestmark = pytest.mark.integration

CELL = "demo"
#: The operator points at T6 over and over and says nothing: the only task is the test's.
QUIET_SCRIPT = ["--set", 'sim.script.steps=[{ target = "T6" }]']
#: The demo's services and the ROS 2 node, which follows the robot frame too.
WITH_ROS2 = ["--set", 'services=["camera","pose","pointer","snap","orchestrator","ros2"]']
#: `/deixis/pointed/right/robot` as rmw_zenoh keys it (domain 0, the default topics).
ROS_ROBOT_POINT = topic_key(0, "/deixis/pointed/right/robot", ros_type(POINT_STAMPED))
FAST_TOUCH = ["--set", "calibrate.robot.still_s=0.5"]
#: The true robot base frame of the default simulated cell.
TO_ROBOT = RigidTransform(
    base_matrix(SimConfig().robot)[:3, :3], base_matrix(SimConfig().robot)[:3, 3]
).inverse()
#: A calibration on the sim lands within this of the truth (seed 0 measures 0.95 mm, 0.05 deg;
#: 1 mm of touch noise on 4 points: the median over draws is 1.2 mm, 0.12 deg, p99 2.7 mm).
BASE_BOUND_M, BASE_BOUND_DEG = 0.005, 0.5
#: Workplane points near the board then map within this of their true robot-frame position.
POINT_BOUND_M = 0.005


def _client(net: Net) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([net.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def _wait_for(net: Net, key: str) -> None:
    echo = run_deixis("echo", key, "--count", "1", "--seconds", "40", env=net.env, timeout=60)
    assert echo.returncode == 0 and echo.stdout.strip(), echo.stderr[-2000:]


def _truth_error(point_workplane: tuple[float, float, float], robot: tuple[float, ...]) -> float:
    return float(np.linalg.norm(TO_ROBOT.apply(point_workplane)[0] - np.array(robot)))


def test_sim_calibration_is_near_the_truth_and_the_cell_then_speaks_robot_frame(
    net: Net, tmp_path: Path
) -> None:
    up = start_deixis(
        "up", "--seconds", "120", "--json", "--quiet", *QUIET_SCRIPT, *WITH_ROS2, env=net.env
    )  # fmt: skip
    session = _client(net)
    points: list[PointedPoint] = []
    commands: list[RobotCommand] = []
    ros_points: list[tuple[float, tuple[float, float, float], str]] = []
    lock = threading.Lock()

    def on_ros_point(sample: zenoh.Sample) -> None:
        msg = deserialize(sample.payload.to_bytes(), POINT_STAMPED)
        with lock:
            ros_points.append(
                (seconds(msg.header.stamp), (msg.point.x, msg.point.y, msg.point.z),
                 msg.header.frame_id)
            )  # fmt: skip

    def on_point(sample: zenoh.Sample) -> None:
        msg = decode(sample.payload.to_bytes(), PointedPoint, str(sample.encoding))
        with lock:
            points.append(msg)

    def on_command(sample: zenoh.Sample) -> None:
        msg = decode(sample.payload.to_bytes(), RobotCommand, str(sample.encoding))
        with lock:
            commands.append(msg)

    try:
        _wait_for(net, f"deixis/{CELL}/status/pointer")
        _wait_for(net, f"deixis/{CELL}/status/orchestrator")
        session.declare_subscriber(keys.pointer_hand(CELL, "cam0", "right"), on_point)
        session.declare_subscriber(keys.robot_command(CELL), on_command)
        session.declare_subscriber(ROS_ROBOT_POINT, on_ros_point)
        out = tmp_path / "cell.robot.json"
        result = run_deixis(
            "calibrate", "robot", "--source", "sim", "--json", "--out", str(out), *FAST_TOUCH,
            env=net.env, timeout=90,
        )  # fmt: skip
        assert result.returncode == 0, result.stderr[-3000:]
        summary = last_json_line(result.stdout)
        print(
            f"\n sim calibration: {summary['truth_error_m'] * 1000:.2f} mm, "
            f"{summary['truth_error_deg']:.3f} deg from the true base; residuals (mm) "
            + ", ".join(f"{k} {v * 1000:.2f}" for k, v in summary["residual_m"].items())
        )
        assert sorted(summary["residual_m"]) == ["100", "101", "102", "103"]
        assert max(summary["residual_m"].values()) <= summary["max_residual_m"] == 0.005
        assert summary["truth_error_m"] <= BASE_BOUND_M
        assert summary["truth_error_deg"] <= BASE_BOUND_DEG
        # the pointer, the orchestrator and the ROS 2 node
        assert summary["published"]["accepted_by"] == 3
        assert "[4/4] touch 103" in result.stderr
        doc = json.loads(out.read_text())
        assert doc["format"] == "deixis.robot/1" and doc["robot"]["source"] == "sim"
        assert [p["label"] for p in doc["calibration"]["pairs"]] == ["100", "101", "102", "103"]

        # The pointer's points now carry the robot frame, and it is the true one.
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            with lock:
                framed = [p for p in points if p.point_robot is not None]
            if len(framed) >= 20:
                break
            time.sleep(0.2)
        assert len(framed) >= 20, f"{len(framed)} of {len(points)} points have point_robot"
        errors = []
        for p in framed:
            assert p.point_workplane is not None and p.point_robot is not None
            assert p.point_robot.frame == "robot_base"
            errors.append(_truth_error(p.point_workplane.as_tuple(), p.point_robot.as_tuple()))
        print(f" pointer: {len(framed)} points, robot frame off the truth by max "
              f"{max(errors) * 1000:.2f} mm")  # fmt: skip
        assert max(errors) <= POINT_BOUND_M

        # The ROS 2 node publishes the same robot-frame points, in base_link.
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            with lock:
                by_stamp = {p.frame_stamp: p for p in points if p.point_robot is not None}
                matched = [(by_stamp[s], xyz, f) for s, xyz, f in ros_points if s in by_stamp]
            if len(matched) >= 10:
                break
            time.sleep(0.2)
        assert len(matched) >= 10, f"{len(matched)} ROS robot points match a pointer point"
        for pp, xyz, frame_id in matched:
            assert frame_id == "base_link"
            assert pp.point_robot is not None
            assert xyz == pytest.approx(pp.point_robot.as_tuple(), abs=1e-6)

        # A robot command carries its target in the robot frame too.
        said = run_deixis("say", "pick the big bolt", env=net.env, timeout=60)
        assert said.returncode == 0, said.stderr[-2000:]
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not commands:
            time.sleep(0.1)
        assert commands, "no robot command within 20 s"
        cmd = commands[0]
        # Speech or the gesture at T6 may win the race: either target will do here.
        assert cmd.position.frame == "workplane" and cmd.position_robot is not None
        error = _truth_error(cmd.position.as_tuple(), cmd.position_robot.as_tuple())
        print(f" robot command: {cmd.target_id} off the truth by {error * 1000:.2f} mm")
        assert error <= POINT_BOUND_M
    finally:
        session.close()
        code, _, up_err = stop_deixis(up)
    assert code == 0, up_err[-3000:]


def _calibrate(net: Net, *args: str) -> subprocess.CompletedProcess[str]:
    return run_deixis("calibrate", "robot", *args, env=net.env, timeout=60)


def test_collinear_pairs_are_refused_with_what_to_add(net: Net, tmp_path: Path) -> None:
    line = ["--pair", "0,0,0=1,0,0", "--pair", "0.4,0,0=0.6,0,0", "--pair", "0.8,0,0=0.2,0,0"]
    result = _calibrate(net, *line, "--out", str(tmp_path / "r.json"))
    assert result.returncode == 1, result.stderr
    assert "refused: the workplane points lie on one line" in result.stderr
    assert "add a point away from that line" in result.stderr
    assert not (tmp_path / "r.json").exists()


def test_a_pair_over_the_threshold_is_refused_and_named(net: Net, tmp_path: Path) -> None:
    pairs = [  # the sim's base (turned 180 degrees at x = 1.05, y = 0.3); 102 is 2 cm off
        "0,0,0=1.05,0.3,0", "0,0.6,0=1.05,-0.3,0", "0.8,0.6,0=0.25,-0.28,0", "0.8,0,0=0.25,0.3,0",
    ]  # fmt: skip
    args = [a for p in pairs for a in ("--pair", p)]
    result = _calibrate(net, *args, "--json", "--out", str(tmp_path / "r.json"))
    assert result.returncode == 1, result.stderr
    assert "refused: the fit leaves pair 3" in result.stderr
    assert "max allowed 5 mm" in result.stderr and "OVER" in result.stderr
    summary = last_json_line(result.stdout)
    assert summary["residual_m"]["pair 3"] > 0.005 and "refused" in summary
    assert not (tmp_path / "r.json").exists()
    good = [p.replace("-0.28", "-0.3") for p in pairs]
    args = [a for p in good for a in ("--pair", p)]
    ok = _calibrate(net, *args, "--json", "--out", str(tmp_path / "r.json"))
    assert ok.returncode == 0, ok.stderr
    frame = last_json_line(ok.stdout)["frame"]
    assert np.allclose(frame["translation"], [1.05, 0.3, 0.0], atol=1e-9)
    assert "not published: no Zenoh router or peer reachable" in ok.stderr


def test_a_bad_csv_line_is_named_and_no_source_says_what_to_give(net: Net, tmp_path: Path) -> None:
    csv = tmp_path / "pairs.csv"
    csv.write_text(
        "label,workplane_x,workplane_y,workplane_z,robot_x,robot_y,robot_z\n"
        "100,0,0,0,1.05,0.3,0\n101,0,0.6,0,1.05,-0.3\n",
        encoding="utf-8",
    )
    result = _calibrate(net, "--csv", str(csv))
    assert result.returncode == 2
    assert f"{csv} line 3: expected 7 columns, got 6" in result.stderr
    none = _calibrate(net)
    assert none.returncode == 2 and "give the point pairs one way: --pair" in none.stderr
    tcp = _calibrate(net, "--source", "tcp")
    assert tcp.returncode == 1 and "no Zenoh router or peer reachable" in tcp.stderr
