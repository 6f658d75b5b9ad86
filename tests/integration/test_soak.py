"""`deixis bench soak` for 2 minutes on the demo cell's services (the simulated pose backend), a
gesture-pick goal every 0.3 s and snap keeping results for an hour, so only the count bound on
the goal history holds it.

What it asserts, and why so loosely where it is loose: the bench exits 0, i.e. no service's
subscription queue depth climbs from the first quarter of the run to the last, and no RSS slope
after the 20 s warm-up is above 600 MB/h (over two minutes a slope is mostly allocator noise; a
leak of 5 kB per frame at 30 fps would still exceed it; the 60-minute figure in the README is
the real test of the 5 MB/h target). Strictly: snap's gesture-pick server kept exactly
MAX_KEPT_RESULTS finished goals at most though it was sent more, every subscription queue stayed within its bound, and no service gained more
than 8 file descriptors.
"""

from __future__ import annotations

import pytest

from services.runtime.actions.server import MAX_KEPT_RESULTS
from tests.helpers.net import Net
from tests.helpers.processes import last_json_line, run_deixis

pytestmark = pytest.mark.integration


def test_a_two_minute_soak_grows_nothing(net: Net) -> None:
    result = run_deixis(
        "bench",
        "soak",
        "--minutes",
        "2",
        "--goal-every",
        "0.3",
        "--max-slope",
        "600",
        "--json",
        "--set",
        "snap.keep_results_s=3600",
        env=net.env,
        timeout=240,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    report = last_json_line(result.stdout)
    assert report["minutes"] == 2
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
    # A minute line per service went to stderr beside the JSON on stdout.
    assert "t=   1.0 min" in result.stderr
