"""The robustness sweep's pure parts: drawing scenarios (deterministic, in range, in view), the
sweep statistics, its report and plot, and the argument checks."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lab.evaluate import scenarios as sc
from lab.evaluate.command import run_evaluate
from lab.evaluate.errors import ProtocolError
from lab.evaluate.scenarios import (
    REPORTING_SEED,
    TUNING_SEEDS,
    Scenario,
    ScenarioError,
    draw_scenario,
    draw_scenarios,
    protocol_config,
    view_problems,
)
from lab.evaluate.sweep import human, markdown, scenario_entry, sweep_stats
from lab.evaluate.sweep_cmd import run_sweep, sweep_options
from lab.evaluate.sweep_plots import plot_sweep
from services.sim.cell import SimulatedCell
from services.sim.scene import REFERENCE_SIZE, intrinsics_for, project, transform, world_to_camera
from settings import load_settings
from settings.sim import SimConfig

# --- drawing ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def drawn() -> list[Scenario]:
    return draw_scenarios(8, REPORTING_SEED)


def test_drawing_is_deterministic_per_seed_and_prefix_stable(drawn: list[Scenario]) -> None:
    assert draw_scenarios(8, REPORTING_SEED) == drawn
    assert draw_scenarios(3, REPORTING_SEED) == drawn[:3]  # scenario i does not depend on N
    other = draw_scenarios(3, TUNING_SEEDS[0])
    assert all(a.parameters() != b.parameters() for a, b in zip(other, drawn, strict=False))
    assert [s.index for s in drawn] == list(range(8))


def test_the_reporting_seed_is_not_a_tuning_seed() -> None:
    assert REPORTING_SEED not in TUNING_SEEDS and len(set(TUNING_SEEDS)) == len(TUNING_SEEDS)


def test_drawn_values_lie_in_the_documented_ranges(drawn: list[Scenario]) -> None:
    many = drawn + draw_scenarios(12, TUNING_SEEDS[1])
    centre = SimConfig().board.width_m / 2

    def within(v: float, lo_hi: tuple[float, float]) -> bool:
        return lo_hi[0] <= v <= lo_hi[1]

    for s in many:
        assert within(s.height_m, sc.HEIGHT_M)
        assert within(s.elbow_bend_deg, sc.ELBOW_BEND_DEG)
        assert within(s.lean_deg, sc.LEAN_DEG)
        assert abs(s.standing_position[0] - centre) <= sc.STANCE_X_OFFSET_M
        assert within(s.standing_position[1], sc.STANCE_Y_M)
        assert within(s.facing_deg, sc.FACING_DEG)
        assert abs(s.camera_position[0] - centre) <= sc.CAMERA_X_OFFSET_M
        assert within(s.camera_position[1], sc.CAMERA_Y_M)
        assert within(s.camera_position[2], sc.CAMERA_Z_M)
        assert within(s.camera_look_at[0], sc.LOOK_AT_X_M)
        assert within(s.camera_look_at[1], sc.LOOK_AT_Y_M)
        assert within(s.camera_look_at[2], sc.LOOK_AT_Z_M)
        assert within(s.eye_weight, sc.EYE_WEIGHT)
        assert 1 <= s.tries <= sc.MAX_TRIES
    # The ranges are used, not one corner of them: both hands, both eye sides, spread heights.
    assert {s.handedness for s in many} == {"left", "right"}
    assert any(s.dominant_eye != s.handedness for s in many)
    assert np.ptp([s.height_m for s in many]) > 0.2
    assert np.ptp([s.elbow_bend_deg for s in many]) > 15
    assert np.ptp([s.eye_weight for s in many]) > 0.2


def test_the_default_cell_passes_the_view_check() -> None:
    assert view_problems(protocol_config(SimConfig())) == []


def test_a_camera_that_misses_the_board_is_named() -> None:
    cfg = protocol_config(SimConfig())
    away = cfg.camera.model_copy(update={"look_at": (3.0, 0.6, 0.28)})
    problems = view_problems(cfg.model_copy(update={"camera": away}))
    assert any("board corner" in p and "out of the image" in p for p in problems)


def test_every_drawn_camera_sees_the_board_corners_and_the_operator(
    drawn: list[Scenario],
) -> None:
    """Checked with the simulated cell itself: the corner markers project inside the image,
    and the rendered frames' truth says both shoulders and the pointing arm are visible (in
    the image and unoccluded) in the middle of every hold of the protocol. (320x240 frames:
    building a cell's renderer is most of the cost.)"""
    for s in drawn[:3]:
        cfg = s.apply(protocol_config(SimConfig()))
        intr = intrinsics_for(cfg, *REFERENCE_SIZE)
        half = cfg.board.marker_size_m / 2
        w, h = cfg.board.width_m, cfg.board.height_m
        corners = np.array([[x, y, 0.0] for x in (-half, w + half) for y in (-half, h + half)])
        uv = project(intr, transform(world_to_camera(cfg), corners))
        assert np.all((uv >= 0) & (uv < REFERENCE_SIZE)), (s.index, uv)
        cell = SimulatedCell(cfg, 320, 240)
        op = cfg.operator
        for step in cell.operator.steps:
            t = step.start + op.pause_s + op.raise_s + op.settle_s + step.hold_s / 2
            truth = cell.render(round(t * cell.fps)).truth
            assert truth.phase == "holding" and truth.hand == step.hand
            for joint in ("left_shoulder", "right_shoulder", "elbow", "wrist"):
                name = joint if "_" in joint else f"{step.hand}_{joint}"
                assert truth.visible[name], (s.index, step.target, name)


def test_overrides_load_as_the_scenario(drawn: list[Scenario]) -> None:
    s = drawn[1]
    loaded = load_settings(None, s.overrides(), environ={}).sim
    assert loaded.seed == s.sim_seed
    assert loaded.camera.position == s.camera_position
    assert loaded.camera.look_at == s.camera_look_at
    op = loaded.operator
    assert (op.height_m, op.elbow_bend_deg, op.lean_deg, op.facing_deg, op.eye_weight) == (
        s.height_m,
        s.elbow_bend_deg,
        s.lean_deg,
        s.facing_deg,
        s.eye_weight,
    )
    assert op.standing_position == s.standing_position
    assert (op.handedness, op.resolved_dominant_eye()) == (s.handedness, s.dominant_eye)
    applied = s.apply(SimConfig())
    assert (applied.operator, applied.camera, applied.seed) == (
        loaded.operator,
        loaded.camera,
        loaded.seed,
    )


def test_a_board_no_camera_can_see_is_an_error_not_a_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sc, "MAX_TRIES", 3)
    huge = SimConfig().model_copy(
        update={"board": SimConfig().board.model_copy(update={"width_m": 4.0})}
    )
    with pytest.raises(ScenarioError, match="no draw in 3"):
        draw_scenario(REPORTING_SEED, 0, huge)


# --- the sweep statistics -----------------------------------------------------------------------


def _hand(mean: float | None, samples: int = 10) -> dict[str, Any]:
    return {"samples": samples if mean is not None else 0, "mean_error_m": mean}


def _summary(ref: dict[str, Any], own: dict[str, Any]) -> dict[str, Any]:
    return {
        "reference": ref,
        "deixis": own,
        "hands": {"dominant": "right", "non_dominant": "left"},
        "complete": True,
        "short": [],
        "services_clean": True,
        "wall_time_s": 12.0,
    }


def _entries(drawn: list[Scenario]) -> list[dict[str, Any]]:
    return [
        # 0: deixis wins both hands.
        scenario_entry(
            drawn[0],
            _summary(
                {"dominant": _hand(0.03), "non_dominant": _hand(0.06)},
                {"dominant": _hand(0.02), "non_dominant": _hand(0.05)},
            ),
        ),
        # 1: deixis loses the dominant hand; it has no sample of the other hand.
        scenario_entry(
            drawn[1],
            _summary(
                {"dominant": _hand(0.02), "non_dominant": _hand(0.07)},
                {"dominant": _hand(0.04), "non_dominant": _hand(None)},
            ),
        ),
        # 2: the services crashed.
        scenario_entry(drawn[2], None, "pose exited early"),
        # 3: deixis wins both hands again.
        scenario_entry(
            drawn[3],
            _summary(
                {"dominant": _hand(0.05), "non_dominant": _hand(0.08)},
                {"dominant": _hand(0.01), "non_dominant": _hand(0.03)},
            ),
        ),
    ]


def test_beats_share_counts_a_missing_hand_and_a_failure_as_not_beaten(
    drawn: list[Scenario],
) -> None:
    sw = sweep_stats(_entries(drawn), ["dominant", "non_dominant"])
    assert sw["scenarios"] == 4 and sw["failed"] == [2]
    assert sw["beats_share"] == {"dominant": 0.5, "non_dominant": 0.5}
    assert sw["not_beaten"] == {"dominant": [1, 2], "non_dominant": [1, 2]}
    assert sw["unscored"] == {"dominant": [2], "non_dominant": [1, 2]}


def test_median_p90_and_worst_are_over_the_scenarios_that_have_the_figure(
    drawn: list[Scenario],
) -> None:
    sw = sweep_stats(_entries(drawn), ["dominant", "non_dominant"])
    dom = [0.02, 0.04, 0.01]  # deixis, dominant: scenarios 0, 1, 3
    assert sw["deixis_median_mean_error_m"]["dominant"] == pytest.approx(0.02)
    assert sw["deixis_p90_mean_error_m"]["dominant"] == pytest.approx(np.percentile(dom, 90))
    assert sw["worst"]["deixis"]["dominant"] == {"index": 1, "mean_error_m": 0.04}
    assert sw["deixis_median_mean_error_m"]["non_dominant"] == pytest.approx(0.04)  # 0, 3
    assert sw["distribution"]["deixis"]["non_dominant"]["scenarios"] == 2
    assert sw["reference_median_mean_error_m"] == {
        "dominant": pytest.approx(0.03),
        "non_dominant": pytest.approx(0.07),
    }
    assert sw["worst"]["reference"]["non_dominant"] == {"index": 3, "mean_error_m": 0.08}


def test_only_the_evaluated_hands_appear_and_no_scenario_has_no_statistics(
    drawn: list[Scenario],
) -> None:
    sw = sweep_stats([scenario_entry(drawn[0], None, "crash")], ["dominant"])
    assert sw["beats_share"] == {"dominant": 0.0}
    assert sw["deixis_median_mean_error_m"] == {"dominant": None}
    assert sw["worst"]["reference"]["dominant"] == {"index": None, "mean_error_m": None}


def test_report_and_plot_show_every_scenario(drawn: list[Scenario], tmp_path: Path) -> None:
    entries = _entries(drawn)
    result = {
        "scenarios": entries,
        "sweep": sweep_stats(entries, ["dominant", "non_dominant"]),
        "scenario_seed": REPORTING_SEED,
        "samples_per_target": 10,
    }
    md = markdown(result)
    assert "## Over the scenarios" in md and "| dominant | 3 | 3.00 |" in md
    assert "pose exited early" in md and md.count("\n| ") >= 2 + 4 + 1
    png = plot_sweep(tmp_path / "sweep.png", result)
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


# --- arguments ----------------------------------------------------------------------------------


def _args(**kw: Any) -> argparse.Namespace:
    base: dict[str, Any] = {
        "evaluate": "accuracy",
        "scenarios": 2,
        "scenario_seed": None,
        "source": "sim",
        "samples": 5,
        "targets": "T5",
        "hands": "dominant,non_dominant",
        "dominant": None,
        "timeout": 60.0,
        "hold": None,
        "json": True,
        "out": None,
        "fit_correction": None,
        "cell": None,
        "overrides": [],
        "log_level": None,
    }
    return argparse.Namespace(**{**base, **kw})


def test_sweep_options_default_to_the_reporting_seed() -> None:
    opts = sweep_options(_args(scenarios=3))
    assert (opts.scenarios, opts.seed) == (3, REPORTING_SEED)
    assert sweep_options(_args(scenario_seed=TUNING_SEEDS[0])).seed == TUNING_SEEDS[0]


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"scenarios": 0}, "at least 1 scenario"),
        ({"scenario_seed": -1}, "seed >= 0"),
        ({"source": "live"}, "--source sim only"),
        ({"dominant": "left"}, "drop --dominant"),
        ({"fit_correction": "c.json"}, "single run"),
    ],
    ids=["zero", "negative-seed", "live", "dominant", "fit-correction"],
)
def test_bad_sweep_arguments_say_what_to_fix(kw: dict[str, Any], message: str) -> None:
    with pytest.raises(ProtocolError, match=message):
        sweep_options(_args(**kw))


def test_live_is_refused_with_exit_2_before_anything_starts(
    capsys: pytest.CaptureFixture[str],
) -> None:
    settings = load_settings(None, [], environ={})
    assert run_evaluate(settings, _args(source="live")) == 2
    out = capsys.readouterr()
    assert out.out == "" and "--source sim only" in out.err


def test_a_scenario_seed_without_scenarios_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    settings = load_settings(None, [], environ={})
    assert run_evaluate(settings, _args(scenarios=None, scenario_seed=5)) == 2
    assert "give --scenarios N" in capsys.readouterr().err
    assert run_sweep(settings, _args(scenarios=0)) == 2
    assert "--scenarios 0" in capsys.readouterr().err


def test_ray_models_are_summarised_over_the_scenarios_that_measured_them(
    drawn: list[Scenario],
) -> None:
    def with_rays(entry: dict[str, Any], sw: float, ew: float) -> dict[str, Any]:
        entry["rays"] = {
            "dominant": {
                "shoulder_wrist": {"samples": 5, "mean_error_m": sw},
                "elbow_wrist": {"samples": 5, "mean_error_m": ew},
            }
        }
        return entry

    entries = _entries(drawn)
    with_rays(entries[0], 0.025, 0.035)  # reference 3 cm: shoulder_wrist wins, elbow loses
    with_rays(entries[3], 0.02, 0.04)  # reference 5 cm: both win
    rays = sweep_stats(entries, ["dominant", "non_dominant"])["rays"]
    sw, ew = rays["shoulder_wrist"]["dominant"], rays["elbow_wrist"]["dominant"]
    assert sw["scenarios"] == 2 and sw["median_mean_error_m"] == pytest.approx(0.0225)
    assert sw["beats_reference_share"] == 1.0
    assert ew["median_mean_error_m"] == pytest.approx(0.0375)
    assert ew["beats_reference_share"] == 0.5
    assert rays["blend"]["dominant"]["scenarios"] == 0
    assert rays["shoulder_wrist"]["non_dominant"]["median_mean_error_m"] is None
    text = markdown(
        {
            "scenarios": entries,
            "sweep": sweep_stats(entries, ["dominant", "non_dominant"]),
            "scenario_seed": 101,
            "samples_per_target": 5,
        }
    )
    assert "## Ray models" in text and "elbow_wrist" in text


def _online(after: float | None, raw_after: float, before: float = 0.05) -> dict[str, Any]:
    """An `online_correction` summary as `accuracy.online_summary` makes it, one hand."""
    return {
        "split": 20,
        "dominant": {
            "side": "right",
            "confirmations": 30,
            "mean_error_before_m": before,
            "mean_error_after_m": after,
            "uncorrected_error_before_m": before,
            "uncorrected_error_after_m": raw_after,
            "gestures_before": 20,
            "gestures_after": 10 if after is not None else 0,
            "sequence": [{"index": 0, "mean_error_m": before}],
        },
    }


def test_online_correction_is_summarised_over_the_scenarios_that_ran_it(
    drawn: list[Scenario],
) -> None:
    """Each scenario keeps its figures (not the per-gesture sequence); the sweep gives their
    distribution per hand, over the scenarios that have the figure; no runs, no key."""
    plain = sweep_stats(_entries(drawn), ["dominant", "non_dominant"])
    assert "online_correction" not in plain
    both = {"dominant": _hand(0.03), "non_dominant": _hand(0.06)}
    entries = [
        scenario_entry(
            drawn[0], {**_summary(both, both), "online_correction": _online(0.02, 0.04)}
        ),
        scenario_entry(
            drawn[1], {**_summary(both, both), "online_correction": _online(0.01, 0.06)}
        ),
        scenario_entry(
            drawn[2], {**_summary(both, both), "online_correction": _online(None, 0.05)}
        ),
        scenario_entry(drawn[3], None, "pose exited early"),
    ]
    assert "sequence" not in entries[0]["online_correction"]["dominant"]
    assert entries[0]["online_correction"]["dominant"]["mean_error_after_m"] == 0.02
    assert entries[3]["online_correction"] is None
    sw = sweep_stats(entries, ["dominant", "non_dominant"])
    online = sw["online_correction"]
    assert online["split"] == 20 and online["scenarios"] == 3
    after = online["dominant"]["mean_error_after_m"]
    assert after["scenarios"] == 2 and after["median"] == pytest.approx(0.015)
    assert after["worst"] == pytest.approx(0.02)
    raw = online["dominant"]["uncorrected_error_after_m"]
    assert raw["scenarios"] == 3 and raw["median"] == pytest.approx(0.05)
    assert online["non_dominant"]["mean_error_after_m"]["scenarios"] == 0
    text = human({"sweep": sw, "scenario_seed": 2026})
    assert "dominant, online correction after 20 confirmations (2 scenarios): median 1.50" in text
    assert "non_dominant, online" not in text
    md = markdown(
        {"scenarios": entries, "sweep": sw, "scenario_seed": 2026, "samples_per_target": 20}
    )
    assert "## Online correction (before and after the 20th confirmation)" in md
    assert "| dominant | mean_error_after_m | 2 | 1.50 |" in md
    assert "## Online correction" not in markdown(
        {
            "scenarios": _entries(drawn),
            "sweep": plain,
            "scenario_seed": 2026,
            "samples_per_target": 5,
        }
    )
