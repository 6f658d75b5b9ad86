"""`deixis bench` (all) reports every figure of one live run; figures are not asserted (speed
is measured by the benchmark, never by a test), only that each is there and of its kind."""

from __future__ import annotations

from typing import Any

import pytest

from tests.helpers.net import Net
from tests.helpers.processes import last_json_line, run_deixis

pytestmark = pytest.mark.integration

SERVICES = ("camera", "pose", "pointer", "snap")


def _is_stats(st: Any) -> bool:
    if not isinstance(st, dict) or not isinstance(st.get("n"), int):
        return False
    kinds = (float, int) if st["n"] else (type(None),)
    return all(isinstance(st[k], kinds) for k in ("median", "p99", "mean"))


def test_bench_all_reports_every_figure(net: Net) -> None:
    result = run_deixis(
        "bench", "--seconds", "3", "--pings", "20", "--model-runs", "3", "--json",
        env=net.env,
        timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    report = last_json_line(result.stdout)
    assert report["bench"] == "all" and report["pointer_modes"] == ["deixis"]
    assert report["exit_codes"] == dict.fromkeys(SERVICES, 0)

    latency = report["latency_ms"]
    for hop in (
        "camera_to_observer_frame",
        "frame_to_people",
        "people_to_point",
        "frame_to_point",
        "frame_to_point_delivered",
        "pose_inference",
    ):
        assert _is_stats(latency[hop]), hop
    assert latency["frame_to_point"]["n"] >= 1  # the pipeline ran in the window
    assert set(latency["pointer_work"]) == {"median", "p99"}

    for stage in ("camera", "pose", "pointer"):
        st = report["throughput"][stage]
        assert isinstance(st["processed"], int) and isinstance(st["dropped"], int), stage
        assert isinstance(st["dropped_by"], dict)
    assert isinstance(report["throughput"]["pose"]["received"], int)

    sel = report["time_to_select"]
    assert isinstance(sel["gestures"], int) and sel["selected"] <= sel["gestures"]
    assert _is_stats(sel["decided_s"]) and _is_stats(sel["delivered_s"])
    assert sel["window_floor_s"] > 0

    rss = report["peak_rss_bytes"]
    for name in SERVICES:
        assert isinstance(rss[name], int) and rss[name] > 0, name

    frame_bytes = report["frame_bytes"]
    assert isinstance(frame_bytes, int) and frame_bytes > 640 * 480 * 3  # colour + depth
    floor = report["zenoh_floor"]
    assert "error" not in floor, floor
    assert floor["payload_bytes"] == frame_bytes
    assert _is_stats(floor["rtt_ms"]) and floor["rtt_ms"]["n"] == 20 - floor["lost"]
    assert floor["rtt_ms"]["median"] > 0 and _is_stats(floor["one_way_ms"])

    model = report["pose_model_inference_ms"]
    assert model["backend"] == "blazepose" and model["n"] == 3  # the shipped model


def test_bench_bad_options_exit_2(net: Net) -> None:
    result = run_deixis("bench", "--seconds", "0", env=net.env, timeout=60)
    assert result.returncode == 2
    assert "--seconds" in result.stderr
    result = run_deixis("bench", "--pose-backend", "nope", env=net.env, timeout=60)
    assert result.returncode == 2
    assert "pose.backend" in result.stderr


@pytest.mark.parametrize("via", ["pointer", "node"])
def test_bench_ros2_reports_what_ros_adds_and_the_node_its_relay_floor(net: Net, via: str) -> None:
    result = run_deixis(
        "bench", "ros2", "--seconds", "2", "--via", via, "--json", env=net.env, timeout=120
    )
    assert result.returncode == 0, result.stderr[-3000:]
    report = last_json_line(result.stdout)
    assert report["via"] == via
    assert _is_stats(report["added_ms"]) and report["added_ms"]["n"] > 20, report
    if via == "node":
        assert _is_stats(report["relay_floor_ms"]) and report["relay_floor_ms"]["n"] > 20, report
    else:  # no relay in the way: no floor to compare with
        assert report["relay_floor_ms"] is None
    assert report["received_ros"] == report["sent"] or report["received_ros"] > 0.9 * report["sent"]
    assert report["exit_codes"] == {"ros2": 0} and not report["ros2_rejected"]
