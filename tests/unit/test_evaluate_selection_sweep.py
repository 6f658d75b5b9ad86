"""The pick and place sweeps' pure parts: the spread of a figure over scenarios, the sweep's
statistics, its report and plot, how a scenario's `--set`s combine with a round's, and the
argument checks (each refused with exit 2 before any cell starts)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lab.evaluate.command import run_evaluate
from lab.evaluate.pick_cmd import pick_plan
from lab.evaluate.place_cmd import place_plan
from lab.evaluate.scenarios import REPORTING_SEED, Scenario, draw_scenarios
from lab.evaluate.selection import round_overrides
from lab.evaluate.selection_plots import plot_success
from lab.evaluate.selection_sweep import (
    markdown,
    scenario_entry,
    success_rate,
    summary_table,
    sweep_stats,
)
from lab.evaluate.stats import spread
from settings import load_settings

KEYS = ["10", "4"]


@pytest.fixture(scope="module")
def drawn() -> list[Scenario]:
    return draw_scenarios(4, REPORTING_SEED)


# --- statistics ---------------------------------------------------------------------------------


def test_spread_is_median_p10_p90_and_the_extremes_with_their_scenario() -> None:
    values = [(0, 0.5), (1, 1.0), (2, 0.25), (3, 1.0), (4, 0.75)]
    s = spread(values)
    v = [x for _, x in values]
    assert s["scenarios"] == 5 and s["median"] == pytest.approx(0.75)
    assert s["p10"] == pytest.approx(np.percentile(v, 10))
    assert s["p90"] == pytest.approx(np.percentile(v, 90))
    assert (s["min"], s["min_index"]) == (0.25, 2)
    assert (s["max"], s["max_index"]) == (1.0, 1)  # the first on a tie
    empty = spread([])
    assert empty["scenarios"] == 0 and empty["median"] is None and empty["min_index"] is None


def _mode(rates: dict[str, float]) -> dict[str, Any]:
    """A mode's part of a single run's summary, as `summarise_pick` shapes it."""
    return {
        "success_rate": rates,
        "selections": dict.fromkeys(rates, 4),
        "selection": {
            "time_to_select_s": {"median": 1.9, "p10": 1.5, "p90": 2.4, "n": 8},
            "gestures": 8,
            "wrong_selections": 1,
            "wrong_selection_rate": 0.125,
            "decisions": {"window": 8},
        },
    }


def _results(deixis: dict[str, float], reference: dict[str, float]) -> dict[str, Any]:
    return {"protocol": "pick", "deixis": _mode(deixis), "reference": _mode(reference)}


def _entries(drawn: list[Scenario]) -> list[dict[str, Any]]:
    return [
        # 0: a tie at 10 cm (deixis holds), deixis ahead at 4 cm.
        scenario_entry(drawn[0], _results({"10": 1.0, "4": 0.75}, {"10": 1.0, "4": 0.5})),
        # 1: deixis behind at 4 cm; at 10 cm it has no rate (no selection).
        scenario_entry(drawn[1], _results({"10": math.nan, "4": 0.25}, {"10": 1.0, "4": 0.5})),
        # 2: the services crashed.
        scenario_entry(drawn[2], None, "services exited early: pose"),
        # 3: deixis ahead on both.
        scenario_entry(drawn[3], _results({"10": 1.0, "4": 0.5}, {"10": 0.75, "4": 0.0})),
    ]


def test_deixis_holds_on_a_tie_and_a_failure_or_missing_rate_counts_as_not(
    drawn: list[Scenario],
) -> None:
    sw = sweep_stats(_entries(drawn), KEYS)
    assert sw["scenarios"] == 4 and sw["failed"] == [2] and sw["keys"] == KEYS
    assert sw["at_least_share"] == {"10": 0.5, "4": 0.5}
    assert sw["below"] == {"10": [1, 2], "4": [1, 2]}
    assert sw["unscored"] == {"10": [1, 2], "4": [2]}


def test_the_success_rates_spread_over_the_scenarios_that_have_one(
    drawn: list[Scenario],
) -> None:
    sw = sweep_stats(_entries(drawn), KEYS)
    own4 = [0.75, 0.25, 0.5]  # deixis, 4 cm: scenarios 0, 1, 3
    d = sw["distribution"]["deixis"]["4"]
    assert d["scenarios"] == 3 and d["median"] == pytest.approx(0.5)
    assert d["p10"] == pytest.approx(np.percentile(own4, 10))
    assert d["p90"] == pytest.approx(np.percentile(own4, 90))
    assert (d["min"], d["min_index"]) == (0.25, 1)
    assert sw["deixis_median_success_rate"] == {"10": 1.0, "4": 0.5}
    assert sw["deixis_min_success_rate"]["4"] == 0.25
    assert sw["distribution"]["deixis"]["10"]["scenarios"] == 2  # NaN is no figure
    assert sw["reference_median_success_rate"] == {"10": 1.0, "4": 0.5}
    assert sw["reference_p10_success_rate"]["4"] == pytest.approx(np.percentile([0.5, 0.5, 0], 10))
    assert success_rate(_entries(drawn)[2], "deixis", "4") is None


def test_every_scenario_failing_leaves_no_statistics_but_a_zero_share(
    drawn: list[Scenario],
) -> None:
    sw = sweep_stats([scenario_entry(drawn[0], None, "crash")], ["10"])
    assert sw["at_least_share"] == {"10": 0.0} and sw["unscored"] == {"10": [0]}
    assert sw["deixis_median_success_rate"] == {"10": None}


def test_report_and_plot_show_every_scenario(drawn: list[Scenario], tmp_path: Path) -> None:
    entries = _entries(drawn)
    result = {
        "protocol": "pick",
        "scenario_seed": REPORTING_SEED,
        "selections_per_target": 1,
        "scenarios": entries,
        "sweep": sweep_stats(entries, KEYS),
    }
    md = markdown(result)
    assert "## Over the scenarios" in md and "## Per scenario" in md
    assert "| 4 | 3 | 50 % | 30 % | 25 % | 70 % |" in md  # deixis n, median, p10, min, p90
    assert "services exited early: pose" in md and "1/8" in md and "1.90" in md
    assert md.count("\n| ") >= 2 + 2 + 4  # both tables' rows
    assert summary_table(result) in md
    json.dumps(result)  # the JSON contract: plain data
    sw = result["sweep"]
    ran = [e for e in entries if e["results"] is not None]
    png = plot_success(
        tmp_path / "pick_sweep.png",
        [10.0, 4.0],
        {m: [sw[f"{m}_median_success_rate"][k] for k in KEYS] for m in ("deixis", "reference")},
        scenarios={
            m: [[success_rate(e, m, k) for k in KEYS] for e in ran] for m in ("deixis", "reference")
        },
        xlabel="l",
        title="t",
    )
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


# --- a scenario in a round ------------------------------------------------------------------------


def _args(protocol: str = "pick", **kw: Any) -> argparse.Namespace:
    base: dict[str, Any] = {
        "evaluate": protocol,
        "scenarios": 2,
        "scenario_seed": None,
        "sides": "10",
        "sizes": "20",
        "places": 1,
        "selections": 1,
        "decision": None,
        "wait_ambiguous": False,
        "hold": None,
        "json": True,
        "out": None,
        "cell": None,
        "overrides": [],
        "log_level": None,
    }
    return argparse.Namespace(**{**base, **kw})


@pytest.mark.parametrize("protocol", ["pick", "place"])
def test_a_scenarios_sets_combine_with_the_rounds_own(drawn: list[Scenario], protocol: str) -> None:
    sc = drawn[0]
    user = ["snap.window=12"]
    mine = [*user, *sc.overrides()]
    settings = load_settings(None, mine, environ={})
    build = pick_plan if protocol == "pick" else place_plan
    spec = build(settings, _args(protocol)).specs[0]
    ours = {o.partition("=")[0] for o in round_overrides(spec)}
    assert not ours & {o.partition("=")[0] for o in sc.overrides()}  # neither undoes the other
    s = load_settings(None, [*mine, *round_overrides(spec)], environ={})
    op = s.sim.operator
    assert (op.handedness, op.height_m, op.standing_position) == (
        sc.handedness,
        sc.height_m,
        sc.standing_position,
    )
    assert s.sim.camera.position == sc.camera_position and s.sim.seed == sc.sim_seed
    assert s.snap.window == 12  # the user's
    assert op.hold_s == spec.timing.hold_s  # the round's
    if protocol == "pick":
        assert [o.id for o in s.sim.objects] == ["B1", "B2", "B3", "B4"]
    else:
        assert [a.id for a in s.snap.areas] == ["A1"]


# --- arguments ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("protocol", "kw", "overrides", "message"),
    [
        ("pick", {"scenarios": 0}, [], "--scenarios 0: draw at least 1 scenario"),
        ("place", {"scenarios": -3}, [], "--scenarios -3: draw at least 1 scenario"),
        ("pick", {"scenario_seed": -1}, [], "--scenario-seed -1: give a seed >= 0"),
        ("pick", {"scenarios": None, "scenario_seed": 5}, [], "give --scenarios N too"),
        ("place", {"scenarios": None, "scenario_seed": 5}, [], "give --scenarios N too"),
        (
            "pick",
            {},
            ["camera.source=playback"],
            "run it in the simulated cell (camera.source = synthetic), or drop --scenarios",
        ),
        ("pick", {"sides": "0"}, [], "--sides"),
        ("place", {"places": 9}, [], "--places"),
        ("place", {"hold": 40.0}, [], "--hold"),
        ("pick", {"out": "FILE"}, [], "is not a directory"),
    ],
    ids=[
        "zero",
        "negative",
        "negative-seed",
        "pick-seed-alone",
        "place-seed-alone",
        "not-sim",
        "bad-side",
        "bad-places",
        "bad-hold",
        "out-is-a-file",
    ],
)
def test_bad_sweep_arguments_exit_2_saying_what_to_fix(
    protocol: str,
    kw: dict[str, Any],
    overrides: list[str],
    message: str,
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
) -> None:
    if kw.get("out") == "FILE":
        (tmp_path / "f").write_text("x")
        kw = {**kw, "out": str(tmp_path / "f")}
    settings = load_settings(None, overrides, environ={})
    args = _args(protocol, overrides=overrides, **kw)
    assert run_evaluate(settings, args) == 2
    out = capsys.readouterr()
    assert out.out == "" and message in out.err
    assert out.err.startswith(f"deixis evaluate {protocol}: ")
    assert "scenario 1/" not in out.err  # refused before any scenario ran
