"""The robustness sweep's statistics and report, pure: per-scenario results in, the sweep out.

Each scenario's figure per mode and hand is its mean error (camera frame) over all its gestured
points, as a single run reports it. Over the scenarios: median, 90th percentile (numpy's linear
interpolation, as `stats`) and the worst, of the scenarios that have that figure. deixis beats
the reference on a hand when its mean is lower; a scenario where either mode has no samples for
that hand (or that failed) counts as not beaten and is listed, so `beats_share` is over all N
scenarios, never over the convenient ones.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lab.evaluate.accuracy import ROLES
from lab.evaluate.report import md_table, pct_text
from lab.evaluate.scenarios import PARAMETER_COLUMNS, Scenario, parameter_cells
from lab.evaluate.stats import head_to_head, spread

MODES: tuple[str, ...] = ("reference", "deixis")


def scenario_entry(
    scenario: Scenario, summary: Mapping[str, Any] | None, error: str | None = None
) -> dict[str, Any]:
    """One scenario's JSON: its parameters and, when it ran, the single run's per-hand results."""
    entry: dict[str, Any] = {
        "index": scenario.index,
        "parameters": scenario.parameters(),
        "reference": {},
        "deixis": {},
        "hands": {},
        "complete": False,
        "short": [],
        "services_clean": None,
        "wall_time_s": None,
        "rays": None,
        "online_correction": None,
        "failed": error,
    }
    if summary is not None:
        entry.update(
            reference=dict(summary["reference"]),
            deixis=dict(summary["deixis"]),
            hands=dict(summary["hands"]),
            complete=bool(summary["complete"]),
            short=list(summary["short"]),
            services_clean=bool(summary["services_clean"]),
            wall_time_s=summary["wall_time_s"],
            rays=summary.get("rays"),
            online_correction=_online_brief(summary.get("online_correction")),
        )
    return entry


def _online_brief(online: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """A scenario's online-correction figures without the per-gesture sequence."""
    if online is None:
        return None
    out: dict[str, Any] = {"split": online["split"]}
    for role in ROLES:
        if role in online:
            out[role] = {k: v for k, v in online[role].items() if k != "sequence"}
    return out


#: The online-correction figures the sweep summarises, per hand: after and before the split.
ONLINE_FIGURES = (
    "mean_error_after_m",
    "mean_error_before_m",
    "uncorrected_error_after_m",
    "uncorrected_error_before_m",
)


def online_stats(
    entries: Sequence[Mapping[str, Any]], roles: Sequence[str]
) -> dict[str, Any] | None:
    """Per hand, the distribution over the scenarios of each online-correction figure (deixis
    after and before the split-th confirmation, and the same frames uncorrected); None when no
    scenario ran with --online-correction."""
    runs = [e for e in entries if e.get("online_correction")]
    if not runs:
        return None
    out: dict[str, Any] = {"split": runs[0]["online_correction"]["split"], "scenarios": len(runs)}
    for role in roles:
        out[role] = {}
        for fig in ONLINE_FIGURES:
            got = []
            for e in runs:
                v = e["online_correction"].get(role, {}).get(fig)
                if v is not None:
                    got.append((int(e["index"]), float(v)))
            s = spread(got)
            out[role][fig] = {
                "scenarios": s["scenarios"],
                "median": s["median"],
                "p90": s["p90"],
                "worst": s["max"],
            }
    return out


def mean_error(entry: Mapping[str, Any], mode: str, role: str) -> float | None:
    """A scenario's mean error for a mode and hand; None without samples."""
    st = entry.get(mode, {}).get(role)
    if not st or not st.get("samples"):
        return None
    value = st.get("mean_error_m")
    return None if value is None else float(value)


def _distribution(values: Sequence[tuple[int, float]]) -> dict[str, Any]:
    s = spread(values)
    return {
        "scenarios": s["scenarios"],
        "median_mean_error_m": s["median"],
        "p90_mean_error_m": s["p90"],
        "worst_mean_error_m": s["max"],
        "worst_index": s["max_index"],
    }


def sweep_stats(entries: Sequence[Mapping[str, Any]], roles: Sequence[str]) -> dict[str, Any]:
    """`sweep` of the JSON: beats_share per hand, and per mode and hand the distribution of the
    scenarios' mean errors (median, p90, worst), also flattened as `{mode}_median_mean_error_m`
    and `{mode}_p90_mean_error_m` per hand and `worst` per mode and hand."""
    roles = [r for r in ROLES if r in roles]
    n = len(entries)
    dist: dict[str, dict[str, Any]] = {}
    for mode in MODES:
        dist[mode] = {}
        for role in roles:
            got = [(int(e["index"]), mean_error(e, mode, role)) for e in entries]
            dist[mode][role] = _distribution([(i, v) for i, v in got if v is not None])
    beats, not_beaten, unscored = head_to_head(entries, roles, mean_error, lambda o, r: o < r)
    out: dict[str, Any] = {
        "scenarios": n,
        "failed": [int(e["index"]) for e in entries if e.get("failed")],
        "beats_share": beats,
        "not_beaten": not_beaten,
        "unscored": unscored,
    }
    for mode in MODES:
        for stat in ("median", "p90"):
            key = f"{stat}_mean_error_m"
            out[f"{mode}_{key}"] = {r: dist[mode][r][key] for r in roles}
    out["worst"] = {
        mode: {
            r: {
                "index": dist[mode][r]["worst_index"],
                "mean_error_m": dist[mode][r]["worst_mean_error_m"],
            }
            for r in roles
        }
        for mode in MODES
    }
    out["distribution"] = dist
    out["rays"] = ray_stats(entries, roles)
    online = online_stats(entries, roles)
    if online is not None:
        out["online_correction"] = online
    return out


def ray_stats(entries: Sequence[Mapping[str, Any]], roles: Sequence[str]) -> dict[str, Any]:
    """Per ray model and hand over the scenarios that measured rays: the median of the
    scenarios' mean errors and the share of them where the ray beats the reference's mean
    error (the sweep's test for a default ray: `lab/evaluate/rays.py` on the same frames)."""
    from lab.evaluate.rays import RAYS

    out: dict[str, Any] = {}
    for name in RAYS:
        out[name] = {}
        for role in roles:
            own: list[float] = []
            wins = 0
            for e in entries:
                r = (e.get("rays") or {}).get(role, {}).get(name)
                ref = mean_error(e, "reference", role)
                if not r or r.get("mean_error_m") is None or ref is None:
                    continue
                own.append(float(r["mean_error_m"]))
                wins += int(r["mean_error_m"] < ref)
            out[name][role] = {
                "scenarios": len(own),
                "median_mean_error_m": float(np.median(own)) if own else None,
                "beats_reference_share": wins / len(own) if own else None,
            }
    return out


# --- the report ---------------------------------------------------------------------------------


def ray_markdown(rays: Mapping[str, Any], roles: Sequence[str]) -> list[str]:
    """sweep.md's ray models section: per ray and hand, the median over scenarios (cm)."""
    if not any(v.get(r, {}).get("scenarios") for v in rays.values() for r in roles):
        return []
    rows: list[list[object]] = []
    for name, per in rays.items():
        row: list[object] = [name]
        for role in roles:
            st = per.get(role, {})
            row += [
                st.get("scenarios", 0),
                _cm(st.get("median_mean_error_m")),
                pct_text(st.get("beats_reference_share")),
            ]
        rows.append(row)
    header = ["ray"]
    for role in roles:
        header += [f"{role} n", f"{role} median", f"{role} beats reference"]
    return [
        "## Ray models (deixis frames, unsmoothed; `rays` of each scenario)",
        "",
        "Each ray cast per frame through the deixis frames' keypoints (`lab/evaluate/rays.py`); "
        "a scenario's figure is the ray's mean error, unsmoothed, against the reference's "
        "smoothed mean error.",
        "",
        md_table(header, rows),
        "",
    ]


def online_markdown(online: Mapping[str, Any] | None, roles: Sequence[str]) -> list[str]:
    """sweep.md's online-correction section (none without --online-correction)."""
    if online is None:
        return []
    rows: list[list[object]] = []
    for role in roles:
        for fig in ONLINE_FIGURES:
            d = online.get(role, {}).get(fig)
            if d is None:
                continue
            rows.append(
                [role, fig, d["scenarios"], _cm(d["median"]), _cm(d["p90"]), _cm(d["worst"])]
            )
    return [
        f"## Online correction (before and after the {online['split']}th confirmation)",
        "",
        "Deixis's mean error per scenario with `pointer.online_correction` learning from each "
        "confirmed gesture, and the same frames uncorrected (cm), over the scenarios.",
        "",
        md_table(["hand", "figure", "n", "median", "p90", "worst"], rows),
        "",
    ]


def _cm(value: float | None) -> str:
    return "-" if value is None else f"{value * 100:.2f}"


def human(result: Mapping[str, Any]) -> str:
    """The sweep in a few lines, per hand."""
    sw = result["sweep"]
    lines = [
        f"{sw['scenarios']} scenarios (seed {result['scenario_seed']}), {len(sw['failed'])} failed"
    ]
    for role, share in sw["beats_share"].items():
        parts = []
        for mode in MODES:
            d = sw["distribution"][mode][role]
            parts.append(
                f"{mode} median {_cm(d['median_mean_error_m'])} / p90 "
                f"{_cm(d['p90_mean_error_m'])} / worst {_cm(d['worst_mean_error_m'])} cm"
            )
        parts.append(f"deixis beats the reference in {pct_text(share)}")
        lines.append(f"{role}: " + ", ".join(parts))
    online = sw.get("online_correction")
    if online is not None:
        for role in sw["beats_share"]:
            got = online.get(role, {})
            after, raw = got.get("mean_error_after_m"), got.get("uncorrected_error_after_m")
            if after is None or raw is None or not after["scenarios"]:
                continue
            lines.append(
                f"{role}, online correction after {online['split']} confirmations "
                f"({after['scenarios']} scenarios): median {_cm(after['median'])} / p90 "
                f"{_cm(after['p90'])} / worst {_cm(after['worst'])} cm; the same frames "
                f"uncorrected median {_cm(raw['median'])} cm"
            )
    return "\n".join(lines)


def markdown(result: Mapping[str, Any]) -> str:
    """sweep.md: the distribution per hand, then each scenario's parameters and figures (cm)."""
    sw = result["sweep"]
    roles = list(sw["beats_share"])
    lines = [
        "# Pointing accuracy over drawn scenarios",
        "",
        f"{sw['scenarios']} scenarios drawn with scenario seed {result['scenario_seed']} "
        f"(`lab/evaluate/scenarios.py` documents the ranges); {result['samples_per_target']} "
        "gestured points per target and hand in each. A scenario's figure is its mean error "
        "(camera frame, cm); over the scenarios: median, 90th percentile and worst. A scenario "
        "where a mode has no samples for a hand counts as not beaten.",
        "",
        "## Over the scenarios",
        "",
    ]
    rows: list[list[object]] = []
    for role in roles:
        row: list[object] = [role]
        for mode in MODES:
            d = sw["distribution"][mode][role]
            row += [
                d["scenarios"],
                _cm(d["median_mean_error_m"]),
                _cm(d["p90_mean_error_m"]),
                _cm(d["worst_mean_error_m"]),
            ]
        row += [pct_text(sw["beats_share"][role]), ", ".join(map(str, sw["unscored"][role])) or "-"]
        rows.append(row)
    header = ["hand"]
    for mode in MODES:
        header += [f"{mode} n", f"{mode} median", f"{mode} p90", f"{mode} worst"]
    header += ["deixis beats reference", "unscored scenarios"]
    lines += [md_table(header, rows), ""]
    lines += ray_markdown(sw.get("rays") or {}, roles)
    lines += online_markdown(sw.get("online_correction"), roles)
    lines += ["## Per scenario", ""]
    srows: list[list[object]] = []
    for e in result["scenarios"]:
        row = [e["index"], *parameter_cells(e["parameters"])]
        for role in roles:
            row += [_cm(mean_error(e, m, role)) for m in MODES]
        row.append(e["failed"] or ("" if e["complete"] else "short"))
        srows.append(row)
    sheader = ["#", *PARAMETER_COLUMNS]
    for role in roles:
        sheader += [f"{role} {m}" for m in MODES]
    sheader.append("note")
    lines.append(md_table(sheader, srows))
    return "\n".join(lines)
