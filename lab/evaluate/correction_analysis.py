"""What a fitted table correction (services/pointer/correction.py) does on an accuracy run.

Scored leave-one-target-out: each target's points are corrected with the map fitted on the
other targets' mean gestured points, so the figure is what the correction does at a place it
has not seen, not how well it memorises the run. Pure: samples in, statistics out.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lab.evaluate.accuracy import Gesture, Sample, SampleKey
from lab.evaluate.stats import ratio, summarize
from services.pointer.correction import (
    CorrectionError,
    HandCorrection,
    PointingCorrection,
    fit_hand,
    leave_one_out,
)

MODE = "deixis"


def _usable(samples: Sequence[Sample]) -> list[Sample]:
    return [s for s in samples if s.point_workplane is not None and s.truth_workplane is not None]


def _per_target(
    gestures: Sequence[Gesture], samples: Mapping[SampleKey, Sequence[Sample]], role: str
) -> list[tuple[Gesture, list[Sample]]]:
    out = []
    for g in gestures:
        if g.role != role:
            continue
        got = _usable(samples.get((MODE, g.index), ()))
        if got:
            out.append((g, got))
    return out


def _xy(got: Sequence[Sample], which: str) -> np.ndarray:
    """Table x, y of the samples' points (`point`) or truths (`truth`), (N, 2)."""
    rows = [s.point_workplane if which == "point" else s.truth_workplane for s in got]
    return np.array([r[:2] for r in rows if r is not None], dtype=np.float64)


def _means(groups: Sequence[tuple[Gesture, list[Sample]]]) -> tuple[np.ndarray, np.ndarray]:
    gestured = np.array([_xy(got, "point").mean(axis=0) for _, got in groups])
    truth = np.array([_xy(got, "truth").mean(axis=0) for _, got in groups])
    return gestured, truth


def _errors(corr: HandCorrection, got: Sequence[Sample]) -> list[float]:
    residual = corr.apply(_xy(got, "point")) - _xy(got, "truth")
    return [float(e) for e in np.linalg.norm(residual, axis=1)]


def corrected_loo(
    gestures: Sequence[Gesture],
    samples: Mapping[SampleKey, Sequence[Sample]],
    reference_means: Mapping[str, float | None],
) -> dict[str, Any]:
    """Per hand role: deixis's points corrected leave-one-target-out, and the ratio to the
    reference's mean. Corrected points and truths lie on the table, so the distance is the
    same in the camera and the workplane frame."""
    out: dict[str, Any] = {"scoring": "leave-one-target-out", "mode": MODE}
    roles = sorted({g.role for g in gestures}, key=lambda r: r != "dominant")
    for role in roles:
        groups = _per_target(gestures, samples, role)
        if len(groups) < 2:
            out[role] = {"samples": 0, "note": "needs points at 2 or more targets"}
            continue
        gestured, truth = _means(groups)
        fits = leave_one_out(gestured, truth)
        errors: list[float] = []
        per_target: dict[str, Any] = {}
        for (g, got), corr in zip(groups, fits, strict=True):
            mine = _errors(corr, got)
            errors += mine
            per_target[g.target] = summarize(mine).as_json()
        st = summarize(errors)
        out[role] = {"samples": st.samples, **st.as_json(), "targets": per_target}
        out[f"ratio_{role}"] = ratio(st.mean_m, reference_means.get(role))
    return out


def fit_correction(
    gestures: Sequence[Gesture],
    samples: Mapping[SampleKey, Sequence[Sample]],
    meta: Mapping[str, Any],
) -> PointingCorrection:
    """The map of each hand (left/right) fitted on every target it pointed at."""
    hands: dict[str, HandCorrection] = {}
    used: dict[str, list[str]] = {}
    for role in sorted({g.role for g in gestures}):
        groups = _per_target(gestures, samples, role)
        if not groups:
            continue
        gestured, truth = _means(groups)
        side = groups[0][0].side
        hands[side] = fit_hand(gestured, truth)
        used[side] = [g.target for g, _ in groups]
    if not hands:
        raise CorrectionError("no deixis points to fit a correction on")
    return PointingCorrection(hands, {**meta, "targets": used})
