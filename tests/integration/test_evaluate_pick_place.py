"""`deixis evaluate pick|place` as a user runs them: real services in real processes over a real
Zenoh hub, tiny counts. Rates depend on the simulated operator; these check the contract."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tests.helpers.net import Net
from tests.helpers.processes import last_json_line, run_deixis

pytestmark = pytest.mark.integration

MODES = ("deixis", "reference")
PNG = b"\x89PNG\r\n\x1a\n"


def _check_counts(summary: dict[str, Any], keys: set[str], per_key: int) -> None:
    for mode in MODES:
        s = summary[mode]
        assert set(s["success_rate"]) == keys, s
        for k in keys:
            n, ok = s["selections"][k], s["successes"][k]
            assert n == per_key
            assert 0 <= ok <= n
            assert s["success_rate"][k] == pytest.approx(ok / n)
            assert sum(s["failures"][k].values()) == n - ok


def _check_files(out: Path, pngs: list[str], gestures: int, header: str) -> dict[str, Any]:
    results = json.loads((out / "results.json").read_text())
    assert len(results["gestures"]) == gestures
    assert {g["mode"] for g in results["gestures"]} == set(MODES)
    md = (out / "results.md").read_text()
    assert header in md and "reference success" in md
    for name in pngs:
        data = (out / name).read_bytes()
        assert data[:8] == PNG and len(data) > 5000, name
    return results  # type: ignore[no-any-return]


def test_pick_reports_success_per_side_for_both_modes(net: Net, tmp_path: Path) -> None:
    out = tmp_path / "pick"
    result = run_deixis(
        "evaluate",
        "pick",
        "--sides",
        "30,4",
        "--selections",
        "1",
        "--json",
        "--out",
        str(out),
        env=net.env,
        timeout=420,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    summary = last_json_line(result.stdout)
    assert summary["protocol"] == "pick"
    _check_counts(summary, {"30", "4"}, per_key=4)
    assert summary["sides_cm"] == [30.0, 4.0]
    assert summary["seed"] == 0 and summary["wall_time_s"] > 0
    assert set(summary["rounds"]) == {"30", "4"}
    assert set(summary["bolts_workplane_m"]["4"]) == {"B1", "B2", "B3", "B4"}
    # 30 cm apart the bolts cannot be confused: the servers answered and picked right
    assert sum(summary[m]["successes"]["30"] for m in MODES) >= 1, summary
    _check_files(out, ["pick_success.png", "pick_points.png"], gestures=16, header="| l (cm)")


def test_place_reports_success_and_offsets_per_size(net: Net, tmp_path: Path) -> None:
    out = tmp_path / "place"
    result = run_deixis(
        "evaluate",
        "place",
        "--sizes",
        "20",
        "--places",
        "2",
        "--selections",
        "1",
        "--set",
        "sim.seed=3",
        "--json",
        "--out",
        str(out),
        env=net.env,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    summary = last_json_line(result.stdout)
    assert summary["protocol"] == "place" and summary["seed"] == 3
    _check_counts(summary, {"20"}, per_key=2)
    assert set(summary["areas_workplane_m"]["20"]) == {"A1", "A2"}
    answered = 0
    for mode in MODES:
        s = summary[mode]
        n = s["per_key"]["20"]["offset_n"]
        answered += n
        if n:
            assert 0.0 <= s["offset_median"]["20"] and 0.0 <= s["offset_mean"]["20"]
    assert answered >= 1, summary
    results = _check_files(
        out, ["place_success.png", "place_offsets.png"], gestures=4, header="| s (cm)"
    )
    assert {g["target"] for g in results["gestures"]} == {"A1", "A2"}


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["pick", "--sides", "0"], "--sides"),
        (["pick", "--sides", "40,abc"], "--sides"),
        (["pick", "--selections", "0"], "--selections"),
        (["place", "--places", "9"], "--places"),
        (["place", "--sizes", "23", "--places", "5"], "overlap"),
        (["place", "--hold", "-1"], "--hold"),
    ],
)
def test_bad_arguments_exit_2_with_what_to_fix(net: Net, args: list[str], words: str) -> None:
    result = run_deixis("evaluate", *args, "--json", env=net.env, timeout=60)
    assert result.returncode == 2, result.stderr[-2000:]
    assert words in result.stderr
    assert result.stdout.strip() == ""
