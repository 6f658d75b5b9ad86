"""`./run`'s own logic, with the script sourced in bash: the libusb check cannot be fooled by
SIGPIPE, a machine without root is told what to install, and the venv stamp knows which extras
are in. apt-get, id and the venv's python are stand-ins on PATH here: a test must not install
system packages or pip packages."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers.paths import ROOT

#: ldconfig's cache list with libusb first and enough after it that a reader which stops at the
#: match (`grep -q`) kills the writer with SIGPIPE: pipefail then called the library missing.
LDCONFIG = """#!/bin/sh
echo '	libusb-1.0.so.0 (libc6,x86-64) => /lib/x86_64-linux-gnu/libusb-1.0.so.0'
i=0
while [ $i -lt 20000 ]; do echo "	libfake$i.so.1 (libc6,x86-64) => /lib/libfake$i.so.1"; i=$((i+1)); done
"""


def _tool(bin_dir: Path, name: str, body: str) -> None:
    path = bin_dir / name
    path.write_text(body)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)


@pytest.fixture
def sandbox(tmp_path: Path) -> Path:
    """A copy of `run` beside a pyproject.toml, and a bin/ of stand-ins that log their calls."""
    shutil.copy2(ROOT / "run", tmp_path / "run")
    (tmp_path / "pyproject.toml").write_text("[project]\nname = 'x'\n")
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    _tool(bin_dir, "apt-get", f'#!/bin/sh\necho "apt-get $*" >> {tmp_path}/calls\n')
    return tmp_path


def _bash(sandbox: Path, script: str, **env: str) -> subprocess.CompletedProcess[str]:
    environ = {k: v for k, v in os.environ.items() if k != "DEIXIS_VENV"}
    environ["PATH"] = f"{sandbox / 'bin'}:{environ['PATH']}"
    environ.update(env)
    return subprocess.run(
        ["bash", "-c", f"source ./run\n{script}"],
        cwd=sandbox,
        env=environ,
        capture_output=True,
        text=True,
        timeout=60,
        stdin=subprocess.DEVNULL,
    )


def _calls(sandbox: Path) -> list[str]:
    path = sandbox / "calls"
    return path.read_text().splitlines() if path.exists() else []


def test_libusb_is_found_however_long_the_library_list(sandbox: Path) -> None:
    _tool(sandbox / "bin", "ldconfig", LDCONFIG)
    result = _bash(sandbox, "for i in $(seq 20); do ensure_system; done; echo checked")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "checked"
    assert _calls(sandbox) == [], result.stderr


def test_without_root_the_missing_library_is_named_not_installed(sandbox: Path) -> None:
    _tool(sandbox / "bin", "ldconfig", "#!/bin/sh\necho '	libc.so.6 => /lib/libc.so.6'\n")
    _tool(sandbox / "bin", "id", "#!/bin/sh\necho 1000\n")
    _tool(sandbox / "bin", "sudo", "#!/bin/sh\nexit 1\n")  # sudo that needs a password
    result = _bash(sandbox, "ensure_system; echo went-on")
    assert result.returncode == 1
    assert "went-on" not in result.stdout
    assert "sudo apt-get install libusb-1.0-0" in result.stderr, result.stderr
    assert _calls(sandbox) == []


def test_as_root_the_missing_library_is_installed(sandbox: Path) -> None:
    _tool(sandbox / "bin", "ldconfig", "#!/bin/sh\necho '	libc.so.6 => /lib/libc.so.6'\n")
    _tool(sandbox / "bin", "id", "#!/bin/sh\necho 0\n")
    result = _bash(sandbox, "ensure_system")
    assert result.returncode == 0, result.stderr
    assert _calls(sandbox) == ["apt-get update -qq", "apt-get install -y -qq libusb-1.0-0"]


def _installs(sandbox: Path, steps: list[tuple[str, list[str]]]) -> None:
    """Each step's script, then the pip installs it made (the venv's python is a stand-in)."""
    venv = sandbox / "venv"
    (venv / "bin").mkdir(parents=True)
    _tool(venv / "bin", "python", f'#!/bin/sh\necho "python $*" >> {sandbox}/calls\n')
    for script, installs in steps:
        before = len(_calls(sandbox))
        result = _bash(sandbox, script, DEIXIS_VENV=str(venv), PYTHON=sys.executable)
        assert result.returncode == 0, result.stderr
        got = [c for c in _calls(sandbox)[before:] if "--upgrade pip" not in c]
        assert got == installs, (script, got)


def test_the_stamp_installs_each_missing_extra_once(sandbox: Path) -> None:
    _installs(
        sandbox,
        [
            ("ensure_venv", ["python -m pip install -q -e ."]),  # demo: the core
            ("ensure_venv", []),
            ("ensure_venv all dev", ["python -m pip install -q -e .[all,dev]"]),  # test
            ("ensure_venv", []),
            ("ensure_venv all", []),  # deixis evaluate: already in
            ("ensure_venv realsense", []),  # deixis run camera: inside [all]
            (
                "touch -d '+1 min' pyproject.toml; ensure_venv",
                ["python -m pip install -q -e .[all,dev]"],
            ),
        ],
    )


def test_a_robot_pc_gets_realsense_and_the_lab_only_when_asked(sandbox: Path) -> None:
    _installs(
        sandbox,
        [
            ("ensure_venv realsense", ["python -m pip install -q -e .[realsense]"]),
            ("ensure_venv realsense", []),
            ("ensure_venv all", ["python -m pip install -q -e .[realsense,all]"]),
            ("ensure_venv", []),
        ],
    )


@pytest.mark.parametrize(
    ("args", "extras"),
    [
        ("run pointer", "realsense"),
        ("calibrate aruco --json", "realsense"),
        ("calibrate web --port 0", "all"),
        ("evaluate accuracy", "all"),
        ("bench", "all"),
        ("", "realsense"),
        ("view --port 8765", "realsense view"),
        ("record demo.mcap", "realsense view"),
        ("replay demo.mcap --speed max", "realsense view"),
        ("export demo.mcap --rosbag2 out", "realsense view"),
        ("run view", "realsense view"),
        ("run ros2", "realsense ros2"),
        ("up --seconds 20 --record demo.mcap", "realsense view"),
        ("up --seconds 20", "realsense"),
        ("certs --out certs", "certs"),
    ],
)
def test_deixis_commands_install_the_lab_only_for_lab_commands(
    sandbox: Path, args: str, extras: str
) -> None:
    result = _bash(sandbox, f"deixis_extras {args}")
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == extras
