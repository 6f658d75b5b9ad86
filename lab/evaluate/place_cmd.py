"""`deixis evaluate place`: the reference's place test (thesis 4.2) in the simulated cell.

For every area size s a fresh cell whose `snap.areas` are `--places` squares of side s spread
over the board (A1..Ak); the operator aims at each area's centre `--selections` times with the
dominant hand (the centres are the simulation's named `places`, not drawn); every gesture is a
`gesture-place` goal to deixis's snap and to the reference mode's. A selection succeeds when the
aimed area is selected and the gestured point (the stable mean) lies inside it; the offset of
that point from the area centre is reported in area units (distance / s).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from lab.evaluate.cell import MODES, decision_of
from lab.evaluate.report import (
    counts_text,
    md_table,
    pct_text,
    speed_table,
    write_json,
    write_markdown,
)
from lab.evaluate.selection import (
    Round,
    RoundSpec,
    SelectionPlan,
    Timing,
    protocol_timing,
    run_single,
)
from lab.evaluate.selection_scoring import (
    MAX_PLACES,
    MAX_SELECTIONS,
    SquareArea,
    check_count,
    check_hold,
    cm_key,
    parse_lengths_cm,
    place_areas,
    summarise_place,
)
from lab.evaluate.toml_literal import override
from settings import Settings

#: The areas per size s (cm key).
Layouts = dict[str, list[SquareArea]]


def area_overrides(areas: list[SquareArea]) -> list[str]:
    """The areas as snap's only areas (no location words then: the vocabulary names none) and
    their centres as the simulation's aim points."""
    return [
        override(
            "snap.areas",
            [{"id": a.id, "center": list(a.centre), "size": [a.side_m, a.side_m]} for a in areas],
        ),
        override("snap.vocabulary", []),
        override("sim.places", {a.id: list(a.centre) for a in areas}),
    ]


def place_plan(settings: Settings, args: argparse.Namespace) -> SelectionPlan[Layouts]:
    """The place run `args` ask for in `settings` (raises ValueError saying what to fix)."""
    board = settings.sim.board
    hold = getattr(args, "hold", None)
    check_count(args.places, "--places", 1, MAX_PLACES)
    check_count(args.selections, "--selections", 1, MAX_SELECTIONS)
    upper = min(board.width_m, board.height_m) * 100.0
    sizes = parse_lengths_cm(args.sizes, "--sizes", upper_cm=upper)
    layouts = {cm_key(s): place_areas(s, args.places, board.width_m, board.height_m) for s in sizes}
    check_hold(hold)
    if settings.camera.source != "synthetic":
        raise ValueError(
            "the place protocol runs in the simulated cell (camera.source = synthetic)"
        )
    timing = protocol_timing(settings, hold)
    specs = tuple(
        RoundSpec(
            key=key,
            label=f"place s={key} cm",
            strategy="gesture-place",
            task="place",
            targets=tuple(a.id for a in areas),
            selections=args.selections,
            timing=timing,
            protocol_overrides=tuple(area_overrides(areas)),
        )
        for key, areas in layouts.items()
    )

    def results(rounds: list[Round]) -> dict[str, Any]:
        return place_results(rounds, layouts, args.selections, timing, settings)

    return SelectionPlan("place", "s", specs, layouts, results)


def run_place(settings: Settings, args: argparse.Namespace) -> int:
    return run_single(settings, args, place_plan, _write, _table)


def place_results(
    rounds: list[Round],
    layouts: dict[str, list[SquareArea]],
    selections: int,
    timing: Timing,
    settings: Settings,
) -> dict[str, Any]:
    """The summary (`--json` and results.json): success rate and offsets per area size (cm)."""
    outcomes = [o for r in rounds for o in r.outcomes]
    summary = summarise_place(outcomes, layouts, MODES)
    return {
        "protocol": "place",
        **summary,
        "sizes_cm": [float(k) for k in layouts],
        "places": len(next(iter(layouts.values()))),
        "selections_per_area": selections,
        "offset_unit": "distance from the area centre / area side",
        "areas_workplane_m": {
            k: {a.id: {"center": list(a.centre), "side": a.side_m} for a in v}
            for k, v in layouts.items()
        },
        "rounds": {r.key: r.info() for r in rounds},
        "timing_s": timing.as_dict(),
        "seed": settings.sim.seed,
        "camera_fps": settings.camera.fps,
        "stability": {"window": settings.snap.window, "radius_m": settings.snap.radius_m},
        "decision": {mode: decision_of(settings, mode) for mode in MODES},
        "posterior": settings.snap.posterior.model_dump(),
    }


def _units(value: float | None) -> str:
    return "-" if value is None or value != value else f"{value:.3f}"


def _table(results: dict[str, Any]) -> str:
    rows = []
    for key in results["areas_workplane_m"]:
        row: list[object] = [key]
        for mode in MODES:
            s = results[mode]
            row += [
                pct_text(s["success_rate"][key]),
                f"{s['successes'][key]}/{s['selections'][key]}",
                _units(s["offset_mean"][key]),
                _units(s["offset_median"][key]),
                counts_text(s["failures"][key]),
            ]
        rows.append(row)
    header = ["s (cm)"]
    for mode in MODES:
        header += [
            f"{mode} success",
            f"{mode} n",
            f"{mode} offset mean",
            f"{mode} offset median",
            f"{mode} failures",
        ]
    return md_table(header, rows)


def _write(out: Path, results: dict[str, Any], rounds: list[Round], layouts: Layouts) -> None:
    from lab.evaluate.selection_plots import (
        plot_place_offsets,
        plot_success,
        plot_time_to_select,
    )

    outcomes = [o for r in rounds for o in r.outcomes]
    full = dict(results)
    full["gestures"] = [o.as_dict() for o in outcomes]
    write_json(out, full)
    keys = list(layouts)
    plot_success(
        out / "place_success.png",
        [float(k) for k in keys],
        {m: [results[m]["success_rate"][k] for k in keys] for m in MODES},
        xlabel="area side s (cm)",
        title=f"Place: success rate per area size ({results['selections_per_area']} per area)",
    )
    plot_place_offsets(out / "place_offsets.png", layouts, outcomes)
    plot_time_to_select(
        out / "place_time.png",
        keys,
        outcomes,
        xlabel="area side s (cm)",
        title="Place: time to select, from the raise start (box: quartiles, whiskers p10-p90)",
    )
    t = results["timing_s"]
    text = "\n\n".join(
        [
            "# Place protocol (simulated cell)",
            f"Square areas of side s at {results['places']} places on the board, "
            f"{results['selections_per_area']} selections per area aimed at its centre, dominant "
            f"hand, `gesture-place` goals to both modes' strategy servers. Success: the aimed "
            f"area selected and the gestured point inside it. Offsets in area units (distance "
            f"from the centre / s). Seed {results['seed']}, gesture {t['gesture_s']:.2f} s "
            f"(hold {t['hold_s']:.2f} s), wall time {results['wall_time_s']:.0f} s.",
            _table(results),
            speed_table(results, MODES),
            "![place success](place_success.png)",
            "![time to select](place_time.png)",
            "![gestured points in area units](place_offsets.png)",
        ]
    )
    write_markdown(out, text)
