"""Dev tool: the accuracy protocol in one process, fast enough to tune the simulation with.

It runs the services' own code, without Zenoh and processes: the camera service's
`SyntheticSource` renders each frame, its `Frame` is encoded and decoded as on the wire, the pose
service's backend and tracker turn the frame's `SimTruth` into `People2D`, and the pointer
service's `Pointer.process` turns those into `PointedPoint`s of both modes. Every frame is
processed (nothing is dropped for lack of CPU), so a run is deterministic for its settings.

The script, the sample rule and the statistics are `deixis evaluate accuracy`'s own
(lab/evaluate/accuracy.py: `plan`, `script_steps`, `hold_seconds`, `SimSampler`,
`results`). Besides, it reports the operator's own miss on the sampled frames (the true
shoulder->wrist ray against the target, from the truth's joints), so the measurement's share
of the error shows, and with `--targets` each target's mean signed workplane offset.

    python lab/tune_sim.py --seeds 0 1 2 3 4 [--samples 100] [--set key=value ...] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lab.evaluate.accuracy import (
    ROLES,
    Gesture,
    SampleKey,
    SimSampler,
    plan,
    results,
    script_steps,
)
from lab.evaluate.cell import MODES
from lab.evaluate.holds import hold_seconds
from lab.evaluate.stats import summarize
from lab.evaluate.toml_literal import override
from schemas.base import Point3
from schemas.camera import Frame
from schemas.pointer import PointedPoint
from schemas.pose import People2D
from schemas.sim import SimTruth
from services.camera.sources.synthetic import SyntheticSource, truth_message
from services.geometry.intrinsics import intrinsics_of
from services.pointer.service import Pointer, _FrameDecoded
from services.pose.backends import make_backend
from services.pose.tracker import Tracker
from services.runtime.images import color_array, depth_array, depth_image, rgb_image
from services.workspace.model import WorkspaceModel
from services.workspace.startup import configured_workspace
from settings import Settings, SettingsError, load_settings

F64 = NDArray[np.float64]


def _v(p: Point3) -> F64:
    return np.array(p.as_tuple(), dtype=np.float64)


def load(
    user: Sequence[str], samples: int, cell: str | None = None
) -> tuple[Settings, list[Gesture]]:
    """As `deixis evaluate accuracy`: user --set first, then the protocol's script and modes."""
    base = load_settings(cell, list(user))
    gestures = plan(list(base.sim.board.targets), ROLES, base.sim.operator.handedness)
    hold = hold_seconds(samples, base.camera.fps)
    protocol = [
        override("sim.script.steps", script_steps(gestures, hold)),
        override("sim.script.loop", False),
        override("pointer.modes", list(MODES)),
    ]
    return load_settings(cell, [*user, *protocol]), gestures


@dataclass(frozen=True, slots=True)
class JointError:
    """A mode's measured shoulder and wrist against the true joints in one frame: the part
    along the camera's view ray (depth) and the part across it, metres."""

    shoulder_depth: float
    shoulder_across: float
    wrist_depth: float
    wrist_across: float


def joint_error(measured: Point3, true: Point3) -> tuple[float, float]:
    """(along the view ray, across it) of measured - true; negative along = nearer the camera."""
    t = _v(true)
    d = _v(measured) - t
    along = float(d @ (t / np.linalg.norm(t)))
    return along, float(np.sqrt(max(float(d @ d) - along * along, 0.0)))


@dataclass(frozen=True, slots=True)
class RayMiss:
    """The operator's own miss in one frame: true shoulder->wrist ray hit minus the target."""

    camera_m: float
    workplane_xy: F64


def run(
    settings: Settings,
    gestures: Sequence[Gesture],
    samples: int,
    skip: bool = True,
    on_point: Callable[[PointedPoint, SimTruth], None] | None = None,
) -> tuple[SimSampler, dict[int, RayMiss], dict[tuple[str, int], JointError]]:
    """Render, detect and point frame by frame until every gesture has its samples.

    With ``skip`` a gesture's remaining frames are skipped once every mode has its N samples;
    the next gesture starts at its rest pause, whose misses empty the filters as in a full run.
    `on_point` sees every PointedPoint beside its own frame's truth (lab/uncertainty_check.py).
    """
    cam = settings.camera
    source = SyntheticSource(settings.sim, cam.id, cam.width, cam.height, cam.fps)
    info = source.open()
    intr = intrinsics_of(info)
    backend = make_backend(settings)
    tracker = Tracker(settings.pose.tracker) if settings.pose.tracker.enabled else None
    table = configured_workspace(settings) or WorkspaceModel.from_message(source.workspace())
    pointer = Pointer(settings, table)
    operator = source.cell.operator
    sampler = SimSampler(gestures, samples, MODES)
    misses: dict[int, RayMiss] = {}
    joints: dict[tuple[str, int], JointError] = {}
    end = int(operator.period * cam.fps) + 1
    seq = 0
    while seq < end:
        source.seek(seq)
        capture = source.read()
        assert capture.depth is not None  # the simulated camera always has depth
        stamp = seq / cam.fps
        frame = Frame(
            camera_id=cam.id,
            seq=seq,
            stamp=stamp,
            info=info,
            color=rgb_image(capture.color),
            depth=depth_image(capture.depth),
        )
        truth = truth_message(capture.extra["sim"], cam.id, stamp)
        people = backend.infer(color_array(frame.color), truth)
        if tracker is not None:
            people = tracker.update(people)
        msg = People2D(
            camera_id=cam.id,
            frame_seq=seq,
            frame_stamp=stamp,
            stamp=stamp,
            width=info.width,
            height=info.height,
            layout=backend.layout,
            backend=backend.name,
            inference_ms=0.0,
            people=people,
        )
        assert frame.depth is not None
        sampler.add_truth(truth)
        for point in pointer.process(msg, _FrameDecoded(frame, depth_array(frame.depth), intr)):
            sampler.add_point(point)
            if on_point is not None:
                on_point(point, truth)
            if truth.phase != "holding" or point.hand != truth.hand:
                continue
            if point.shoulder is not None and point.wrist is not None:
                sh = joint_error(point.shoulder, truth.joints[f"{point.hand}_shoulder"])
                wr = joint_error(point.wrist, truth.joints[f"{point.hand}_wrist"])
                joints[(point.mode, seq)] = JointError(*sh, *wr)
        if truth.phase == "holding" and truth.ray_hit is not None:
            if truth.aimed_point is not None and truth.aimed_point_workplane is not None:
                hit_wp = pointer.workspace.to_workplane(_v(truth.ray_hit))[0]
                misses[seq] = RayMiss(
                    float(np.linalg.norm(_v(truth.ray_hit) - _v(truth.aimed_point))),
                    hit_wp[:2] - _v(truth.aimed_point_workplane)[:2],
                )
        g = truth.gesture_index
        if skip and truth.phase == "holding" and 0 <= g < len(gestures) - 1:
            if all(sampler.count(m, g) >= samples for m in MODES):
                seq = max(seq + 1, int(np.ceil(operator.steps[g + 1].start * cam.fps)))
                continue
        seq += 1
    return sampler, misses, joints


def diagnose(
    gestures: Sequence[Gesture],
    picked: dict[SampleKey, list[Any]],
    misses: dict[int, RayMiss],
    joints: dict[tuple[str, int], JointError],
) -> dict[str, Any]:
    """The operator's true-ray miss on the reference's sampled frames, per hand and target;
    each mode's measured joints against the true ones on its sampled frames (mean depth error,
    RMS across the view ray); every mode's mean signed workplane offset per target."""
    out: dict[str, Any] = {"true_ray": {}, "joints": {}, "offsets": {}}
    for m in MODES:
        out["joints"][m] = {}
        for role in ROLES:
            errs = [
                joints[(m, s.frame_seq)]
                for g in gestures
                if g.role == role
                for s in picked.get((m, g.index), ())
                if (m, s.frame_seq) in joints
            ]
            if not errs:
                continue
            a = np.array(
                [[e.shoulder_depth, e.shoulder_across, e.wrist_depth, e.wrist_across] for e in errs]
            )
            out["joints"][m][role] = {
                "shoulder_depth_mean_m": float(a[:, 0].mean()),
                "shoulder_depth_std_m": float(a[:, 0].std()),
                "shoulder_across_rms_m": float(np.sqrt(np.mean(a[:, 1] ** 2))),
                "wrist_depth_mean_m": float(a[:, 2].mean()),
                "wrist_depth_std_m": float(a[:, 2].std()),
                "wrist_across_rms_m": float(np.sqrt(np.mean(a[:, 3] ** 2))),
            }
    for role in ROLES:
        frames = [
            s.frame_seq
            for g in gestures
            if g.role == role
            for s in picked.get(("reference", g.index), ())
        ]
        out["true_ray"][role] = summarize(
            misses[f].camera_m for f in frames if f in misses
        ).as_json()
    for g in gestures:
        row: dict[str, Any] = {}
        for m in MODES:
            offs = [
                s.point_workplane[:2] - s.truth_workplane[:2]
                for s in picked.get((m, g.index), ())
                if s.point_workplane is not None and s.truth_workplane is not None
            ]
            row[m] = np.mean(offs, axis=0).tolist() if offs else None
        ray = [
            misses[s.frame_seq]
            for s in picked.get(("reference", g.index), ())
            if s.frame_seq in misses
        ]
        row["true_ray"] = np.mean([r.workplane_xy for r in ray], axis=0).tolist() if ray else None
        row["true_ray_mean_m"] = float(np.mean([r.camera_m for r in ray])) if ray else None
        out["offsets"][f"{g.role}:{g.target}"] = row
    return out


def _cm(value: float | None) -> str:
    return "  -  " if value is None else f"{100.0 * value:5.2f}"


def _print_targets(summary: dict[str, Any], diag: dict[str, Any]) -> None:
    print("    target            ref   deixis  ray (cm) n | mean workplane offsets x,y (cm)")
    for key, row in diag["offsets"].items():
        role, target = key.split(":")
        per = {m: summary["targets"][m][role][target] for m in MODES}
        offs = "  ".join(
            f"{m[:3]} "
            + ("-" if row[m] is None else f"{100 * row[m][0]:+5.1f},{100 * row[m][1]:+5.1f}")
            for m in ("reference", "deixis", "true_ray")
        )
        n = per["reference"]["samples"]
        print(
            f"    {key:17s} {_cm(per['reference']['mean_error_m'])} "
            f"{_cm(per['deixis']['mean_error_m'])} {_cm(row['true_ray_mean_m'])} {n:3d} | {offs}"
        )


def _print_joints(diag: dict[str, Any]) -> None:
    print("    measured - true joints (cm): depth mean +- std, RMS across the view ray")
    for m, per in diag["joints"].items():
        for role, j in per.items():
            print(
                f"    {m:9s} {role:12s} shoulder {_cm(j['shoulder_depth_mean_m'])} +-"
                f" {_cm(j['shoulder_depth_std_m'])}, {_cm(j['shoulder_across_rms_m'])}"
                f"   wrist {_cm(j['wrist_depth_mean_m'])} +- {_cm(j['wrist_depth_std_m'])},"
                f" {_cm(j['wrist_across_rms_m'])}"
            )


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--cell", default=None, help="cell file (default: the demo cell)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--samples", type=int, default=100, help="N per target and hand")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--no-skip", action="store_true", help="render every frame of every hold")
    ap.add_argument("--targets", action="store_true", help="per-target means and offsets too")
    ap.add_argument("--json", action="store_true", help="one JSON object per seed")
    args = ap.parse_args(argv)
    if args.samples < 1:
        print(f"--samples {args.samples}: need at least 1", file=sys.stderr)
        return 2
    means: dict[str, list[float]] = {}
    for seed in args.seeds:
        t0 = time.perf_counter()
        try:
            settings, gestures = load([*args.sets, f"sim.seed={seed}"], args.samples, args.cell)
        except SettingsError as exc:
            print(exc, file=sys.stderr)
            return 2
        sampler, misses, joints = run(settings, gestures, args.samples, skip=not args.no_skip)
        picked = sampler.samples()
        summary = results(gestures, picked, args.samples, MODES)
        diag = diagnose(gestures, picked, misses, joints)
        if args.json:
            print(json.dumps({"seed": seed, **summary, "diagnosis": diag}), flush=True)
            continue
        parts = [f"seed {seed} ({time.perf_counter() - t0:.0f} s):"]
        for m in (*MODES, "true_ray"):
            cells = []
            for role in ROLES:
                st = diag["true_ray"][role] if m == "true_ray" else summary[m][role]
                mean = st["mean_error_m"]
                means.setdefault(f"{m}:{role}", []).append(np.nan if mean is None else mean)
                short = "" if m == "true_ray" else f" ({st['samples']}/{st['expected_samples']})"
                cells.append(f"{role[:3]} {_cm(mean)}{short}")
            parts.append(f"{m} " + " ".join(cells))
        print("  ".join(parts), flush=True)
        if args.targets:
            _print_targets(summary, diag)
            _print_joints(diag)
    if not args.json and len(args.seeds) > 1:
        print("over seeds, mean +- std of the per-seed means (cm):")
        for key, vals in means.items():
            a = 100.0 * np.asarray(vals)
            print(
                f"  {key:24s} {np.nanmean(a):5.2f} +- {np.nanstd(a):4.2f}  [{np.nanmin(a):.2f}, {np.nanmax(a):.2f}]"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
