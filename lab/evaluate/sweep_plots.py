"""sweep.png: each scenario's mean error for both modes, one panel per hand (matplotlib Agg)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import lab.evaluate.report  # noqa: F401  (selects the Agg backend before pyplot)
from lab.evaluate.accuracy_plots import CM, MODE_COLORS
from lab.evaluate.sweep import MODES, mean_error

MARKERS = {"reference": "s", "deixis": "o"}


def plot_sweep(path: Path, result: Mapping[str, Any]) -> Path:
    """Per hand: both modes' mean error per scenario (a segment joins a scenario's pair, green
    where deixis wins), each mode's median over the scenarios dashed, failed ones marked."""
    import matplotlib.pyplot as plt

    sw = result["sweep"]
    roles = list(sw["beats_share"])
    entries = result["scenarios"]
    fig, axes = plt.subplots(
        len(roles),
        1,
        figsize=(max(6.0, 0.45 * len(entries) + 3.0), 3.4 * len(roles) + 0.6),
        squeeze=False,
    )
    for ax, role in zip(axes[:, 0], roles, strict=True):
        top = 0.0
        for e in entries:
            i = int(e["index"])
            ref, own = mean_error(e, "reference", role), mean_error(e, "deixis", role)
            if ref is not None and own is not None:
                color = "#1b9e77" if own < ref else "#bbbbbb"
                ax.plot([i, i], [ref * CM, own * CM], color=color, lw=2.0, zorder=1)
            if e.get("failed") or (ref is None and own is None):
                ax.axvspan(i - 0.4, i + 0.4, color="#f4cccc", zorder=0)
        for mode in MODES:
            xs, ys = [], []
            for e in entries:
                v = mean_error(e, mode, role)
                if v is not None:
                    xs.append(int(e["index"]))
                    ys.append(v * CM)
            top = max([top, *ys])
            ax.scatter(
                xs, ys, marker=MARKERS[mode], color=MODE_COLORS[mode], s=34, zorder=3, label=mode
            )
            median = sw["distribution"][mode][role]["median_mean_error_m"]
            if median is not None:
                ax.axhline(
                    median * CM,
                    color=MODE_COLORS[mode],
                    ls="--",
                    lw=1.0,
                    zorder=2,
                    label=f"{mode} median {median * CM:.2f} cm",
                )
        share = sw["beats_share"][role]
        won = "-" if share is None else f"{100 * share:.0f} %"
        ax.set_title(
            f"{role.replace('_', '-')} hand: deixis beats the reference in {won}", fontsize=10
        )
        ax.set_ylabel("mean error (cm), camera frame")
        ax.set_ylim(0, top * 1.15 if top > 0 else 1.0)
        ax.set_xticks([int(e["index"]) for e in entries])
        ax.set_xlim(-0.7, len(entries) - 0.3)
        ax.legend(fontsize=7, loc="upper left", ncol=2)
    axes[-1, 0].set_xlabel("scenario (shaded: failed or no points)")
    fig.suptitle(
        f"Mean pointing error per drawn scenario (scenario seed {result['scenario_seed']}, "
        f"{result['samples_per_target']} points per target)",
        fontsize=11,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
