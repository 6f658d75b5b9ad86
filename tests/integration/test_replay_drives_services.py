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

from schemas.base import Point3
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
        "up", "--seconds", "22", "--json", "--record", str(live), "--set", STEPS,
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

    # Pointed points. Frames are matched by seq (replay keeps the recorded frames' seq). A
    # pointer under load drops stale frames (latest-only), the live one and the replayed one
    # not the same: each frame's own hit (`raw_point`) must be the same wherever both computed
    # it, and the smoothed point wherever both saw the whole smoothing window (the last
    # `pointer.window` frames), to 1 micrometre.
    live_points, replay_points = _points(live), _points(replayed)
    assert set(live_points) == set(replay_points)
    for key, mine in live_points.items():
        theirs = replay_points[key]
        common = sorted(set(mine) & set(theirs))
        assert len(common) >= 0.5 * len(mine), (key, len(common), len(mine))
        raw = [(mine[q].raw_point, theirs[q].raw_point) for q in common]
        assert _same_share(raw) >= 0.98, key
        whole = [q for q in common if all(p in mine and p in theirs for p in range(q - 4, q + 1))]
        assert len(whole) >= 0.3 * len(common), (key, len(whole), len(common))
        smoothed = [(mine[q].point, theirs[q].point) for q in whole]
        assert _same_share(smoothed) >= 0.95, key


def _same_share(pairs: list[tuple[Point3 | None, Point3 | None]]) -> float:
    """The share of pairs that are both None or the same point to 1 micrometre."""
    same = 0
    for a, b in pairs:
        if a is None or b is None:
            same += a is None and b is None
        else:
            same += max(abs(x - y) for x, y in zip(a.as_tuple(), b.as_tuple(), strict=True)) < 1e-6
    return same / len(pairs) if pairs else 1.0
