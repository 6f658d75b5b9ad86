"""The settings contract: moved keys still load with a warning, plug-in tables are validated by
the plug-in's own class, and registries list each plug-in once."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import ClassVar

import pytest
from pydantic import Field

from services.pose.backends import BACKENDS, check_pose_settings
from services.pose.backends.movenet import MoveNetBackend, MoveNetSettings
from services.snap.registry import STRATEGIES, check_snap_settings
from settings import SettingsDeprecation, SettingsError, load_settings
from settings.base import Section
from settings.plugins import registry
from settings.snap import SnapSettings


def _cell(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cell.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_an_old_spelling_loads_with_a_warning_naming_the_new_one(tmp_path: Path) -> None:
    cell = _cell(tmp_path, "[workspace.aruco]\nsamples = 7\n[workspace.web]\nport = 0\n")
    with pytest.warns(SettingsDeprecation) as record:
        settings = load_settings(cell, environ={})
    said = [str(w.message) for w in record]
    assert any("`workspace.aruco` is now `calibrate.aruco`" in m for m in said), said
    assert any("`workspace.web` is now `calibrate.web`" in m for m in said), said
    assert settings.calibrate.aruco.samples == 7
    assert settings.calibrate.web.port == 0


def test_old_spellings_in_overrides_and_environment_too(tmp_path: Path) -> None:
    cell = _cell(tmp_path, "")
    with pytest.warns(SettingsDeprecation):
        settings = load_settings(
            cell,
            ["workspace.aruco.timeout_s=5"],
            environ={"DEIXIS_WORKSPACE__WEB__HOST": "0.0.0.0"},
        )
    assert settings.calibrate.aruco.timeout_s == 5
    assert settings.calibrate.web.host == "0.0.0.0"


def test_the_new_spelling_wins_where_both_say(tmp_path: Path) -> None:
    cell = _cell(
        tmp_path,
        "[workspace.aruco]\nsamples = 7\noutlier_k = 2.0\n[calibrate.aruco]\nsamples = 9\n",
    )
    with pytest.warns(SettingsDeprecation):
        settings = load_settings(cell, environ={})
    assert settings.calibrate.aruco.samples == 9
    assert settings.calibrate.aruco.outlier_k == 2.0


def test_the_new_spelling_loads_silently(tmp_path: Path) -> None:
    cell = _cell(tmp_path, "[calibrate.aruco]\nsamples = 3\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_settings(cell, environ={}).calibrate.aruco.samples == 3


def test_a_backend_table_is_validated_by_the_backend_class(tmp_path: Path) -> None:
    good = load_settings(_cell(tmp_path, "[pose.movenet]\ninput_long_side = 320\n"), environ={})
    check_pose_settings(good)
    assert good.pose.plugin_settings(MoveNetBackend, MoveNetSettings).input_long_side == 320
    bad = load_settings(_cell(tmp_path, "[pose.movenet]\ninput_long_side = 300\n"), environ={})
    with pytest.raises(SettingsError, match=r"pose\.movenet\.input_long_side: .*multiple of 32"):
        check_pose_settings(bad)
    typo = load_settings(_cell(tmp_path, "[pose.movenet]\ninput_long_sid = 256\n"), environ={})
    with pytest.raises(SettingsError, match=r"pose\.movenet\.input_long_sid: unknown setting"):
        check_pose_settings(typo)


def test_an_unknown_backend_table_or_value_is_refused(tmp_path: Path) -> None:
    table = load_settings(_cell(tmp_path, "[pose.movnet]\ninput_long_side = 256\n"), environ={})
    with pytest.raises(SettingsError, match=r"pose\.movnet: unknown table"):
        check_pose_settings(table)
    with pytest.raises(SettingsError, match=r"pose: unknown setting 'threds'"):
        load_settings(_cell(tmp_path, "[pose]\nthreds = 2\n"), environ={})
    with pytest.raises(SettingsError, match="unknown setting 'speed'"):
        load_settings(_cell(tmp_path, "[pose]\nspeed = 2\n"), environ={})
    with pytest.raises(SettingsError, match="unknown pose backend 'openpose'"):
        check_pose_settings(
            load_settings(_cell(tmp_path, '[pose]\nbackend = "openpose"\n'), environ={})
        )


class _ProbeSettings(Section):
    radius_m: float = Field(default=0.02, gt=0)


class _Probe:
    name: ClassVar[str] = "probe-strategy"
    settings_class: ClassVar[type[Section] | None] = _ProbeSettings


def test_a_strategy_reads_its_own_snap_table() -> None:
    snap = SnapSettings.model_validate({"probe_strategy": {"radius_m": 0.5}})
    assert snap.plugin_settings(_Probe, _ProbeSettings).radius_m == 0.5
    snap.check_plugins([_Probe])
    with pytest.raises(SettingsError, match=r"snap\.probe_strategy\.radius_m"):
        SnapSettings.model_validate({"probe_strategy": {"radius_m": -1}}).check_plugins([_Probe])
    with pytest.raises(SettingsError, match=r"snap\.gesture_pick: unknown table"):
        SnapSettings.model_validate({"gesture_pick": {}}).check_plugins([_Probe])


def test_registries_take_each_name_from_the_class_once() -> None:
    assert all(name == cls.name for name, cls in BACKENDS.items())
    assert {n for n, c in STRATEGIES.items() if n != c.name} == {"gesture-object"}
    with pytest.raises(ValueError, match="two plug-ins"):
        registry(_Probe, _Probe)
    with pytest.raises(ValueError, match="alias"):
        registry(_Probe, aliases={"probe-strategy": _Probe})


def test_snap_refuses_unknown_strategies_and_tables(tmp_path: Path) -> None:
    ok = load_settings(_cell(tmp_path, ""), environ={})
    check_snap_settings(ok)
    bad = ok.model_copy(update={"snap": SnapSettings(strategies=["gesture-poke"])})
    with pytest.raises(SettingsError, match="unknown \\['gesture-poke'\\]"):
        check_snap_settings(bad)
