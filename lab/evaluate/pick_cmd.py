"""`deixis evaluate pick`: the reference's pick test (thesis 4.2) in the simulated cell.

Four bolts B1..B4 on the corners of a square of side l around the board centre; for every l a
fresh cell; the operator points at B1, B2, B3, B4, B1, ... `--selections` times per bolt with
the dominant hand; every gesture is a `gesture-pick` goal to deixis's snap and to the reference
mode's. A selection succeeds when the picked object is the bolt aimed at. By default a goal
accepts an ambiguous answer (nearest bolt, flagged), as the reference's nearest-object rule
does; `--wait-ambiguous` keeps deixis's default of waiting instead, so ambiguity fails.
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
    BOLTS,
    MAX_SELECTIONS,
    XY,
    board_centre,
    bolt_square,
    check_count,
    check_hold,
    cm_key,
    max_side_m,
    parse_lengths_cm,
    summarise_pick,
)
from lab.evaluate.toml_literal import override
from settings import Settings

#: A small bolt as the default scene has them (diameter, diameter, height), metres.
BOLT_SIZE_M = (0.018, 0.018, 0.035)
BOLT_COLOR = (165, 165, 170)

#: The bolts per side l (cm key): name -> workplane position.
Layouts = dict[str, dict[str, XY]]


def bolt_overrides(bolts: dict[str, tuple[float, float]]) -> list[str]:
    """The four bolts as the scene's only objects; the simulated detector reports them."""
    objects = [
        {
            "id": name,
            "class_name": "bolt",
            "group": "bolt",
            "position": list(xy),
            "size": list(BOLT_SIZE_M),
            "color": list(BOLT_COLOR),
        }
        for name, xy in bolts.items()
    ]
    return [override("sim.objects", objects), override("sim.detections.enabled", True)]


def pick_plan(settings: Settings, args: argparse.Namespace) -> SelectionPlan[Layouts]:
    """The pick run `args` ask for in `settings` (raises ValueError saying what to fix)."""
    board = settings.sim.board
    upper = max_side_m(board.width_m, board.height_m) * 100.0
    hold = getattr(args, "hold", None)
    sides = parse_lengths_cm(args.sides, "--sides", upper_cm=upper)
    check_count(args.selections, "--selections", 1, MAX_SELECTIONS)
    check_hold(hold)
    if settings.camera.source != "synthetic":
        raise ValueError("the pick protocol runs in the simulated cell (camera.source = synthetic)")
    timing = protocol_timing(settings, hold)
    centre = board_centre(board.width_m, board.height_m)
    layouts = {cm_key(side): bolt_square(side, centre) for side in sides}
    wait = bool(getattr(args, "wait_ambiguous", False))
    specs = tuple(
        RoundSpec(
            key=key,
            label=f"pick l={key} cm",
            strategy="gesture-pick",
            task="pick",
            targets=BOLTS,
            selections=args.selections,
            timing=timing,
            protocol_overrides=tuple(bolt_overrides(bolts)),
            allow_ambiguous=not wait,
        )
        for key, bolts in layouts.items()
    )

    def results(rounds: list[Round]) -> dict[str, Any]:
        return pick_results(rounds, layouts, args.selections, timing, settings, not wait)

    return SelectionPlan("pick", "l", specs, layouts, results)


def run_pick(settings: Settings, args: argparse.Namespace) -> int:
    return run_single(settings, args, pick_plan, _write, _table)


def pick_results(
    rounds: list[Round],
    layouts: dict[str, dict[str, tuple[float, float]]],
    selections: int,
    timing: Timing,
    settings: Settings,
    allow_ambiguous: bool,
) -> dict[str, Any]:
    """The summary (`--json` and results.json): success rate per side l (cm) per mode."""
    outcomes = [o for r in rounds for o in r.outcomes]
    keys = list(layouts)
    summary = summarise_pick(outcomes, keys, MODES)
    return {
        "protocol": "pick",
        **summary,
        "sides_cm": [float(k) for k in keys],
        "selections_per_bolt": selections,
        "bolts_workplane_m": {k: {b: list(xy) for b, xy in v.items()} for k, v in layouts.items()},
        "allow_ambiguous": allow_ambiguous,
        "rounds": {r.key: r.info() for r in rounds},
        "timing_s": timing.as_dict(),
        "seed": settings.sim.seed,
        "camera_fps": settings.camera.fps,
        "stability": {"window": settings.snap.window, "radius_m": settings.snap.radius_m},
        "decision": {mode: decision_of(settings, mode) for mode in MODES},
        "posterior": settings.snap.posterior.model_dump(),
    }


def _table(results: dict[str, Any]) -> str:
    rows = []
    for key in results["bolts_workplane_m"]:
        row: list[object] = [key]
        for mode in MODES:
            s = results[mode]
            row += [
                pct_text(s["success_rate"][key]),
                f"{s['successes'][key]}/{s['selections'][key]}",
                s["ambiguous"][key],
                counts_text(s["failures"][key]),
            ]
        rows.append(row)
    header = ["l (cm)"]
    for mode in MODES:
        header += [f"{mode} success", f"{mode} n", f"{mode} ambiguous", f"{mode} failures"]
    return md_table(header, rows)


def _write(out: Path, results: dict[str, Any], rounds: list[Round], _layouts: Layouts) -> None:
    from lab.evaluate.selection_plots import (
        plot_pick_points,
        plot_success,
        plot_time_to_select,
    )

    full = dict(results)
    full["gestures"] = [o.as_dict() for r in rounds for o in r.outcomes]
    write_json(out, full)
    keys = list(results["bolts_workplane_m"])
    plot_success(
        out / "pick_success.png",
        [float(k) for k in keys],
        {m: [results[m]["success_rate"][k] for k in keys] for m in MODES},
        xlabel="bolt square side l (cm)",
        title=f"Pick: success rate per side l ({results['selections_per_bolt']} per bolt)",
    )
    plot_pick_points(
        out / "pick_points.png",
        results["bolts_workplane_m"],
        [o for r in rounds for o in r.outcomes],
    )
    plot_time_to_select(
        out / "pick_time.png",
        keys,
        [o for r in rounds for o in r.outcomes],
        xlabel="bolt square side l (cm)",
        title="Pick: time to select, from the raise start (box: quartiles, whiskers p10-p90)",
    )
    t = results["timing_s"]
    text = "\n\n".join(
        [
            "# Pick protocol (simulated cell)",
            f"Four bolts on a square of side l around the board centre, "
            f"{results['selections_per_bolt']} selections per bolt, dominant hand, "
            f"`gesture-pick` goals to both modes' strategy servers. Seed {results['seed']}, "
            f"gesture {t['gesture_s']:.2f} s (hold {t['hold_s']:.2f} s), ambiguous answers "
            f"{'accepted' if results['allow_ambiguous'] else 'waited on'}, "
            f"wall time {results['wall_time_s']:.0f} s.",
            _table(results),
            speed_table(results, MODES),
            "![pick success](pick_success.png)",
            "![time to select](pick_time.png)",
            "![gestured points](pick_points.png)",
        ]
    )
    write_markdown(out, text)
