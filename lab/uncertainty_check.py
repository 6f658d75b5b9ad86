"""Dev tool: is the pointer's covariance calibrated on the simulated cell?

Runs the accuracy protocol in one process (lab/tune_sim.py's `run`: the services' own camera,
pose and pointer code, every frame processed) and, for each protocol sample (the first N valid
points of each mode per gesture), the squared Mahalanobis distance of its error (published
`point_workplane` minus the truth's aimed point, table x, y) under its published `covariance`.
A calibrated 2D Gaussian puts 95 % of errors inside d^2 <= 5.991 and 39 % inside d^2 <= 1.
It reports that share per mode and hand role with the full covariance and with the noise part
alone (covariance - bias^2 I), and the bias sigma that would put 95 % inside.

Samples within a gesture share the operator's aim error, so the share is measured over few
independent draws (one per gesture): read it as a coarse check, not a fit.

    python lab/uncertainty_check.py [--seeds 0] [--samples 30] [--targets T1,T5,T9]
                                    [--set key=value ...] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from lab.evaluate.accuracy import ROLES, parse_targets, plan, script_steps
from lab.evaluate.cell import MODES
from lab.evaluate.errors import ProtocolError
from lab.evaluate.holds import hold_seconds
from lab.evaluate.toml_literal import override
from lab.tune_sim import run
from schemas.pointer import PointedPoint
from schemas.sim import SimTruth
from services.pointer.uncertainty import mahalanobis2
from settings import SettingsError, load_settings

#: chi-square, 2 degrees of freedom: the 95 % and 1-sigma (39.3 %) ellipses.
CHI2_95 = 5.991


def _cov(p: PointedPoint) -> np.ndarray | None:
    c = p.covariance
    return None if c is None else np.array([[c.xx, c.xy], [c.xy, c.yy]])


def share_inside(errors: np.ndarray, covs: np.ndarray, bias2: np.ndarray, b: float) -> float:
    """Share of errors inside the 95 % ellipse when the bias part is b^2 I instead of bias2."""
    c = covs + (b * b - bias2 + 1e-12)[:, None, None] * np.eye(2)  # never singular
    d2 = np.einsum("ni,ni->n", errors, np.linalg.solve(c, errors[:, :, None])[:, :, 0])
    return float(np.mean(d2 <= CHI2_95))


def bias_for(errors: np.ndarray, covs: np.ndarray, bias2: np.ndarray, target: float) -> float:
    """The smallest bias sigma (m, to 1 mm) with `target` of the errors inside the 95 % ellipse."""
    for mm in range(0, 301):
        if share_inside(errors, covs, bias2, mm / 1000.0) >= target:
            return mm / 1000.0
    return float("inf")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--cell", default=None)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--samples", type=int, default=30, help="N per target and hand")
    ap.add_argument("--targets", default=None, help="comma-separated board targets (all)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    pooled: dict[tuple[str, str], list[tuple[np.ndarray, np.ndarray, float]]] = {}
    for seed in args.seeds:
        user = [*args.sets, f"sim.seed={seed}"]
        try:
            base = load_settings(args.cell, user)
            targets = parse_targets(args.targets, list(base.sim.board.targets))
            gestures = plan(targets, ROLES, base.sim.operator.handedness)
            hold = hold_seconds(args.samples, base.camera.fps)
            protocol = [
                override("sim.script.steps", script_steps(gestures, hold)),
                override("sim.script.loop", False),
                override("pointer.modes", list(MODES)),
            ]
            settings = load_settings(args.cell, [*user, *protocol])
        except (SettingsError, ProtocolError) as exc:
            print(exc, file=sys.stderr)
            return 2
        seen: dict[tuple[str, int, str], PointedPoint] = {}

        def keep(
            point: PointedPoint, truth: SimTruth, seen: dict[Any, PointedPoint] = seen
        ) -> None:
            if point.valid and point.covariance is not None:
                seen[(point.mode, point.frame_seq, point.hand)] = point

        sampler, _, _ = run(settings, gestures, args.samples, skip=True, on_point=keep)
        for (mode, g), samples in sampler.samples().items():
            gesture = gestures[g]
            for s in samples:
                p = seen.get((mode, s.frame_seq, gesture.side))
                cov = None if p is None else _cov(p)
                if cov is None or s.point_workplane is None or s.truth_workplane is None:
                    continue
                err = s.point_workplane[:2] - s.truth_workplane[:2]
                bias = p.bias_sigma_m or 0.0 if p is not None else 0.0
                pooled.setdefault((mode, gesture.role), []).append((err, cov, bias * bias))
    report: dict[str, Any] = {}
    for (mode, role), rows in sorted(pooled.items()):
        errors = np.array([r[0] for r in rows])
        covs = np.array([r[1] for r in rows])
        bias2 = np.array([r[2] for r in rows])
        d2 = np.array([mahalanobis2(e, c) for e, c in zip(errors, covs, strict=True)])
        noise_d2 = np.array(
            [
                mahalanobis2(e, c - b * np.eye(2))
                for e, c, b in zip(errors, covs, bias2, strict=True)
            ]
        )
        report[f"{mode}:{role}"] = {
            "samples": len(rows),
            "mean_error_m": float(np.mean(np.linalg.norm(errors, axis=1))),
            "median_sigma_m": float(np.median(np.sqrt(np.trace(covs, axis1=1, axis2=2) / 2))),
            "bias_sigma_m": float(np.sqrt(np.median(bias2))),
            "inside_95": float(np.mean(d2 <= CHI2_95)),
            "inside_1sigma": float(np.mean(d2 <= 1.0)),
            "median_d2": float(np.median(d2)),
            "noise_only_inside_95": float(np.mean(noise_d2 <= CHI2_95)),
            "bias_for_95_m": bias_for(errors, covs, bias2, 0.95),
        }
    if args.json:
        print(json.dumps(report))
        return 0
    print(
        "mode:role  samples  mean err  median sigma  inside 95% (1 sigma)  median d2  noise-only 95%  bias for 95%"
    )
    for key, r in report.items():
        print(
            f"{key:26s} {r['samples']:4d}  {100 * r['mean_error_m']:5.2f} cm  "
            f"{100 * r['median_sigma_m']:5.2f} cm  {100 * r['inside_95']:5.1f} % "
            f"({100 * r['inside_1sigma']:4.1f} %)  {r['median_d2']:6.2f}  "
            f"{100 * r['noise_only_inside_95']:5.1f} %  {100 * r['bias_for_95_m']:.1f} cm"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
