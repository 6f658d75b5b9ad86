"""Writing an evaluation's results: `results.json`, `results.md` and PNG plots in `--out DIR`.

Plots use matplotlib's Agg backend (no display on cell PCs or CI).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

from schemas.jsonview import dumps as json_dumps

matplotlib.use("Agg")


def out_dir(path: str | Path) -> Path:
    """Create `--out DIR` (parents too); a file in the way is a clear error."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise NotADirectoryError(f"--out {p}: exists and is not a directory")
    p.mkdir(parents=True, exist_ok=True)
    return p


def dumps(results: dict[str, Any], indent: int | None = None) -> str:
    """Evaluation results as JSON, spaced for people (the one writer, `schemas.jsonview`)."""
    return json_dumps(results, indent=indent, compact=False)


def write_json(directory: Path, results: dict[str, Any], name: str = "results.json") -> Path:
    path = directory / name
    path.write_text(dumps(results, indent=2) + "\n", encoding="utf-8")
    return path


def write_markdown(directory: Path, text: str, name: str = "results.md") -> Path:
    path = directory / name
    path.write_text(text.rstrip() + "\n", encoding="utf-8")
    return path


def md_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub Markdown table; floats are printed as given (format them before)."""
    lines = [
        "| " + " | ".join(header) + " |",
        "|" + "|".join("---" for _ in header) + "|",
    ]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def pct_text(value: float | None) -> str:
    """A rate as a table cell: "85 %", or "-" when there is none (None or NaN)."""
    return "-" if value is None or value != value else f"{100.0 * value:.0f} %"


def counts_text(counts: dict[str, int]) -> str:
    """`{"wrong_target": 3}` as a table cell: "wrong_target 3", or "-" when empty."""
    return ", ".join(f"{k} {v}" for k, v in counts.items()) or "-"


def _s(value: float | None) -> str:
    return "-" if value is None or value != value else f"{value:.3f}"


def speed_table(results: dict[str, Any], modes: Sequence[str]) -> str:
    """Per mode: how it decides, the time to select (median, p10, p90), the wrong-selection
    rate (wrong answers / gestures) and the decisions by kind (pick and place summaries)."""
    rows = []
    for mode in modes:
        sel = results[mode]["selection"]
        t = sel["time_to_select_s"]
        rows.append(
            [
                mode,
                results.get("decision", {}).get(mode, "-"),
                _s(t["median"]),
                _s(t["p10"]),
                _s(t["p90"]),
                f"{pct_text(sel['wrong_selection_rate'])} "
                f"({sel['wrong_selections']}/{sel['gestures']})",
                counts_text(sel["decisions"]),
            ]
        )
    header = [
        "mode",
        "snap.decision",
        "time to select median (s)",
        "p10 (s)",
        "p90 (s)",
        "wrong selections",
        "decisions",
    ]
    return md_table(header, rows)
