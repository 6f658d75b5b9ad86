"""`pip install .` without extras, in a fresh venv, as on a robot PC: the services run and the
lab commands say in one line what to install. Slow (it installs the core dependencies from the
package index, half a minute); CI runs it, `-m "not slow"` leaves it out locally."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest

from cli.lab_extra import HINT, LAB_PACKAGES
from tests.helpers.net import free_port
from tests.helpers.paths import ROOT

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(900)]

#: What `pip install .` builds from: the packaged directories and the files pyproject reads.
SOURCES = ("pyproject.toml", "README.md", "cli", "lab", "services", "settings", "schemas")


@pytest.fixture(scope="module")
def core_venv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv with deixis installed from a copy of the checkout, no extras."""
    base = tmp_path_factory.mktemp("fresh")
    src = base / "src"
    src.mkdir()
    for name in SOURCES:
        if (ROOT / name).is_dir():
            ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build")
            shutil.copytree(ROOT / name, src / name, ignore=ignore)
        else:
            shutil.copy2(ROOT / name, src / name)
    env_dir = base / "venv"
    # Without its own pip: this venv's pip installs into it (`--python`), 3x faster than
    # ensurepip plus byte-compiling every dependency.
    venv.EnvBuilder(with_pip=False).create(env_dir)
    pip = [sys.executable, "-m", "pip", "--python", str(env_dir / "bin" / "python")]
    result = subprocess.run(
        [*pip, "install", "-q", "--no-compile", str(src)],
        capture_output=True,
        text=True,
        timeout=840,
        env=_clean_env(),
        cwd=base,
    )
    assert result.returncode == 0, (result.stdout + result.stderr)[-3000:]
    return env_dir


def _clean_env() -> dict[str, str]:
    """No PYTHONPATH (it would import the checkout) and no deixis settings from outside."""
    drop = ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")
    return {k: v for k, v in os.environ.items() if k not in drop and not k.startswith("DEIXIS_")}


def _deixis(venv_dir: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(venv_dir / "bin" / "deixis"), *args],
        capture_output=True,
        text=True,
        timeout=60,
        env=_clean_env(),
        cwd=cwd,
        stdin=subprocess.DEVNULL,
    )


def test_the_core_install_has_no_lab_package(core_venv: Path) -> None:
    probe = "import importlib.util as u, sys; print([n for n in sys.argv[1:] if u.find_spec(n)])"
    result = subprocess.run(
        [str(core_venv / "bin" / "python"), "-c", probe, *LAB_PACKAGES],
        capture_output=True,
        text=True,
        timeout=60,
        env=_clean_env(),
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"
    assert core_venv != Path(sys.prefix)


def test_deixis_run_pointer_starts_from_the_core_install(core_venv: Path, tmp_path: Path) -> None:
    """Far enough to need every import of the pointer: it opens its session and stops on the
    missing workspace file it was given, with the reason, never an ImportError."""
    hub = f"tcp/127.0.0.1:{free_port()}"
    missing = tmp_path / "no-such" / "workspace.json"
    result = _deixis(
        core_venv,
        "run",
        "pointer",
        "--set",
        f"zenoh.hub={hub}",
        "--set",
        f'zenoh.connect=["{hub}"]',
        "--set",
        f"workspace.file={missing}",
        cwd=tmp_path,
    )
    out = result.stdout + result.stderr
    for sign in ("Traceback", "ImportError", "ModuleNotFoundError"):
        assert sign not in out, out
    assert result.returncode == 3, out
    assert f"{missing} does not exist" in result.stderr


@pytest.mark.parametrize(
    ("command", "args"),
    [
        ("deixis evaluate", ["evaluate", "accuracy"]),
        ("deixis bench", ["bench", "pose"]),
        ("deixis calibrate web", ["calibrate", "web"]),
    ],
)
def test_lab_commands_say_to_install_the_lab_extra(
    core_venv: Path, tmp_path: Path, command: str, args: list[str]
) -> None:
    result = _deixis(core_venv, *args, cwd=tmp_path)
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"deixis: {command} ") and lines[0].endswith(HINT), lines[0]
