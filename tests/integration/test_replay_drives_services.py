"""A recorded demo run, replayed (camera, pose, workspace, detections, speech, sim truth only)
into fresh pointer, snap and orchestrator processes, gives the same pointed points and the same
selections as the live run did."""

from __future__ import annotations

import json
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import pytest

from schemas.codec import decode
from schemas.pointer import PointedPoint
from services.mcaplog.reader import read_samples
from tests.helpers.net import Net, free_port
from tests.helpers.processes import last_json_line, run_deixis, start_deixis, stop_deixis

pytestmark = pytest.mark.integration

#: Two picks, then plain gestures until the run ends: no task is cut off by the end of the run.
STEPS = (
    'sim.script.steps=[{target="bolt_b1", say="pick", expect="bolt_b1"},'
    ' {target="bolt_s2", say="pick the small bolt", expect="bolt_s2"},'
    ' {target="T1"}, {target="T2"}, {target="T3"}, {target="T4"}]'
)
#: The live run's inputs of the pointer, snap and orchestrator (and the truth `up` judges by).
INPUTS = (
    "deixis/demo/camera/*/frame",
    "deixis/demo/camera/*/info",
    "deixis/demo/pose/*/people",
    "deixis/demo/workspace",
    "deixis/demo/detections",
    "deixis/demo/speech/transcript",
    "deixis/demo/sim/*/truth",
)


def _points(path: Path) -> dict[str, dict[int, PointedPoint]]:
    """Per primary pointer key: frame seq -> PointedPoint."""
    out: dict[str, dict[int, PointedPoint]] = defaultdict(dict)
    for s in read_samples(path):
        if s.key.endswith(("/pointer/cam0/left", "/pointer/cam0/right")):
            msg = decode(s.payload, PointedPoint, s.encoding)
            out[s.key][msg.frame_seq] = msg
    return out


def _selections(summary: dict[str, Any]) -> list[tuple[Any, ...]]:
    return [(t["task"], t["status"], t["strategy"], t["target"]) for t in summary["tasks"]]


def test_a_replayed_demo_drives_fresh_services_to_the_same_selections(tmp_path: Path) -> None:
    live = tmp_path / "live.mcap"
    net = Net(free_port())
    result = run_deixis(
        "up", "--seconds", "16", "--json", "--record", str(live), "--set", STEPS,
        env=net.env, timeout=150,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    live_summary = last_json_line(result.stdout)
    assert live_summary["record"]["dropped"] == 0, live_summary["record"]
    live_selections = _selections(live_summary)
    assert [s[0] for s in live_selections] == ["pick", "pick"], live_summary["tasks"]
    assert any(s[1] == "SUCCEEDED" for s in live_selections), live_summary["tasks"]

    replayed = tmp_path / "replayed.mcap"
    net2 = Net(free_port())
    services = 'services=["pointer", "snap", "orchestrator"]'
    up = start_deixis(
        "up", "--json", "--record", str(replayed), "--set", services, "--set", STEPS,
        env=net2.env,
    )  # fmt: skip
    try:
        assert up.stderr is not None
        started = time.monotonic()
        for line in up.stderr:  # the recorder, then the services are started
            if line.startswith("deixis up: cell"):
                break
            assert time.monotonic() - started < 60, line
        time.sleep(4.0)  # the services import and declare their keys
        keys = [arg for k in INPUTS for arg in ("--keys", k)]
        replay = run_deixis("replay", str(live), "--restamp", *keys, env=net2.env, timeout=120)
        assert replay.returncode == 0, replay.stderr
        time.sleep(1.0)
    finally:
        code, out, err = stop_deixis(up, timeout=90)
    assert code == 0, err[-3000:]
    summary = json.loads(out.strip().splitlines()[-1])
    assert _selections(summary) == live_selections

    # Pointed points: the same frames give the same points. Frames are matched by seq; the
    # replayed pointer saw every frame from the first, the live one from when it was ready, so
    # the first smoothing windows may differ, and a frame either pointer dropped under load
    # changes the windows around it: at least 90 % of the common frames must agree to 1 mm.
    live_points, replay_points = _points(live), _points(replayed)
    assert set(live_points) == set(replay_points)
    for key, mine in live_points.items():
        theirs = replay_points[key]
        common = sorted(set(mine) & set(theirs))
        assert len(common) >= 0.8 * len(mine), (key, len(common), len(mine))
        same = 0
        for seq in common:
            a, b = mine[seq], theirs[seq]
            if a.valid != b.valid:
                continue
            if a.point is None or b.point is None:
                same += a.point is None and b.point is None
                continue
            dist = max(
                abs(x - y) for x, y in zip(a.point.as_tuple(), b.point.as_tuple(), strict=True)
            )
            same += dist < 1e-3
        assert same >= 0.9 * len(common), (key, same, len(common))
