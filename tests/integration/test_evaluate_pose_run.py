"""`deixis evaluate pose` as a user runs it: the JSON contract, the files of `--out`, the
simulated backend scored at its configured noise, a real model (MoveNet), clear refusals."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from schemas.pose import COCO17
from tests.helpers.processes import last_json_line, run_deixis

pytestmark = pytest.mark.integration

PNG = b"\x89PNG\r\n\x1a\n"
PHASES = {"rest", "raising", "settling", "holding", "lowering"}
#: Keypoints the default scene always shows (the legs are behind the table).
UPPER = [n for n in COCO17 if not n.endswith(("knee", "ankle"))]
#: Median of the distance of a 2D Gaussian offset with sigma 1 (Rayleigh): sqrt(2 ln 2).
RAYLEIGH_MEDIAN = math.sqrt(2.0 * math.log(2.0))
STATS = {"frames", "detected", "median_px", "p95_px", "swaps", "hidden_frames", "hidden_detected"}


def _rate(x: Any) -> bool:
    return x is None or (isinstance(x, float | int) and 0.0 <= x <= 1.0)


def check_contract(r: dict[str, Any], backend: str, frames: int) -> None:
    assert r["backend"] == backend and r["layout"] == "coco17" and r["frames"] == frames
    assert set(r["keypoints"]) == set(COCO17)  # the truth has every COCO-17 keypoint
    for k in r["keypoints"].values():
        assert set(k) == STATS
        assert _rate(k["detected"]) and _rate(k["swaps"]) and _rate(k["hidden_detected"])
        if k["median_px"] is not None:
            assert 0.0 <= k["median_px"] <= k["p95_px"]
    assert _rate(r["swaps"]) and _rate(r["operator_found"])
    assert set(r["phases"]) <= PHASES and r["phases"]
    assert sum(p["frames"] for p in r["phases"].values()) == frames
    for p in r["phases"].values():
        assert set(p["keypoints"]) == set(COCO17) and _rate(p["swaps"])
    assert r["not_scored"] == {}  # COCO-17 is all in the truth
    assert set(r["roles"]) == {"pointing", "other"}
    assert set(r["roles"]["pointing"]) == {"shoulder", "elbow", "wrist"}
    assert r["inference_ms"]["median"] >= 0 and r["render_ms"]["median"] > 0
    assert isinstance(r["track_switches"], int)


def test_simulated_backend_scores_at_its_noise(tmp_path: Path) -> None:
    out = tmp_path / "pose"
    # 6 s of the session at every 3rd frame: 60 frames, rest and the first gesture.
    args = ("evaluate", "pose", "--backend", "simulated", "--seconds", "6", "--every", "3")
    result = run_deixis(*args, "--json", "--out", str(out), timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    r = last_json_line(result.stdout)
    check_contract(r, "simulated", 60)
    assert r["operator_found"] == 1.0 and r["swaps"] < 0.05 and r["track_switches"] == 0
    medians = [r["keypoints"][n]["median_px"] for n in UPPER]
    # pose.simulated.pixel_noise = 2 px per axis; the backend also drops 2 % and moves 1 %.
    assert float(np.median(medians)) == pytest.approx(2.0 * RAYLEIGH_MEDIAN, rel=0.15)
    for n in UPPER:
        k = r["keypoints"][n]
        assert k["detected"] >= 0.85, n
        assert 1.2 < k["median_px"] < 3.8 and k["p95_px"] < 12.0, (n, k)
    saved = json.loads((out / "results.json").read_text())
    assert saved["keypoints"] == r["keypoints"] and saved["phases"] == r["phases"]
    md = (out / "results.md").read_text()
    assert "## Per keypoint" in md and "left_shoulder" in md and "Per gesture phase" in md
    for name in ("pose_keypoints.png", "pose_phases.png"):
        data = (out / name).read_bytes()
        assert data[:8] == PNG and len(data) > 5000, name
    noisy = run_deixis(*args, "--set", "pose.simulated.pixel_noise=6", "--json", timeout=300)
    assert noisy.returncode == 0, noisy.stderr[-3000:]
    wide = last_json_line(noisy.stdout)
    medians = [wide["keypoints"][name]["median_px"] for name in UPPER]
    assert float(np.median(medians)) == pytest.approx(6.0 * RAYLEIGH_MEDIAN, rel=0.15)


def test_movenet_on_the_rendered_session() -> None:
    result = run_deixis(
        "evaluate",
        "pose",
        "--backend",
        "movenet",
        "--seconds",
        "2",
        "--every",
        "4",
        "--json",
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    r = last_json_line(result.stdout)
    check_contract(r, "movenet", 15)
    assert r["inference_ms"]["median"] > 0
    assert "| keypoint |" in result.stderr  # the table for people


def test_refusals(tmp_path: Path) -> None:
    unknown = run_deixis("evaluate", "pose", "--backend", "nope", "--seconds", "1")
    assert unknown.returncode == 2 and "movenet" in unknown.stderr
    assert "Traceback" not in unknown.stderr
    missing = run_deixis(
        "evaluate",
        "pose",
        "--backend",
        "movenet",
        "--set",
        f"pose.model={tmp_path}/no.onnx",
        "--seconds",
        "1",
    )
    assert missing.returncode == 3 and "no.onnx" in missing.stderr
    assert "Traceback" not in missing.stderr
    blocked = tmp_path / "file"
    blocked.write_text("")
    not_dir = run_deixis("evaluate", "pose", "--seconds", "1", "--out", str(blocked))
    assert not_dir.returncode == 2 and "not a directory" in not_dir.stderr
    zero = run_deixis("evaluate", "pose", "--seconds", "0")
    assert zero.returncode == 2 and "--seconds" in zero.stderr
