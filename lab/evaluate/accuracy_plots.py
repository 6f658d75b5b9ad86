"""The accuracy protocol's PNG plots: error heat map, scatter of the gestured points, bars.

Every plot puts the modes side by side on shared scales, in centimetres on the workplane
(x toward marker 103, y toward marker 101, the operator beyond the far edge y = board height).
`idw` is pure; the rest draws with matplotlib's Agg backend (selected by report.py).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import lab.evaluate.report  # noqa: F401  (selects the Agg backend before pyplot)
from lab.evaluate.accuracy import PAPER_REFERENCE_MEAN_M, ROLES, Gesture, Sample, SampleKey
from settings.board import BoardConfig

CM = 100.0
MODE_COLORS = {"reference": "#d95f02", "deixis": "#1b9e77"}


def _label(ax: Any, x: float, y: float, text: str, color: str) -> None:
    """A small bold label just above a target on the heat map."""
    ax.annotate(
        text,
        (x, y),
        xytext=(0, 7),
        textcoords="offset points",
        ha="center",
        fontsize=7,
        color=color,
        fontweight="bold",
    )


def idw(
    points: np.ndarray, values: np.ndarray, xs: np.ndarray, ys: np.ndarray, power: float = 2.0
) -> np.ndarray:
    """Inverse-distance-weighted interpolation of `values` at `points` (k, 2) over the grid
    xs x ys; shape (len(ys), len(xs)). Exact at the points; the whole table is covered (a
    triangulation would leave the corners outside the targets' hull blank)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    v = np.asarray(values, dtype=float).reshape(-1)
    if p.shape[0] != v.shape[0] or p.shape[0] == 0:
        raise ValueError("idw needs as many values as points, at least one")
    gx, gy = np.meshgrid(np.asarray(xs, dtype=float), np.asarray(ys, dtype=float))
    d = np.hypot(gx[..., None] - p[:, 0], gy[..., None] - p[:, 1])
    exact = d < 1e-12
    w = 1.0 / np.maximum(d, 1e-12) ** power
    out: np.ndarray = (w * v).sum(axis=-1) / w.sum(axis=-1)
    hit = exact.any(axis=-1)
    if hit.any():
        out[hit] = v[np.argmax(exact[hit], axis=-1)]
    return out


def _roles(summary: Mapping[str, Any], modes: Sequence[str]) -> list[str]:
    return [r for r in ROLES if r in summary.get(modes[0], {})]


def _hand_label(summary: Mapping[str, Any], role: str) -> str:
    side = summary.get("hands", {}).get(role, "?")
    return f"{role.replace('_', '-')} ({side}) hand"


def _target_xy(summary: Mapping[str, Any], board: BoardConfig, name: str) -> tuple[float, float]:
    """A target's ground truth on the workplane (measured or simulated), else the board's."""
    for mode_targets in summary.get("targets", {}).values():
        for role_targets in mode_targets.values():
            wp = role_targets.get(name, {}).get("truth_workplane_m")
            if wp is not None:
                return float(wp[0]), float(wp[1])
    x, y = board.targets[name]
    return float(x), float(y)


def _board_outline(ax: Any, board: BoardConfig) -> None:
    w, h = board.width_m * CM, board.height_m * CM
    ax.plot([0, w, w, 0, 0], [0, 0, h, h, 0], color="0.3", lw=0.8, ls="--")
    s = board.marker_size_m * CM
    for mx, my, mid in zip((0, 0, w, w), (0, h, h, 0), board.marker_ids, strict=True):
        ax.add_patch(_rect(mx - s / 2, my - s / 2, s, s, fc="0.15", ec="none", alpha=0.5, zorder=3))
        ax.text(mx, my, str(mid), color="white", ha="center", va="center", fontsize=6, zorder=4)


def _rect(x: float, y: float, w: float, h: float, **kw: Any) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, **kw)


def _table_axes(ax: Any, board: BoardConfig) -> None:
    m = board.margin_m * CM
    ax.set_xlim(-m, board.width_m * CM + m)
    ax.set_ylim(-m, board.height_m * CM + m)
    ax.set_aspect("equal")
    ax.set_xlabel("workplane x (cm)")
    ax.set_ylabel("workplane y (cm), operator beyond the top edge")


def heatmap(
    path: Path, summary: Mapping[str, Any], board: BoardConfig, modes: Sequence[str]
) -> Path | None:
    """Per-target mean error (camera frame) interpolated over the table, one panel per hand
    and mode, one colour scale for all."""
    import matplotlib.pyplot as plt

    roles = _roles(summary, modes)
    cells: dict[tuple[str, str], tuple[np.ndarray, np.ndarray, list[str]]] = {}
    vmax = 0.0
    for role in roles:
        for mode in modes:
            per = summary["targets"][mode][role]
            names = [t for t, st in per.items() if st["mean_error_m"] is not None]
            if not names:
                continue
            xy = np.array([_target_xy(summary, board, t) for t in names]) * CM
            val = np.array([per[t]["mean_error_m"] for t in names]) * CM
            cells[(role, mode)] = (xy, val, names)
            vmax = max(vmax, float(val.max()))
    if not cells:
        return None
    xs = np.linspace(0, board.width_m * CM, 161)
    ys = np.linspace(0, board.height_m * CM, 121)
    fig, axes = plt.subplots(
        len(roles), len(modes), figsize=(5.6 * len(modes), 4.2 * len(roles) + 0.6), squeeze=False
    )
    image = None
    for i, role in enumerate(roles):
        for j, mode in enumerate(modes):
            ax = axes[i][j]
            _table_axes(ax, board)
            _board_outline(ax, board)
            st = summary[mode][role]
            mean = st["mean_error_m"]
            title = f"{mode}, {_hand_label(summary, role)}"
            title += (
                "" if mean is None else f"\nmean {mean * CM:.2f} cm over {st['samples']} points"
            )
            ax.set_title(title, fontsize=10)
            if (role, mode) not in cells:
                ax.text(0.5, 0.5, "no samples", transform=ax.transAxes, ha="center")
                continue
            xy, val, names = cells[(role, mode)]
            for t in summary["targets"][mode][role]:
                if t not in names:  # asked for, but no point: say so on the map
                    x, y = (v * CM for v in _target_xy(summary, board, t))
                    ax.plot(x, y, "x", color="red", ms=8, mew=2, zorder=5)
                    _label(ax, x, y, f"{t}\nno points", "red")
            grid = idw(xy, val, xs, ys)
            image = ax.imshow(
                grid,
                origin="lower",
                extent=(xs[0], xs[-1], ys[0], ys[-1]),
                cmap="viridis",
                vmin=0.0,
                vmax=vmax,
                interpolation="bilinear",
            )
            ax.scatter(xy[:, 0], xy[:, 1], s=28, facecolors="none", edgecolors="white", lw=1.2)
            for (x, y), v, name in zip(xy, val, names, strict=True):
                _label(ax, x, y, f"{name}\n{v:.1f}", "white")
    fig.suptitle(
        "Mean pointing error per target (camera frame), inverse-distance interpolated over the "
        "table",
        fontsize=11,
    )
    fig.tight_layout(rect=(0, 0, 0.9, 0.95))
    if image is not None:
        cax = fig.add_axes((0.91, 0.12, 0.018, 0.76))
        fig.colorbar(image, cax=cax, label="mean error (cm)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _by_role_mode(
    gestures: Sequence[Gesture], samples: Mapping[SampleKey, Sequence[Sample]], role: str, mode: str
) -> list[tuple[Gesture, Sequence[Sample]]]:
    return [(g, samples.get((mode, g.index), ())) for g in gestures if g.role == role]


def scatter(
    path: Path,
    summary: Mapping[str, Any],
    board: BoardConfig,
    gestures: Sequence[Gesture],
    samples: Mapping[SampleKey, Sequence[Sample]],
    modes: Sequence[str],
) -> Path | None:
    """The gestured points on the table (workplane), coloured by target, targets marked."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    roles = _roles(summary, modes)
    if not any(samples.values()):
        return None
    names = list(dict.fromkeys(g.target for g in gestures))
    cmap = plt.get_cmap("tab10")
    colors = {t: cmap(i % 10) for i, t in enumerate(names)}
    fig, axes = plt.subplots(
        len(roles),
        len(modes),
        figsize=(5.2 * len(modes), 4.7 * len(roles) + 1.3),
        squeeze=False,
    )
    for i, role in enumerate(roles):
        for j, mode in enumerate(modes):
            ax = axes[i][j]
            _table_axes(ax, board)
            _board_outline(ax, board)
            for g, got in _by_role_mode(gestures, samples, role, mode):
                tx, ty = _target_xy(summary, board, g.target)
                ax.add_patch(
                    Circle(
                        (tx * CM, ty * CM),
                        board.target_radius_m * CM,
                        fill=False,
                        ec="k",
                        lw=0.8,
                        zorder=4,
                    )
                )
                ax.plot(tx * CM, ty * CM, "k+", ms=8, zorder=5)
                pts = np.array([s.point_workplane for s in got if s.point_workplane is not None])
                if pts.size:
                    ax.scatter(
                        pts[:, 0] * CM, pts[:, 1] * CM, s=5, color=colors[g.target], alpha=0.55
                    )
            st = summary[mode][role]
            mean = st["workplane_mean_error_m"]
            title = f"{mode}, {_hand_label(summary, role)}"
            title += "" if mean is None else f"\nworkplane mean {mean * CM:.2f} cm"
            ax.set_title(title, fontsize=10)
    handles = [
        Line2D([], [], marker="o", ls="", color=colors[t], label=t, markersize=6) for t in names
    ] + [Line2D([], [], marker="+", ls="", color="k", label="target (truth)", markersize=8)]
    fig.legend(
        handles=handles,
        loc="lower center",
        ncol=min(len(handles), 6),
        fontsize=8,
        title="gestured points",
    )
    fig.suptitle("Gestured points on the table (workplane frame)", fontsize=11)
    fig.tight_layout(rect=(0, 0.1 if len(handles) > 6 else 0.07, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def scatter_offsets(
    path: Path,
    summary: Mapping[str, Any],
    gestures: Sequence[Gesture],
    samples: Mapping[SampleKey, Sequence[Sample]],
    modes: Sequence[str],
) -> Path | None:
    """Per target: each point's offset from the truth (workplane, cm), modes overlaid."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    roles = _roles(summary, modes)
    names = list(dict.fromkeys(g.target for g in gestures))
    offsets: dict[tuple[str, str, str], np.ndarray] = {}
    for g in gestures:
        for mode in modes:
            got = [
                s.point_workplane - s.truth_workplane
                for s in samples.get((mode, g.index), ())
                if s.point_workplane is not None and s.truth_workplane is not None
            ]
            if got:
                offsets[(g.role, g.target, mode)] = np.array(got)[:, :2] * CM
    if not offsets:
        return None
    every = np.concatenate(list(offsets.values()))
    lim = max(2.0, float(np.percentile(np.abs(every), 99)) * 1.15)
    cols = min(5, len(names))
    per_role = -(-len(names) // cols)  # rows of targets per hand
    fig, axes = plt.subplots(
        len(roles) * per_role,
        cols,
        figsize=(2.3 * cols + 1.6, 2.3 * len(roles) * per_role + 0.9),
        squeeze=False,
        sharex=True,
        sharey=True,
    )
    for i, role in enumerate(roles):
        for k, name in enumerate(names):
            row, col = i * per_role + k // cols, k % cols
            ax = axes[row][col]
            ax.axhline(0, color="0.8", lw=0.6)
            ax.axvline(0, color="0.8", lw=0.6)
            empty = True
            for mode in modes:
                off = offsets.get((role, name, mode))
                if off is None:
                    continue
                empty = False
                c = MODE_COLORS.get(mode, "0.4")
                ax.scatter(off[:, 0], off[:, 1], s=4, color=c, alpha=0.5)
                m = off.mean(axis=0)
                ax.plot(m[0], m[1], marker="X", color=c, mec="k", mew=0.6, ms=8)
            if empty:
                ax.text(0.5, 0.75, "no points", transform=ax.transAxes, ha="center", fontsize=8)
            ax.plot(0, 0, "k+", ms=10)
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, lim)
            ax.set_aspect("equal")
            ax.set_title(f"{name}, {role.replace('_', '-')}", fontsize=8)
            if col == 0:
                ax.set_ylabel(f"{_hand_label(summary, role)}\ndy (cm)", fontsize=8)
            if row == len(roles) * per_role - 1:
                ax.set_xlabel("dx (cm)", fontsize=8)
            ax.tick_params(labelsize=7)
        for k in range(len(names), per_role * cols):  # the last row's unused panels
            axes[i * per_role + k // cols][k % cols].set_visible(False)
    handles = [
        Line2D([], [], marker="o", ls="", color=MODE_COLORS.get(m, "0.4"), label=m) for m in modes
    ] + [
        Line2D([], [], marker="X", ls="", color="0.5", mec="k", label="mean offset"),
        Line2D([], [], marker="+", ls="", color="k", label="target (truth)"),
    ]
    fig.legend(handles=handles, loc="center right", fontsize=8)
    fig.suptitle("Gestured point minus target, per target (workplane frame, cm)", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1.0 - 1.3 / fig.get_figwidth(), 0.93))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def bars(path: Path, summary: Mapping[str, Any], modes: Sequence[str]) -> Path | None:
    """Mean error per hand and mode (std as error bar, p95 as a tick), the paper's band."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    roles = _roles(summary, modes)
    if not roles:
        return None
    fig, ax = plt.subplots(figsize=(2.6 * len(roles) + 3.0, 4.4))
    width = 0.8 / len(modes)
    top = 0.0
    for i, role in enumerate(roles):
        lo, hi = PAPER_REFERENCE_MEAN_M[role]  # type: ignore[index]
        # On top of the bars, translucent: the published range is what the bars are read
        # against.
        ax.fill_between(
            [i - 0.45, i + 0.45], lo * CM, hi * CM, color="0.2", alpha=0.3, lw=0, zorder=4
        )
        for level in (lo, hi):
            ax.plot([i - 0.45, i + 0.45], [level * CM] * 2, color="0.2", lw=0.8, ls="--", zorder=4)
        for j, mode in enumerate(modes):
            st = summary[mode][role]
            mean = st["mean_error_m"]
            if mean is None:
                continue
            x = i - 0.4 + width * (j + 0.5)
            std = st["std_error_m"] or 0.0
            ax.bar(
                x,
                mean * CM,
                width * 0.9,
                yerr=std * CM,
                capsize=4,
                color=MODE_COLORS.get(mode, "0.4"),
                zorder=2,
            )
            if st["p95_error_m"] is not None:
                ax.plot(x, st["p95_error_m"] * CM, marker="_", ms=18, mew=2, color="k", zorder=3)
                top = max(top, st["p95_error_m"] * CM)
            above = max(mean + std, st["p95_error_m"] or 0.0) * CM
            ax.annotate(
                f"mean {mean * CM:.2f} cm\nn = {st['samples']}",
                (x, above),
                xytext=(0, 5),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=8,
                zorder=5,
            )
            top = max(top, above * 1.12)
            top = max(top, (mean + std) * CM, hi * CM)
    ax.set_xticks(range(len(roles)))
    ax.set_xticklabels([_hand_label(summary, r) for r in roles])
    ax.set_ylabel("error (cm), camera frame")
    ax.set_ylim(0, top * 1.15 if top > 0 else 1.0)
    ax.set_title(
        f"Mean pointing error per hand ({summary.get('source')}, "
        f"{summary.get('samples_per_target')} points per target)",
        fontsize=10,
    )
    handles: list[Any] = [
        Patch(color=MODE_COLORS.get(m, "0.4"), label=f"{m} mean ± std") for m in modes
    ]
    handles += [
        Line2D([], [], marker="_", ls="", color="k", ms=14, mew=2, label="95th percentile"),
        Patch(color="0.2", alpha=0.3, label="paper, reference method: mean range"),
    ]
    ax.legend(handles=handles, fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_plots(
    directory: Path,
    summary: Mapping[str, Any],
    board: BoardConfig,
    gestures: Sequence[Gesture],
    samples: Mapping[SampleKey, Sequence[Sample]],
    modes: Sequence[str],
) -> list[Path]:
    """Every plot that has data; the paths written."""
    made = [
        heatmap(directory / "accuracy_heatmap.png", summary, board, modes),
        scatter(directory / "accuracy_scatter.png", summary, board, gestures, samples, modes),
        scatter_offsets(
            directory / "accuracy_scatter_targets.png", summary, gestures, samples, modes
        ),
        bars(directory / "accuracy_bars.png", summary, modes),
    ]
    return [p for p in made if p is not None]
