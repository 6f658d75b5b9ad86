"""deixis as a real process (`python -m cli.main`, run from the checkout), and waiting on it."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

from tests.helpers.paths import ROOT


def deixis_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "cli.main", *args]


def start_deixis(
    *args: str, env: dict[str, str] | None = None, stdout: int = subprocess.PIPE
) -> subprocess.Popen[str]:
    """A deixis command running in the background (text pipes, no stdin); the caller stops it."""
    return subprocess.Popen(
        deixis_cmd(*args),
        cwd=ROOT,
        env=env,
        stdout=stdout,
        stderr=subprocess.PIPE,
        text=True,
        stdin=subprocess.DEVNULL,
    )


def stop_deixis(proc: subprocess.Popen[str], timeout: float = 30.0) -> tuple[int, str, str]:
    """SIGINT a background deixis process, collect its output, kill it if it will not stop."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, out, err


def run_deixis(
    *args: str, env: dict[str, str] | None = None, timeout: float = 120.0
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        deixis_cmd(*args),
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )


def last_json_line(text: str) -> dict[str, Any]:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    assert lines, "no output"
    out: dict[str, Any] = json.loads(lines[-1])
    return out


def run_two_scenario_sweep(
    protocol: str, out: str, *args: str, env: dict[str, str] | None = None
) -> tuple[dict[str, Any], float]:
    """`deixis evaluate PROTOCOL --scenarios 2 ARGS --json --out OUT` on the simulated pose
    backend, checked to have run both scenarios: (its JSON summary, the seconds it took)."""
    started = time.monotonic()
    result = run_deixis(
        "evaluate",
        protocol,
        "--scenarios",
        "2",
        *args,
        "--set",
        "pose.backend=simulated",
        "--json",
        "--out",
        out,
        env=env,
        timeout=300,
    )
    took = time.monotonic() - started
    assert result.returncode == 0, result.stderr[-3000:]
    assert "scenario 1/2:" in result.stderr and "scenario 2/2 done" in result.stderr
    return last_json_line(result.stdout), took


def wait_until(
    predicate: Callable[[], object], timeout: float = 10.0, interval: float = 0.05
) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())
