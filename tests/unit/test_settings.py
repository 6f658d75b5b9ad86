"""Cell file + DEIXIS_* environment + --set, and the messages for bad values."""

from __future__ import annotations

from pathlib import Path

import pytest

from settings import SettingsError, load_settings
from settings.load import parse_value


def test_default_cell_loads() -> None:
    s = load_settings(environ={})
    assert s.cell == "demo"
    assert s.camera.source == "synthetic" and (s.camera.width, s.camera.height) == (640, 480)
    assert s.services == ["camera", "pose", "pointer", "snap", "orchestrator"]
    assert s.sim.operator.handedness == "right"


def test_set_overrides_nested_values_with_types() -> None:
    s = load_settings(
        overrides=[
            "sim.seed=7",
            "sim.operator.handedness=left",
            "camera.fps=15",
            "pointer.hands=['right']",
        ],
        environ={},
    )
    assert s.sim.seed == 7 and s.sim.operator.handedness == "left"
    assert s.camera.fps == 15.0 and s.pointer.hands == ["right"]


def test_environment_overrides_file_and_set_overrides_environment() -> None:
    env = {"DEIXIS_SIM__SEED": "3", "DEIXIS_CAMERA__FPS": "10"}
    s = load_settings(overrides=["sim.seed=9"], environ=env)
    assert s.sim.seed == 9 and s.camera.fps == 10.0


def test_bad_value_names_the_field() -> None:
    with pytest.raises(SettingsError, match=r"camera\.fps"):
        load_settings(overrides=["camera.fps=fast"], environ={})
    with pytest.raises(SettingsError, match=r"sim\.operator\.handedness"):
        load_settings(overrides=["sim.operator.handedness=both"], environ={})


def test_unknown_setting_is_refused_with_spelling_hint() -> None:
    with pytest.raises(SettingsError, match=r"camera\.fsp.*spelling"):
        load_settings(overrides=["camera.fsp=30"], environ={})


def test_malformed_set_and_files(tmp_path: Path) -> None:
    with pytest.raises(SettingsError, match="key=value"):
        load_settings(overrides=["camera.fps"], environ={})
    with pytest.raises(SettingsError, match="does not exist"):
        load_settings(tmp_path / "missing.toml", environ={})
    bad = tmp_path / "bad.toml"
    bad.write_text("cell = [unclosed\n")
    with pytest.raises(SettingsError, match="not valid TOML"):
        load_settings(bad, environ={})
    wrong = tmp_path / "wrong.toml"
    wrong.write_text('cell = "a/b"\n')
    with pytest.raises(SettingsError, match="cell"):
        load_settings(wrong, environ={})


def test_cell_file_from_environment(tmp_path: Path) -> None:
    cell = tmp_path / "cell.toml"
    cell.write_text('cell = "lab"\n[camera]\nid = "front"\n')
    s = load_settings(environ={"DEIXIS_CELL": str(cell)})
    assert s.cell == "lab" and s.camera.id == "front"


def test_parse_value() -> None:
    assert parse_value("7") == 7
    assert parse_value("true") is True
    assert parse_value("[1, 2]") == [1, 2]
    assert parse_value("left") == "left"
    assert parse_value("tcp/127.0.0.1:7447") == "tcp/127.0.0.1:7447"


def test_reserved_environment_variables_are_not_settings() -> None:
    env = {"DEIXIS_REQUIRE_REALSENSE": "1", "DEIXIS_TEST_HARD_EXIT": "0", "DEIXIS_VENV": ".venv"}
    assert load_settings(environ=env).cell == "demo"
