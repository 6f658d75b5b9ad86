"""lab/replay_online.py: a run's samples replayed through the product's online correction."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from lab.replay_online import main, params_of, read_gestures, replay

COLUMNS = [
    "mode",
    "gesture",
    "role",
    "hand",
    "target",
    "frame_seq",
    *(f"{w}_{f}_{a}" for w in ("point", "truth") for f in ("camera", "workplane") for a in "xyz"),
    "error_camera_m",
    "error_workplane_m",
]


def _write_run(path: Path, rounds: int = 3, with_gesture: bool = True) -> None:
    """Ten targets per hand, `rounds` times; each target missed by its own offset."""
    rng = np.random.default_rng(5)
    targets = rng.uniform([0.05, 0.05], [0.75, 0.55], (10, 2))
    misses = rng.normal(0.0, 0.03, (10, 2))
    path.mkdir()
    with (path / "samples.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, COLUMNS)
        w.writeheader()
        index = 0
        for role, hand in (("dominant", "right"), ("non_dominant", "left")):
            for _ in range(rounds):
                for n, (t, m) in enumerate(zip(targets, misses, strict=True)):
                    for mode in ("reference", "deixis"):
                        for k in range(5):
                            p = t + m + rng.normal(0.0, 0.002, 2)
                            row = {c: "" for c in COLUMNS}
                            row.update(
                                mode=mode,
                                gesture=str(index) if with_gesture else "",
                                role=role,
                                hand=hand,
                                target=f"T{n + 1}",
                                frame_seq=str(k),
                                point_workplane_x=f"{p[0]:.6f}",
                                point_workplane_y=f"{p[1]:.6f}",
                                truth_workplane_x=f"{t[0]:.6f}",
                                truth_workplane_y=f"{t[1]:.6f}",
                            )
                            w.writerow(row)
                    index += 1


@pytest.mark.parametrize("with_gesture", [True, False])
def test_gestures_are_read_in_order_with_or_without_the_gesture_column(
    tmp_path: Path, with_gesture: bool
) -> None:
    _write_run(tmp_path / "run", with_gesture=with_gesture)
    gestures = read_gestures(tmp_path / "run")
    assert len(gestures) == 60
    assert [g[2] for g in gestures[:11]] == [f"T{n}" for n in range(1, 11)] + ["T1"]
    assert {g[1] for g in gestures if g[0] == "dominant"} == {"right"}
    assert all(g[3].shape == (5, 2) == g[4].shape for g in gestures)


def test_the_local_term_helps_where_each_target_has_its_own_miss(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _write_run(tmp_path / "run")
    gestures = read_gestures(tmp_path / "run")
    affine = replay(gestures, params_of(["local_bandwidth_m=0"]))
    local = replay(gestures, params_of(["local_bandwidth_m=0.04", "local_prior=0.5"]))
    for role in ("dominant", "non_dominant"):
        assert affine[role]["gestures"] == 30
        assert local[role]["after_m"] < 0.6 * affine[role]["after_m"], (local, affine)
        assert local[role]["uncorrected_after_m"] == affine[role]["uncorrected_after_m"]
    assert main([str(tmp_path / "run"), "--set", "local_bandwidth_m=0.04"]) == 0
    assert "median over runs, dominant" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="not one of"):
        params_of(["bandwidth=1"])
