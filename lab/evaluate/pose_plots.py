"""PNG plots of `deixis evaluate pose`: per keypoint figures and detection per phase."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import lab.evaluate.report  # noqa: F401  (selects the Agg backend before pyplot)
from lab.evaluate.pose_scoring import PHASES


def _nan(value: float | None, scale: float = 1.0) -> float:
    return math.nan if value is None else scale * value


def plot_keypoints(path: Path, results: Mapping[str, Any]) -> Path:
    """Per keypoint: detection and swap rates (left), median and p95 pixel error (right)."""
    import matplotlib.pyplot as plt

    kps = results["keypoints"]
    names = list(kps)
    y = np.arange(len(names))
    fig, (ax1, ax2) = plt.subplots(
        1, 2, figsize=(10.0, 0.28 * max(len(names), 6) + 1.6), dpi=110, sharey=True
    )
    det = [_nan(kps[n]["detected"], 100.0) for n in names]
    swaps = [_nan(kps[n]["swaps"], 100.0) for n in names]
    ax1.barh(y - 0.2, det, height=0.4, color="#1b9e77", label="detected")
    ax1.barh(y + 0.2, swaps, height=0.4, color="#d95f02", label="left/right swapped")
    ax1.set_xlim(0, 100)
    ax1.set_xlabel("% of frames (detected: of frames in view; swapped: of detections)")
    ax1.set_yticks(y)
    ax1.set_yticklabels(names, fontsize=8)
    ax1.invert_yaxis()
    ax1.grid(True, axis="x", alpha=0.3)
    ax1.legend(loc="lower right", fontsize=8)
    med = [_nan(kps[n]["median_px"]) for n in names]
    p95 = [_nan(kps[n]["p95_px"]) for n in names]
    ax2.barh(y, p95, height=0.6, color="#cccccc", label="p95")
    ax2.barh(y, med, height=0.6, color="#7570b3", label="median")
    finite = [v for v in p95 + med if math.isfinite(v)]
    if finite and max(finite) / max(min(finite), 0.1) > 30:
        ax2.set_xscale("log")
    ax2.set_xlabel("pixel error of detections")
    ax2.grid(True, axis="x", alpha=0.3)
    ax2.legend(loc="lower right", fontsize=8)
    fig.suptitle(
        f"{results['backend']} vs simulated truth: {results['frames']} frames, operator found "
        f"{_nan(results['operator_found'], 100.0):.0f} %",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_phases(path: Path, results: Mapping[str, Any]) -> Path:
    """Detection rate per keypoint and gesture phase, as a heat map with the rates written in."""
    import matplotlib.pyplot as plt

    names = list(results["keypoints"])
    phases = [p for p in PHASES if p in results["phases"]]
    grid = np.full((len(names), len(phases)), np.nan)
    for j, phase in enumerate(phases):
        kps = results["phases"][phase]["keypoints"]
        for i, name in enumerate(names):
            grid[i, j] = _nan(kps.get(name, {}).get("detected"), 100.0)
    fig, ax = plt.subplots(
        figsize=(1.2 * len(phases) + 3.0, 0.28 * max(len(names), 6) + 1.4), dpi=110
    )
    im = ax.imshow(grid, vmin=0, vmax=100, cmap="viridis", aspect="auto")
    for i in range(len(names)):
        for j in range(len(phases)):
            v = grid[i, j]
            ax.text(
                j,
                i,
                "-" if math.isnan(v) else f"{v:.0f}",
                ha="center",
                va="center",
                fontsize=7,
                color="#777777" if math.isnan(v) else "white" if v < 55 else "black",
            )
    ax.set_xticks(range(len(phases)))
    ax.set_xticklabels([f"{p}\n({results['phases'][p]['frames']})" for p in phases], fontsize=8)
    ax.set_yticks(range(len(names)))
    ax.set_yticklabels(names, fontsize=8)
    fig.colorbar(im, ax=ax, label="detected (% of frames in view)")
    ax.set_title(f"{results['backend']}: detection per gesture phase (frames)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
