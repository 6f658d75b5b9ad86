"""The wire contract in Node.js: golden payloads decoded with @msgpack/msgpack and validated
against the JSON Schemas with ajv (tests/node/). npm packages are installed here, from the
committed package-lock.json; a failed install fails the test, only a missing node skips it."""

from __future__ import annotations

import re
import shutil
import subprocess

import pytest

from tests.helpers.paths import ROOT

NODE_DIR = ROOT / "tests" / "node"
PACKAGES = ("@msgpack/msgpack", "ajv")


def _installed() -> bool:
    marker = NODE_DIR / "node_modules" / ".package-lock.json"
    lock = NODE_DIR / "package-lock.json"
    return (
        marker.is_file()
        and marker.stat().st_mtime >= lock.stat().st_mtime
        and all((NODE_DIR / "node_modules" / p / "package.json").is_file() for p in PACKAGES)
    )


def test_golden_payloads_decode_and_validate_in_node() -> None:
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed")
    if not _installed():
        npm = shutil.which("npm")
        assert npm is not None, (
            "node is installed but npm is not: cannot install the test's packages"
        )
        result = subprocess.run(
            [npm, "ci", "--no-audit", "--no-fund", "--loglevel=error"],
            cwd=NODE_DIR,
            capture_output=True,
            text=True,
            timeout=300,
            stdin=subprocess.DEVNULL,
        )
        assert result.returncode == 0, f"npm ci failed:\n{result.stdout}\n{result.stderr}"
    result = subprocess.run(
        [node, "--test", "golden.test.mjs"],
        cwd=NODE_DIR,
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
    )
    assert result.returncode == 0, result.stdout[-5000:] + result.stderr[-2000:]
    passed = re.search(r"^# pass (\d+)$", result.stdout, re.M)
    assert passed and int(passed.group(1)) >= 20, result.stdout[-2000:]
    assert re.search(r"^# fail 0$", result.stdout, re.M)
