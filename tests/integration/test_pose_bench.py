"""`deixis bench pose --json` prints exactly the issue's report shape (figures are not asserted:
speed is measured by the benchmark, never by a test)."""

from __future__ import annotations

import pytest

from tests.helpers.net import Net
from tests.helpers.processes import last_json_line, run_deixis

pytestmark = pytest.mark.integration


def test_bench_pose_report_shape(net: Net) -> None:
    result = run_deixis(
        "bench", "pose", "--json", "--seconds", "1", "--frames", "10", env=net.env, timeout=120
    )
    assert result.returncode == 0, result.stderr[-3000:]
    report = last_json_line(result.stdout)
    assert set(report) == {"inference_ms", "end_to_end_ms", "threads", "input", "backend"}
    for key in ("inference_ms", "end_to_end_ms"):
        assert set(report[key]) == {"median", "p99"}
        assert 0 < report[key]["median"] <= report[key]["p99"]
    # The test env runs the simulated backend: the bench times the shipped model instead.
    assert report["backend"] == "blazepose" and report["input"] == [256, 256]
    assert isinstance(report["threads"], int) and report["threads"] >= 1
