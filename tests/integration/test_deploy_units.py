"""systemd units: `deixis install-units` writes units systemd accepts, with this venv's paths;
a unit whose environment points at a missing cell file fails at start with the path."""

from __future__ import annotations

import configparser
import shlex
import shutil
import subprocess
import sysconfig
from pathlib import Path

import pytest

from services.registry import SERVICES
from tests.helpers.paths import ROOT
from tests.helpers.processes import run_deixis

pytestmark = pytest.mark.integration

UNITS = [
    f"deixis-{name}.service"
    for name in ("camera", "pose", "pointer", "snap", "orchestrator", "view", "ros2")
]


class _Unit(configparser.RawConfigParser):
    """systemd's format is close enough to INI for single keys; see `values_of` for repeated."""

    def __init__(self) -> None:
        super().__init__(strict=False, interpolation=None, delimiters=("=",))
        self.optionxform = str  # type: ignore[assignment,method-assign]


def values_of(key: str, text: str) -> list[str]:
    """Every value of a key systemd allows repeatedly (EnvironmentFile=, DeviceAllow=)."""
    return [line.split("=", 1)[1] for line in text.splitlines() if line.startswith(f"{key}=")]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    prefix = tmp_path_factory.mktemp("units")
    result = run_deixis("install-units", "--prefix", str(prefix), timeout=60)
    assert result.returncode == 0, result.stderr
    return prefix


def _read(prefix: Path, name: str) -> tuple[_Unit, str]:
    text = (prefix / name).read_text("utf-8")
    unit = _Unit()
    unit.read_string(text)
    return unit, text


def test_a_unit_per_service_and_the_target(installed: Path) -> None:
    names = {p.name for p in installed.iterdir()}
    assert set(UNITS) | {"deixis.target", "deixis-router.service"} <= names
    assert {f"deixis-{name}.service" for name in SERVICES} <= names  # every runnable service


@pytest.mark.parametrize("name", UNITS)
def test_service_units_notify_watchdog_restart_env(installed: Path, name: str) -> None:
    unit, text = _read(installed, name)
    service = name.removeprefix("deixis-").removesuffix(".service")
    s = unit["Service"]
    assert s["Type"] == "notify"
    assert s["WatchdogSec"].endswith("s") and int(s["WatchdogSec"][:-1]) >= 2
    assert s["Restart"] == "on-failure"
    assert "2" in s["RestartPreventExitStatus"].split()  # bad settings: do not loop
    exe = str(Path(sysconfig.get_path("scripts")) / "deixis")
    assert s["ExecStart"] == f"{exe} run {service}"
    assert Path(exe).is_file()
    envs = values_of("EnvironmentFile", text)
    assert "/etc/deixis/deixis.env" in envs and f"-/etc/deixis/{service}.env" in envs
    assert unit["Unit"]["PartOf"] == "deixis.target"
    assert unit["Install"]["WantedBy"] == "deixis.target"
    assert s["NoNewPrivileges"] == "yes" and s["ProtectSystem"] == "strict"
    devices = values_of("DeviceAllow", text)
    if service == "camera":
        # The USB camera stays reachable: no private /dev, USB and video devices allowed.
        assert "PrivateDevices" not in s
        assert "char-usb_device rw" in devices and "char-video4linux rw" in devices
        assert "video" in s["SupplementaryGroups"].split()
    else:
        assert s["PrivateDevices"] == "yes" and not devices


def test_paths_follow_the_installation(tmp_path: Path) -> None:
    result = run_deixis(
        "install-units",
        "--prefix",
        str(tmp_path),
        "--exe",
        "/home/ada/deixis/.venv/bin/deixis",
        "--etc",
        "/srv/cell/",
        "--user",
        "robot",
    )
    assert result.returncode == 0, result.stderr
    unit, text = _read(tmp_path, "deixis-pose.service")
    assert unit["Service"]["ExecStart"] == "/home/ada/deixis/.venv/bin/deixis run pose"
    assert "/srv/cell/deixis.env" in values_of("EnvironmentFile", text)
    assert unit["Service"]["User"] == "robot" and unit["Service"]["Group"] == "robot"
    # A venv under /home must stay visible to the service.
    assert unit["Service"]["ProtectHome"] == "read-only"
    assert "/etc/deixis" not in text and "/opt/deixis" not in text


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd is not installed")
def test_systemd_analyze_verify_accepts_the_units(installed: Path) -> None:
    units = sorted(str(p) for p in installed.iterdir())
    result = subprocess.run(
        ["systemd-analyze", "verify", "--man=no", *units],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=installed,
    )
    # verify exits 0 on unknown keys and bad values, only warning: any output is a finding.
    ours = [
        line
        for line in (result.stdout + result.stderr).splitlines()
        if "deixis" in line or "ignoring" in line.lower()
    ]
    assert result.returncode == 0 and not ours, result.stdout + result.stderr


def _environment_file(path: Path) -> dict[str, str]:
    env = {}
    for line in path.read_text("utf-8").splitlines():
        line = line.strip()
        if line and not line.startswith(("#", ";")):
            key, _, value = line.partition("=")
            env[key.strip()] = value.strip().strip('"')
    return env


def test_the_example_environment_file_names_cell_and_zenoh_config() -> None:
    env = _environment_file(ROOT / "deploy" / "systemd" / "deixis.env")
    assert env["DEIXIS_CELL"] == "/etc/deixis/cell.toml"
    assert env["ZENOH_CONFIG"] == "/etc/deixis/zenoh/service.json5"


@pytest.mark.parametrize(
    ("variable", "missing"),
    [("DEIXIS_CELL", "cell.toml"), ("ZENOH_CONFIG", "service.json5")],
)
def test_a_unit_pointing_at_a_missing_file_fails_at_start_with_its_path(
    installed: Path, tmp_path: Path, variable: str, missing: str
) -> None:
    """What systemd does: read the EnvironmentFile, run ExecStart; the journal gets stderr."""
    unit, _ = _read(installed, "deixis-pointer.service")
    example = _environment_file(ROOT / "deploy" / "systemd" / "deixis.env")
    env = {"PATH": "/usr/bin:/bin", **example}
    env["DEIXIS_CELL"] = str(ROOT / "settings" / "cells" / "default.toml")
    env["ZENOH_CONFIG"] = str(ROOT / "deploy" / "zenoh" / "service.json5")
    env[variable] = str(tmp_path / "etc" / missing)
    argv = shlex.split(unit["Service"]["ExecStart"])
    result = subprocess.run(
        argv, env=env, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL
    )
    assert result.returncode == 2, result.stderr  # RestartPreventExitStatus=2: no restart loop
    assert str(tmp_path / "etc" / missing) in result.stderr
    assert "does not exist" in result.stderr


def test_the_example_cell_file_is_valid() -> None:
    from settings import load_settings

    settings = load_settings(ROOT / "deploy" / "cells" / "realsense.toml", environ={})
    assert settings.camera.source == "realsense" and settings.pose.backend == "blazepose"
