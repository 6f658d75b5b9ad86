"""The bundled ONNX files are the ones their converters make (sha256 recorded in the script and
in NOTICE.md), and the converters run on the standard library alone (the heavy packages live in
their throwaway venv)."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from types import ModuleType

import pytest

from lab.convert import blazepose, movenet
from tests.helpers.paths import ROOT

NOTICE = ROOT / "services" / "pose" / "models" / "NOTICE.md"


@pytest.mark.parametrize("script", [movenet, blazepose], ids=["movenet", "blazepose"])
def test_bundled_model_is_the_converters_output(script: ModuleType) -> None:
    path = script.BUNDLED_MODEL
    expected = script.EXPECTED_ONNX_SHA256
    assert hashlib.sha256(path.read_bytes()).hexdigest() == expected, path
    notice = NOTICE.read_text("utf-8")
    assert expected in notice and path.name in notice


def test_blazepose_licence_copy_is_the_wheels() -> None:
    data = blazepose.LICENSE_COPY.read_bytes()
    assert hashlib.sha256(data).hexdigest() == blazepose.LICENSE_SHA256
    assert b"Apache License" in data and b"Version 2.0" in data


@pytest.mark.parametrize("name", ["movenet", "blazepose"])
def test_converters_need_only_the_standard_library(name: str) -> None:
    code = (
        f"import sys; sys.argv = ['{name}.py', '--help']\n"
        "before = set(sys.modules)\n"
        "import runpy\n"
        "try:\n"
        f"    runpy.run_path({str(ROOT / 'lab' / 'convert' / f'{name}.py')!r}, run_name='__main__')\n"
        "except SystemExit:\n"
        "    pass\n"
        "loaded = {m.split('.')[0] for m in set(sys.modules) - before}\n"
        "print(sorted(loaded - set(sys.stdlib_module_names) - {'lab'}))\n"
    )
    result = subprocess.run(
        [sys.executable, "-I", "-c", code], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
    assert "usage:" in result.stdout
    assert result.stdout.strip().splitlines()[-1] == "[]", result.stdout
