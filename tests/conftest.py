"""Shared test fixtures: an isolated Zenoh hub per test and helpers to run deixis processes."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Net:
    """One isolated local Zenoh network: its hub endpoint and the env that points deixis at it."""

    port: int

    @property
    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.port}"

    @property
    def env(self) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if not k.startswith("DEIXIS_")}
        env["DEIXIS_ZENOH__HUB"] = self.endpoint
        env["DEIXIS_ZENOH__CONNECT"] = json.dumps([self.endpoint])
        env["PYTHONUNBUFFERED"] = "1"
        return env

    def overrides(self) -> list[str]:
        return [f"zenoh.hub={self.endpoint}", f'zenoh.connect=["{self.endpoint}"]']

    def settings(self, *extra: str):  # type: ignore[no-untyped-def]
        from settings import load_settings

        return load_settings(None, [*self.overrides(), *extra], environ={})


@pytest.fixture
def net() -> Net:
    return Net(free_port())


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


def last_json_line(text: str) -> dict:  # type: ignore[type-arg]
    lines = [line for line in text.strip().splitlines() if line.strip()]
    assert lines, "no output"
    return json.loads(lines[-1])  # type: ignore[no-any-return]


@pytest.fixture
def hub(net: Net) -> Iterator[object]:
    """A router-mode hub session on this test's endpoint, as `deixis up` runs one."""
    from services.runtime.session import open_hub

    settings = net.settings()
    session = open_hub(settings.zenoh)
    yield session
    session.close()


def wait_until(predicate, timeout: float = 10.0, interval: float = 0.05) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())


_EXIT_STATUS: list[int] = []


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    _EXIT_STATUS.append(int(exitstatus))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    """Leave without waiting on Zenoh's threads: a session a failed test leaked can otherwise
    block interpreter exit for ever (the most reported zenoh-python shutdown problem)."""
    if _EXIT_STATUS and os.environ.get("DEIXIS_TEST_HARD_EXIT", "1") == "1":
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT_STATUS[-1])
