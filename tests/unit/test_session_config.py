"""Zenoh session settings: endpoints from settings, a JSON5 file from ZENOH_CONFIG, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from services.runtime.session import build_config
from settings import SettingsError, load_settings


def test_settings_become_zenoh_config() -> None:
    s = load_settings(
        overrides=['zenoh.connect=["tcp/127.0.0.1:9999"]', "zenoh.mode=client"], environ={}
    )
    conf = build_config(s.zenoh)
    assert json.loads(conf.get_json("mode")) == "client"
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:9999"]
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False


def test_zenoh_config_file_from_environment(tmp_path: Path) -> None:
    path = tmp_path / "zenoh.json5"
    path.write_text('{ mode: "peer", connect: { endpoints: ["tcp/127.0.0.1:7001"] } }')
    s = load_settings(environ={"ZENOH_CONFIG": str(path)})
    assert s.zenoh.config_file == str(path)
    conf = build_config(s.zenoh)
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7001"]


def test_bad_zenoh_config_file_is_named(tmp_path: Path) -> None:
    s = load_settings(environ={"ZENOH_CONFIG": str(tmp_path / "missing.json5")})
    with pytest.raises(SettingsError, match=r"missing\.json5"):
        build_config(s.zenoh)
    bad = tmp_path / "bad.json5"
    bad.write_text("{ this is not json5")
    s = load_settings(environ={"ZENOH_CONFIG": str(bad)})
    with pytest.raises(SettingsError, match=r"bad\.json5"):
        build_config(s.zenoh)
