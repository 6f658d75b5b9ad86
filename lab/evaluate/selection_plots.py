"""PNG plots of the pick and place protocols, both pointer modes on the same axes."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from lab.evaluate.selection_scoring import Outcome, SquareArea, judge_pick, judge_place

COLORS = {"deixis": "#1f77b4", "reference": "#ff7f0e"}
MARKERS = {"deixis": "o", "reference": "s"}
LINES = {"deixis": "-", "reference": "--"}


def _pyplot() -> ModuleType:
    """pyplot on the Agg backend (as `report` selects it): no display on cell PCs or CI."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _color(mode: str) -> str:
    return COLORS.get(mode, "#555555")


def plot_success(
    path: Path,
    lengths_cm: Sequence[float],
    rates: Mapping[str, Sequence[float | None]],
    *,
    xlabel: str,
    title: str,
    scenarios: Mapping[str, Sequence[Sequence[float | None]]] | None = None,
) -> Path:
    """Success rate against a length (side l or area size), one line per mode. A sweep gives
    each scenario's rates per mode too (`scenarios`, thin lines) and its medians as `rates`:
    the spread a single run hides."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    order = sorted(range(len(lengths_cm)), key=lambda i: lengths_cm[i])
    xs = [lengths_cm[i] for i in order]

    def pct(values: Sequence[float | None]) -> list[float]:
        ys = [values[i] for i in order]
        return [100.0 * y if y is not None and math.isfinite(y) else math.nan for y in ys]

    for mode, runs in (scenarios or {}).items():
        for values in runs:
            ax.plot(xs, pct(values), color=_color(mode), alpha=0.3, linewidth=0.9)
    for mode, values in rates.items():
        ax.plot(
            xs,
            pct(values),
            marker=MARKERS.get(mode, "o"),
            color=_color(mode),
            label=mode if scenarios is None else f"{mode} median",
            linewidth=1.6 if scenarios is None else 2.4,
            linestyle=LINES.get(mode, "-"),
            markerfacecolor=_color(mode) if mode == "deixis" else "none",
            markersize=7 if mode == "deixis" else 9,  # equal rates: both stay visible
        )
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(-3, 103)
    if len(xs) > 1 and xs[-1] / xs[0] > 4:
        ax.set_xscale("log")
    ax.set_xticks(xs)
    ax.set_xticklabels([f"{x:g}" for x in xs])
    ax.minorticks_off()
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _legend(fig: Any, ax: Any) -> None:
    """One legend for the figure, above the panels, so it hides no point."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="upper right", ncol=len(labels), fontsize=8, frameon=False)


def _panels(plt: Any, keys: Sequence[str], width: float, height: float) -> tuple[Any, list[Any]]:
    """A figure with one panel per key, up to 4 a row, the spare panels blanked."""
    cols = min(len(keys), 4)
    rows = math.ceil(len(keys) / cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(width * cols, height * rows), dpi=110, squeeze=False
    )
    for ax in axes.flat[len(keys) :]:
        ax.axis("off")
    return fig, list(axes.flat[: len(keys)])


def plot_pick_points(
    path: Path,
    bolts: Mapping[str, Mapping[str, Sequence[float]]],
    outcomes: Sequence[Outcome],
) -> Path:
    """Per side l: the bolts and every answered gesture's stable mean (centimetres from the
    square's centre), filled when the right bolt was picked, a cross when a wrong one was."""
    plt = _pyplot()
    from matplotlib.patches import Circle

    keys = list(bolts)
    fig, axes = _panels(plt, keys, 3.2, 3.3)
    for ax, key in zip(axes, keys, strict=True):
        layout = bolts[key]
        cx = sum(p[0] for p in layout.values()) / len(layout)
        cy = sum(p[1] for p in layout.values()) / len(layout)
        reach = float(key) * 0.5 + 4.0
        for name, (bx, by) in layout.items():
            x, y = 100.0 * (bx - cx), 100.0 * (by - cy)
            ax.add_patch(Circle((x, y), 0.9, facecolor="#cccccc", edgecolor="black", lw=0.8))
            ax.annotate(name, (x, y), xytext=(4, 4), textcoords="offset points", fontsize=7)
        for mode in COLORS:
            ok = [[], []]  # type: list[list[float]]
            bad = [[], []]  # type: list[list[float]]
            for o in outcomes:
                if o.key != key or o.mode != mode or o.gesture_point is None:
                    continue
                dest = ok if judge_pick(o) is None else bad
                x, y = 100.0 * (o.gesture_point[0] - cx), 100.0 * (o.gesture_point[1] - cy)
                reach = max(reach, abs(x) + 1.5, abs(y) + 1.5)
                dest[0].append(x)
                dest[1].append(y)
            ax.scatter(*ok, s=12, color=_color(mode), marker=MARKERS[mode], alpha=0.6, label=mode)
            ax.scatter(*bad, s=22, color=_color(mode), marker="x", alpha=0.9)
        ax.set_xlim(-reach, reach)
        ax.set_ylim(-reach, reach)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.25)
        ax.set_title(f"l = {key} cm", fontsize=9)
        ax.tick_params(labelsize=7)
    _legend(fig, axes[0])
    fig.suptitle(
        "Pick: gestured points (stable means) around the bolts, cm from the square centre "
        "(+y away from the camera); x = wrong bolt",
        fontsize=9,
    )
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.95))
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_place_offsets(
    path: Path,
    layouts: Mapping[str, Sequence[SquareArea]],
    outcomes: Sequence[Outcome],
) -> Path:
    """Per area size: every answered gesture's stable mean relative to its aimed area, in area
    units (the square is the area, its centre the aim point); a cross for a failed selection."""
    plt = _pyplot()
    from matplotlib.patches import Rectangle

    keys = list(layouts)
    fig, axes = _panels(plt, keys, 3.4, 3.9)
    for ax, key in zip(axes, keys, strict=True):
        by_id = {a.id: a for a in layouts[key]}
        ax.add_patch(Rectangle((-0.5, -0.5), 1.0, 1.0, fill=False, edgecolor="black", lw=1.0))
        ax.plot([0], [0], marker="+", color="black", markersize=10)
        reach = 0.75
        for mode in COLORS:
            ok = [[], []]  # type: list[list[float]]
            bad = [[], []]  # type: list[list[float]]
            for o in outcomes:
                if o.key != key or o.mode != mode or o.gesture_point is None:
                    continue
                if o.target not in by_id:
                    continue
                ux, uy = by_id[o.target].units(o.gesture_point)
                reach = max(reach, abs(ux) + 0.1, abs(uy) + 0.1)
                dest = ok if judge_place(o, by_id) is None else bad
                dest[0].append(ux)
                dest[1].append(uy)
            ax.scatter(*ok, s=12, color=_color(mode), marker=MARKERS[mode], alpha=0.6, label=mode)
            ax.scatter(*bad, s=22, color=_color(mode), marker="x", alpha=0.9)
        ax.set_xlim(-reach, reach)
        ax.set_ylim(-reach, reach)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.25)
        ax.set_title(f"s = {key} cm", fontsize=9)
        ax.set_xlabel("x offset / s", fontsize=8)
        ax.set_ylabel("y offset / s", fontsize=8)
        ax.tick_params(labelsize=7)
    _legend(fig, axes[0])
    fig.suptitle(
        "Place: gestured points relative to the aimed area (the square), area units; x = failed",
        fontsize=9,
    )
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.93))
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_time_to_select(
    path: Path, keys: Sequence[str], outcomes: Sequence[Outcome], *, xlabel: str, title: str
) -> Path:
    """Time to select of the answered gestures per key (side l or area size), a box per mode
    side by side (median, quartiles, whiskers at p10 and p90)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.8, 4.2), dpi=120)
    modes = list(COLORS)
    width = 0.8 / len(modes)
    for m, mode in enumerate(modes):
        data = [
            [
                o.time_to_select_s
                for o in outcomes
                if o.mode == mode and o.key == key and o.time_to_select_s is not None
            ]
            for key in keys
        ]
        at = [i + (m - (len(modes) - 1) / 2) * width for i in range(len(keys))]
        kept = [(x, d) for x, d in zip(at, data, strict=True) if d]
        if not kept:
            continue
        box = ax.boxplot(
            [d for _, d in kept],
            positions=[x for x, _ in kept],
            widths=width * 0.9,
            whis=(10, 90),
            patch_artist=True,
            showfliers=False,
            medianprops={"color": "black"},
        )
        for patch in box["boxes"]:
            patch.set_facecolor(_color(mode))
            patch.set_alpha(0.5)
        ax.plot([], [], color=_color(mode), linewidth=6, alpha=0.5, label=mode)
    ax.set_xticks(range(len(keys)))
    ax.set_xticklabels(list(keys))
    ax.set_xlabel(xlabel)
    ax.set_ylabel("time to select (s)")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(loc="upper right")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
