"""Error summaries of an evaluation: mean, median, standard deviation and 95th percentile; and
the spread of one figure over a robustness sweep's scenarios.

Pure numpy, no I/O. Distances are in metres. An empty sample has no statistics (None, which
the results writers print as JSON null): a missing number must not look like a zero error.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True, slots=True)
class ErrorStats:
    """Summary of a set of Euclidean errors (metres).

    `std_m` is the sample standard deviation (ddof = 1): the spread of the population of
    gestures the samples stand for; it needs two samples. `p95_m` interpolates linearly
    between order statistics (numpy's default), as the reference's analysis did.
    """

    samples: int
    mean_m: float | None
    median_m: float | None
    std_m: float | None
    p95_m: float | None

    def as_json(self, prefix: str = "") -> dict[str, float | int | None]:
        """`{"mean_error_m": .., ...}`; `prefix` names another frame, e.g. "workplane_"."""
        return {
            f"{prefix}mean_error_m": self.mean_m,
            f"{prefix}median_error_m": self.median_m,
            f"{prefix}std_error_m": self.std_m,
            f"{prefix}p95_error_m": self.p95_m,
        }


def summarize(errors: Iterable[float]) -> ErrorStats:
    """The statistics of `errors`; NaN or negative errors are a bug upstream, not data."""
    e = np.asarray(list(errors), dtype=float)
    if e.size and (not np.all(np.isfinite(e)) or np.any(e < 0)):
        raise ValueError("errors must be finite and non-negative")
    n = int(e.size)
    if n == 0:
        return ErrorStats(0, None, None, None, None)
    return ErrorStats(
        samples=n,
        mean_m=float(e.mean()),
        median_m=float(np.median(e)),
        std_m=float(e.std(ddof=1)) if n > 1 else None,
        p95_m=float(np.percentile(e, 95)),
    )


def distances(points: np.ndarray, truths: np.ndarray) -> np.ndarray:
    """Row-wise Euclidean distance between two (n, 3) arrays of points in one frame."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    t = np.asarray(truths, dtype=float).reshape(-1, 3)
    if p.shape != t.shape:
        raise ValueError(f"points {p.shape} and truths {t.shape} differ in shape")
    out: np.ndarray = np.linalg.norm(p - t, axis=1)
    return out


def ratio(numerator: float | None, denominator: float | None) -> float | None:
    """numerator / denominator, or None when either is missing or the denominator is zero."""
    if numerator is None or denominator is None or denominator <= 0.0:
        return None
    return float(numerator / denominator)


def spread(values: Sequence[tuple[int, float]]) -> dict[str, Any]:
    """One figure over a sweep's scenarios, given as (scenario index, value): how many, the
    median, p10 and p90 (linear interpolation, as `summarize`), and the lowest and highest with
    the scenario of each (the first on a tie); None throughout without values."""
    if not values:
        return dict.fromkeys(
            ("median", "p10", "p90", "min", "min_index", "max", "max_index"), None
        ) | {"scenarios": 0}
    v = np.array([x for _, x in values], dtype=float)
    low = min(values, key=lambda iv: iv[1])
    high = max(values, key=lambda iv: iv[1])
    return {
        "scenarios": len(values),
        "median": float(np.median(v)),
        "p10": float(np.percentile(v, 10)),
        "p90": float(np.percentile(v, 90)),
        "min": float(low[1]),
        "min_index": int(low[0]),
        "max": float(high[1]),
        "max_index": int(high[0]),
    }


#: A scenario's figure for a mode and key (a hand, a side l); None when it has none.
Figure = Callable[[Mapping[str, Any], str, str], float | None]


def head_to_head(
    entries: Sequence[Mapping[str, Any]],
    keys: Sequence[str],
    figure: Figure,
    holds: Callable[[float, float], bool],
) -> tuple[dict[str, float | None], dict[str, list[int]], dict[str, list[int]]]:
    """Per key, over all the sweep's scenarios: (the share where `holds(deixis, reference)`,
    the scenarios where it does not, those where either figure is missing). A missing figure
    counts as not holding, so the share is never over the convenient scenarios only."""
    share: dict[str, float | None] = {}
    lost: dict[str, list[int]] = {}
    unscored: dict[str, list[int]] = {}
    for key in keys:
        won = 0
        lost[key], unscored[key] = [], []
        for e in entries:
            own, ref = figure(e, "deixis", key), figure(e, "reference", key)
            if own is None or ref is None:
                unscored[key].append(int(e["index"]))
                lost[key].append(int(e["index"]))
            elif holds(own, ref):
                won += 1
            else:
                lost[key].append(int(e["index"]))
        share[key] = won / len(entries) if entries else None
    return share, lost, unscored
