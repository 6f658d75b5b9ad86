"""`deixis bench soak` for 2 minutes on the demo cell's services (the simulated pose backend), a
gesture-pick goal every 0.25 s and snap keeping results for an hour, so only the count bound on
the goal history holds it.

What it asserts strictly: snap's gesture-pick server kept exactly MAX_KEPT_RESULTS finished
goals at most though it was sent more, no subscription queue depth climbed from the first
quarter of the run to the last, every queue stayed within its bound, no service died, and none
gained more than 8 file descriptors.

What it asserts loosely, and why: no RSS slope after a 40 s warm-up above 6000 MB/h. A slope
over a minute or two is not a leak measurement: on a loaded CI host the camera's RSS was still
climbing towards its plateau (Zenoh's send buffers and the shared-memory pool filling, 300 ->
340 MB between minutes 1 and 2, 2400 MB/h) where an idle run is flat after 20 s, and the
60-minute soak at a load of 12-21 has it at 2.4 MB/h. The bound still fails a leak of 55 kB a
frame at 30 fps, a leaked colour frame copy (0.9 MB a frame) many times over. The 5 MB/h target
is the 60-minute figure in the README.
"""

from __future__ import annotations

import re

import pytest

from services.runtime.actions.server import MAX_KEPT_RESULTS
from tests.helpers.net import Net
from tests.helpers.processes import last_json_line, run_deixis

pytestmark = pytest.mark.integration


def test_a_short_soak_keeps_goals_queues_and_fds_bounded(net: Net) -> None:
    result = run_deixis(
        "bench",
        "soak",
        "--minutes",
        "2",
        "--warmup",
        "40",
        "--goal-every",
        "0.25",
        "--max-slope",
        "6000",
        "--json",
        "--set",
        "snap.keep_results_s=3600",
        env=net.env,
        timeout=240,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    report = last_json_line(result.stdout)
    assert report["minutes"] == 2 and report["warmup_s"] == 40
    services = report["services"]
    assert {"camera", "pose", "pointer", "snap", "orchestrator"} <= set(services)
    for name, v in services.items():
        assert {"rss_slope_mb_per_h", "peak_rss_mb", "max_queue", "dropped"} <= set(v), name
        assert v["failures"] == [], (name, v)
        assert v["rss_slope_mb_per_h"] is not None, name
        assert v["max_queue"] <= 256, (name, v)
        assert v["fds_end"] - v["fds_start"] <= 8, (name, v)
    assert report["goals_sent"] > MAX_KEPT_RESULTS, report["goals_sent"]
    # The gesture-pick server got them all; snap's other servers only the orchestrator's few.
    assert services["snap"]["goals_kept_one_server_max"] == MAX_KEPT_RESULTS, services["snap"]
    # A minute line per service went to stderr beside the JSON on stdout (at the first sample
    # after the minute: 1.0-1.1 min on a loaded host), with the shared memory beside the RSS.
    assert re.search(r"t=\s+1\.[01] min", result.stderr), result.stderr[-2000:]
    assert re.search(r"pose\s+rss\s+[\d.]+ MB \(shm\s+[\d.]+ of\s+[\d.]+\)", result.stderr)
