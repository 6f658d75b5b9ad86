"""Dev tool: the online correction replayed offline on an accuracy run's points.

The simulated operator does not react to the pointer, so a run without the correction
(`deixis evaluate accuracy --rounds 3 --out DIR`) holds every gesture's uncorrected points.
This replays a session on them as the pointer and the evaluation would: gesture by gesture, the
map in force corrects the points (the pointer applies it after smoothing), then the gesture's
window is confirmed with its truth (`OnlineCorrection.confirm`, the product's own code). So
settings of `[pointer.online_correction]` can be compared on the same frames in seconds, where
a run takes minutes; tune on the tuning seeds' runs only (lab/evaluate/scenarios.py).

Errors are in the workplane (x, y on the table), the frame the correction works in.

    python lab/replay_online.py DIR [DIR ...] [--set local_bandwidth_m=0.05 ...] [--json]
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from lab.evaluate.accuracy import ONLINE_SPLIT
from services.pointer.online import OnlineCorrection, OnlineParams

Gesture = tuple[str, str, str, np.ndarray, np.ndarray]  # role, hand, target, points, truths


def read_gestures(run_dir: Path) -> list[Gesture]:
    """The deixis mode's gestures of a run, in the order pointed: each (role, hand, target,
    points n x 2, truths n x 2), workplane x, y. A gesture is a `gesture` column's value, or
    (older files) a run of rows with the same role and target."""
    rows = []
    with (run_dir / "samples.csv").open(encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            if (
                row["mode"] != "deixis"
                or not row["point_workplane_x"]
                or not row["truth_workplane_x"]
            ):
                continue
            rows.append(row)
    out: list[Gesture] = []
    last: tuple[str, ...] | None = None
    hand = ""
    pts: list[list[float]] = []
    tru: list[list[float]] = []
    for row in rows:
        key = (row.get("gesture") or "", row["role"], row["target"])
        if key != last and pts:
            assert last is not None
            out.append((last[1], hand, last[2], np.array(pts), np.array(tru)))
            pts, tru = [], []
        last, hand = key, row["hand"]
        pts.append([float(row["point_workplane_x"]), float(row["point_workplane_y"])])
        tru.append([float(row["truth_workplane_x"]), float(row["truth_workplane_y"])])
    if pts and last is not None:
        out.append((last[1], hand, last[2], np.array(pts), np.array(tru)))
    return out


def replay(
    gestures: list[Gesture], params: OnlineParams, split: int = ONLINE_SPLIT
) -> dict[str, Any]:
    """Per role: the mean error of the gestures before and after the `split`-th confirmation of
    its hand, corrected, and the same points uncorrected."""
    out: dict[str, Any] = {}
    for role in dict.fromkeys(g[0] for g in gestures):
        mine = [g for g in gestures if g[0] == role]
        hand = mine[0][1]
        online = OnlineCorrection(params, (hand,))
        rows = []
        for n, (_, _, target, pts, tru) in enumerate(mine):
            corrected = online.apply(hand, pts)
            rows.append(
                (
                    n,
                    target,
                    float(np.linalg.norm(corrected - tru, axis=1).mean()),
                    float(np.linalg.norm(pts - tru, axis=1).mean()),
                )
            )
            online.confirm(hand, corrected.mean(axis=0), tru.mean(axis=0))

        def mean(sel: list[tuple[int, str, float, float]], i: int) -> float | None:
            vals: list[float] = [float(r[i]) for r in sel]
            return float(sum(vals) / len(vals)) if vals else None

        before = [r for r in rows if r[0] < split]
        after = [r for r in rows if r[0] >= split]
        out[role] = {
            "hand": hand,
            "gestures": len(rows),
            "after_m": mean(after, 2),
            "uncorrected_after_m": mean(after, 3),
            "before_m": mean(before, 2),
            "uncorrected_before_m": mean(before, 3),
        }
    return out


def params_of(pairs: list[str]) -> OnlineParams:
    """OnlineParams' defaults with `name=value` overrides (floats, ints for min_affine_pairs)."""
    params = OnlineParams()
    known = {f.name: f for f in fields(OnlineParams)}
    for pair in pairs:
        name, _, value = pair.partition("=")
        if name not in known:
            raise SystemExit(f"replay_online: {name!r} is not one of {sorted(known)}")
        number: Any = int(value) if name == "min_affine_pairs" else float(value)
        params = replace(params, **{name: number})
    return params


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="`evaluate accuracy --out` directories")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    params = params_of(args.overrides)
    per_run = {str(d): replay(read_gestures(d), params) for d in args.runs}
    summary: dict[str, Any] = {}
    for role in ("dominant", "non_dominant"):
        got = [r[role] for r in per_run.values() if role in r and r[role]["after_m"] is not None]
        if got:
            summary[role] = {
                k: float(np.median([g[k] for g in got]))
                for k in ("after_m", "uncorrected_after_m", "before_m")
            }
    if args.json:
        print(json.dumps({"params": params.__dict__, "runs": per_run, "median": summary}))
        return 0
    for run, roles in per_run.items():
        for role, r in roles.items():
            print(
                f"{run} {role}: after {r['after_m'] * 100:.2f} cm (uncorrected "
                f"{r['uncorrected_after_m'] * 100:.2f}), before {r['before_m'] * 100:.2f} cm"
            )
    for role, m in summary.items():
        print(
            f"median over runs, {role}: after {m['after_m'] * 100:.2f} cm, uncorrected "
            f"{m['uncorrected_after_m'] * 100:.2f} cm, before {m['before_m'] * 100:.2f} cm"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
