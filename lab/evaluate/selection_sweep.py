"""The pick and place sweeps' statistics and report, pure: per-scenario results in, the sweep out.

A scenario's figure per mode and key (the side l or size s, cm) is its success rate, as its
single run reports it. Over the scenarios that have the figure: median, p10, p90 (numpy's
linear interpolation, as `stats`) and the lowest. deixis holds its own on a key when its success
rate is >= the reference's (the same gestures go to both servers, so a tie is common at easy
sizes); a scenario that failed, or where either mode has no rate, counts as not holding and is
listed, so `at_least_share` is over all N scenarios, never over the convenient ones.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from lab.evaluate.cell import MODES
from lab.evaluate.report import md_table, pct_text
from lab.evaluate.scenarios import PARAMETER_COLUMNS, Scenario, parameter_cells
from lab.evaluate.stats import head_to_head, spread

#: Per protocol: the key's letter and what it measures (for tables and plots).
UNITS: dict[str, tuple[str, str]] = {
    "pick": ("l", "bolt square side l (cm)"),
    "place": ("s", "area side s (cm)"),
}
#: The success rate's statistics over the scenarios, flattened as `{mode}_{stat}_success_rate`.
STATS: tuple[str, ...] = ("median", "p10", "min", "p90")


def scenario_entry(
    scenario: Scenario, results: Mapping[str, Any] | None, error: str | None = None
) -> dict[str, Any]:
    """One scenario's JSON: its drawn parameters and, when it ran, its single run's summary
    (`results`, what `deixis evaluate pick|place --json` prints); `failed` says why not."""
    return {
        "index": scenario.index,
        "parameters": scenario.parameters(),
        "failed": error,
        "results": None if results is None else dict(results),
    }


def success_rate(entry: Mapping[str, Any], mode: str, key: str) -> float | None:
    """A scenario's success rate for a mode and key; None when it has none (failed, or no
    selection at that key)."""
    value = ((entry.get("results") or {}).get(mode) or {}).get("success_rate", {}).get(key)
    if value is None or not math.isfinite(value):
        return None
    return float(value)


def sweep_stats(entries: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> dict[str, Any]:
    """`sweep` of the JSON: per key `at_least_share` (deixis >= the reference), the scenarios
    where it is not (`below`; `unscored` those without both rates), and per mode and key the
    spread of the success rates (`distribution`), flattened per statistic as well."""
    n = len(entries)
    dist = {
        mode: {
            key: spread(
                [
                    (int(e["index"]), v)
                    for e in entries
                    if (v := success_rate(e, mode, key)) is not None
                ]
            )
            for key in keys
        }
        for mode in MODES
    }
    share, below, unscored = head_to_head(entries, keys, success_rate, lambda o, r: o >= r)
    out: dict[str, Any] = {
        "scenarios": n,
        "failed": [int(e["index"]) for e in entries if e.get("failed")],
        "keys": list(keys),
        "at_least_share": share,
        "below": below,
        "unscored": unscored,
    }
    for mode in MODES:
        for stat in STATS:
            out[f"{mode}_{stat}_success_rate"] = {k: dist[mode][k][stat] for k in keys}
    out["distribution"] = dist
    return out


# --- the report ---------------------------------------------------------------------------------


def brief(entry: Mapping[str, Any], unit: str) -> str:
    """A scenario's success rates in one progress line."""
    keys = list((entry.get("results") or {}).get(MODES[0], {}).get("success_rate", {}))
    return (
        ", ".join(
            f"{unit}={k} " + " / ".join(pct_text(success_rate(entry, m, k)) for m in MODES)
            for k in keys
        )
        + f" ({' / '.join(MODES)})"
    )


def summary_table(result: Mapping[str, Any]) -> str:
    """Per key: each mode's success rate over the scenarios, and how often deixis holds."""
    sw = result["sweep"]
    unit = UNITS[result["protocol"]][0]
    rows: list[list[object]] = []
    for key in sw["keys"]:
        row: list[object] = [key]
        for mode in MODES:
            d = sw["distribution"][mode][key]
            row += [d["scenarios"], *(pct_text(d[stat]) for stat in STATS)]
        row += [
            pct_text(sw["at_least_share"][key]),
            ", ".join(map(str, sw["unscored"][key])) or "-",
        ]
        rows.append(row)
    header = [f"{unit} (cm)"]
    for mode in MODES:
        header += [f"{mode} n", *(f"{mode} {stat}" for stat in STATS)]
    header += ["deixis >= reference", "unscored scenarios"]
    return md_table(header, rows)


def _time_text(entry: Mapping[str, Any], mode: str) -> str:
    value = entry["results"][mode]["selection"]["time_to_select_s"]["median"]
    return "-" if value is None or value != value else f"{value:.2f}"


def _wrong_text(entry: Mapping[str, Any], mode: str) -> str:
    sel = entry["results"][mode]["selection"]
    return f"{sel['wrong_selections']}/{sel['gestures']}"


def scenario_table(result: Mapping[str, Any]) -> str:
    """Per scenario: its parameters, each key's success rate per mode, each mode's wrong
    selections and median time to select, and why it failed."""
    keys = result["sweep"]["keys"]
    unit = UNITS[result["protocol"]][0]
    rows: list[list[object]] = []
    for e in result["scenarios"]:
        row: list[object] = [e["index"], *parameter_cells(e["parameters"])]
        ran = e["results"] is not None
        for key in keys:
            row += [pct_text(success_rate(e, m, key)) for m in MODES]
        row += [_wrong_text(e, m) if ran else "-" for m in MODES]
        row += [_time_text(e, m) if ran else "-" for m in MODES]
        row.append(e["failed"] or "")
        rows.append(row)
    header = ["#", *PARAMETER_COLUMNS]
    for key in keys:
        header += [f"{unit}={key} {m}" for m in MODES]
    header += [f"{m} wrong" for m in MODES]
    header += [f"{m} time to select median (s)" for m in MODES]
    header.append("failed")
    return md_table(header, rows)


def markdown(result: Mapping[str, Any]) -> str:
    """results.md: the success rates over the scenarios, then each scenario."""
    sw = result["sweep"]
    protocol = result["protocol"]
    return "\n\n".join(
        [
            f"# {protocol.capitalize()} protocol over drawn scenarios (simulated cell)",
            f"{sw['scenarios']} scenarios drawn with scenario seed {result['scenario_seed']} "
            "(the accuracy sweep's draws, `lab/evaluate/scenarios.py` documents the ranges), "
            f"{len(sw['failed'])} failed; the full {protocol} protocol in each, "
            f"{result['selections_per_target']} selection(s) per target. A scenario's figure is "
            "its success rate; over the scenarios: median, p10, lowest and p90. deixis holds "
            "when its rate is >= the reference's; a scenario without both rates counts as not.",
            "## Over the scenarios",
            summary_table(result),
            "## Per scenario",
            scenario_table(result),
            f"![success per scenario]({protocol}_sweep.png)",
        ]
    )
