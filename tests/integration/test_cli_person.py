"""The command line a person meets, as real processes: one-line errors that say what to fix,
prompt words when nothing is running, and files written to a documented place."""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from settings.load import DEFAULT_CELL_FILE
from tests.helpers.net import Net, free_port
from tests.helpers.paths import ROOT
from tests.helpers.processes import deixis_cmd, run_deixis, start_deixis, stop_deixis

pytestmark = pytest.mark.integration

#: What the commands themselves may add to their start-up before saying nothing answers: the
#: session's open (a tool's 0.1 s scouting delay) and LINK_WAIT_S, with a margin for load.
OWN_WAIT_S = 1.5


def _nothing_at(port: int) -> dict[str, str]:
    """An environment whose commands look for a router where nothing listens."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("DEIXIS_")}
    endpoint = f"tcp/127.0.0.1:{port}"
    env.update(
        PYTHONUNBUFFERED="1",
        DEIXIS_ZENOH__HUB=endpoint,
        DEIXIS_ZENOH__CONNECT=json.dumps([endpoint]),
    )
    return env


def _startup_s(env: dict[str, str], module: str) -> float:
    """How long Python takes here, now, to start a command: import its code (`module`) and
    load the cell. That part of any deadline is the machine's load, not the command's."""
    code = f"import cli.main, {module}; from settings import load_settings; load_settings()"
    t0 = time.monotonic()
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, check=True, timeout=60)
    return time.monotonic() - t0


class Deadline:
    """Within 2 s, or, on a machine so loaded that starting Python alone takes longer, within
    that start plus the command's own waiting. The start is timed before and after the command
    (the load of a shared machine drifts) and the slower one counts."""

    def __init__(self, env: dict[str, str], module: str) -> None:
        self.env, self.module = env, module
        self.before = _startup_s(env, module)

    def check(self, took: float, what: str) -> None:
        if took <= max(2.0, self.before + OWN_WAIT_S):
            return
        after = _startup_s(self.env, self.module)
        deadline = max(2.0, max(self.before, after) + OWN_WAIT_S)
        assert took <= deadline, (
            f"{what} after {took:.2f} s (deadline {deadline:.2f} s; Python starts in "
            f"{self.before:.2f} s before, {after:.2f} s after)"
        )


def _first_stderr_line(proc: subprocess.Popen[str], timeout: float) -> tuple[str, float]:
    """The first line the process writes on stderr, and when (seconds since `proc` started)."""
    assert proc.stderr is not None
    t0 = time.monotonic()
    ready, _, _ = select.select([proc.stderr], [], [], timeout)
    line = proc.stderr.readline() if ready else ""
    return line, time.monotonic() - t0


def _one_line(text: str) -> str:
    lines = [line for line in text.splitlines() if line.strip()]
    assert len(lines) == 1, text
    assert "Traceback" not in text
    return lines[0]


@pytest.fixture
def first_up(net: Net) -> Iterator[subprocess.Popen[str]]:
    """A `deixis up` (hub only, no services) holding the net's endpoint."""
    up = start_deixis("up", "--seconds", "60", "--quiet", "--set", "services=[]", env=net.env)
    line, _ = _first_stderr_line(up, 30)
    assert f"hub {net.endpoint}" in line, line
    yield up
    code, _, err = stop_deixis(up)
    assert code == 0, err[-2000:]


def test_a_second_up_on_the_same_port_says_which_endpoint_and_what_to_do(
    net: Net, first_up: subprocess.Popen[str]
) -> None:
    second = run_deixis("up", "--seconds", "5", env=net.env, timeout=60)
    assert second.returncode == 1, second.stderr[-2000:]
    line = _one_line(second.stderr)
    assert line.startswith(f"deixis up: {net.endpoint} is already in use"), line
    assert "--set zenoh.hub=tcp/127.0.0.1:" in line and "zenoh.connect" in line, line
    suggested = line.split("--set zenoh.hub=", 1)[1].split()[0]
    assert suggested != net.endpoint


def test_a_second_router_on_the_same_port_says_so_in_one_line(
    net: Net, first_up: subprocess.Popen[str]
) -> None:
    second = run_deixis("router", "--listen", net.endpoint, env=net.env, timeout=60)
    assert second.returncode == 3
    line = _one_line(second.stderr)
    assert f"{net.endpoint} is already in use" in line and "--listen" in line, line


def test_echo_with_nothing_running_says_so_within_2_s_and_joins_a_router_that_comes(
    tmp_path: Path,
) -> None:
    port = free_port()
    env = _nothing_at(port)
    deadline = Deadline(env, "cli.echo")
    echo = start_deixis("echo", "deixis/**", env=env)
    router: subprocess.Popen[str] | None = None
    try:
        line, took = _first_stderr_line(echo, 30)
        assert line.startswith(
            f"deixis echo: no Zenoh router or peer reachable at tcp/127.0.0.1:{port}: "
            "start `deixis up` or a router, or set zenoh.connect"
        ), line
        deadline.check(took, "echo said it")
        assert echo.poll() is None, "echo gave up instead of waiting for a router"
        router = start_deixis("router", "--listen", f"tcp/127.0.0.1:{port}", env=env)
        joined, _ = _first_stderr_line(echo, 30)
        assert "joined the Zenoh network" in joined, joined
    finally:
        code, _, err = stop_deixis(echo)
        if router is not None:
            stop_deixis(router)
    assert code == 0, err


def test_echo_without_a_router_to_the_end_exits_1() -> None:
    port = free_port()
    result = run_deixis("echo", "deixis/**", "--seconds", "0.3", env=_nothing_at(port))
    assert result.returncode == 1
    assert "no Zenoh router or peer reachable" in _one_line(result.stderr)


def test_echo_refuses_a_bad_key_expression_in_one_line() -> None:
    result = run_deixis("echo", "deixis//status", env=_nothing_at(free_port()), timeout=60)
    assert result.returncode == 2
    line = _one_line(result.stderr)
    assert line.startswith("deixis echo: 'deixis//status' is not a Zenoh key expression"), line
    assert "empty chunks are forbidden" in line and " at /" not in line, line


@pytest.mark.parametrize(
    ("args", "module", "prefix"),
    [
        (["task", "pick", "--wait", "30"], "cli.task_cmd", "deixis task"),
        (["say", "pick the big bolt"], "cli.say_cmd", "deixis say"),
        (
            ["health", "pointer", "--timeout", "30"],
            "cli.health",
            "deixis health: pointer is not healthy",
        ),
        (
            ["calibrate", "aruco", "--timeout", "30"],
            "services.calibrate.aruco_cmd",
            "calibrate aruco",
        ),
    ],
    ids=["task", "say", "health", "calibrate-aruco"],
)
def test_client_commands_with_nothing_running_exit_1_within_2_s(
    args: list[str], module: str, prefix: str
) -> None:
    port = free_port()
    env = _nothing_at(port)
    deadline = Deadline(env, module)
    proc = start_deixis(*args, env=env)
    line, took = _first_stderr_line(proc, 60)
    _, rest = proc.communicate(timeout=30)
    assert proc.returncode == 1, line + rest[-2000:]
    _one_line(line + rest)
    assert line.startswith(f"{prefix}: "), line
    assert f"no Zenoh router or peer reachable at tcp/127.0.0.1:{port}" in line, line
    deadline.check(took, f"{args[0]} said it")


def test_task_with_no_orchestrator_says_so_at_once_and_sends_nothing(net: Net, hub: object) -> None:
    deadline = Deadline(net.env, "cli.task_cmd")
    task = start_deixis("task", "pick", "--wait", "1", env=net.env)
    line, took = _first_stderr_line(task, 30)
    out, err = task.communicate(timeout=30)
    assert "no orchestrator serves tasks in cell 'demo'" in line, line + err
    assert "deixis/demo/orchestrator/_action/alive/*" in line and "waiting up to 1 s" in line
    deadline.check(took, "task said it")
    assert task.returncode == 1
    assert "start one (`deixis up`, or `deixis run orchestrator`)" in _one_line(err)
    assert out == ""  # no goal was sent, so there is no outcome


def test_the_router_listens_on_the_cells_hub_and_says_who_can_reach_it(net: Net) -> None:
    for how in (["--set", f"zenoh.hub={net.endpoint}"], []):  # --set, then DEIXIS_ZENOH__HUB
        env = net.env if not how else _nothing_at(free_port())
        router = start_deixis("router", *how, env=env)
        line, _ = _first_stderr_line(router, 30)
        code, _, err = stop_deixis(router)
        assert f"listening on {net.endpoint} (this machine only)" in line, line + err
        assert code == 0, err


def test_an_unexpected_error_is_one_line_its_traceback_only_with_debug() -> None:
    """A full disk under stdout: nothing foresees it, the last-resort guard says it."""
    env = _nothing_at(free_port())
    with open("/dev/full", "w") as full:
        plain = subprocess.run(
            deixis_cmd("health", "pointer"),
            cwd=ROOT,
            env=env,
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            timeout=60,
        )
        debug = subprocess.run(
            deixis_cmd("health", "pointer", "--log-level", "debug"),
            cwd=ROOT,
            env=env,
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            timeout=60,
        )
    assert plain.returncode == 1
    line = _one_line(plain.stderr)
    assert line.startswith("deixis health: unexpected OSError: [Errno 28] No space left"), line
    assert "--log-level DEBUG shows the traceback" in line
    assert "Traceback (most recent call last)" in debug.stderr


def test_schema_and_install_units_take_no_cell() -> None:
    for command in ("schema", "install-units"):
        result = run_deixis(command, "--cell", "x.toml", timeout=60)
        assert result.returncode == 2
        assert "unrecognized arguments: --cell x.toml" in result.stderr, result.stderr


def _calibrate(net: Net, cwd: Path, state: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    env = dict(net.env, DEIXIS_STATE_DIR=str(state), PYTHONPATH=str(ROOT))
    return subprocess.run(
        deixis_cmd("calibrate", "aruco", "--samples", "5", "--timeout", "30", *extra),
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
    )


def test_calibrate_writes_beside_the_users_cell_or_in_the_state_directory_never_here(
    net: Net, tmp_path: Path
) -> None:
    here, state, cells = tmp_path / "here", tmp_path / "state", tmp_path / "cells"
    for d in (here, cells):
        d.mkdir()
    mine = cells / "mycell.toml"
    shutil.copy(DEFAULT_CELL_FILE, mine)
    up = start_deixis(
        "up", "--seconds", "120", "--quiet", "--set", 'services=["camera"]', env=net.env
    )
    try:
        seen = run_deixis(
            "echo", "deixis/demo/sim/cam0/truth", "--count", "1", "--seconds", "40", env=net.env
        )
        assert seen.returncode == 0 and seen.stdout.strip(), seen.stderr[-2000:]
        demo = _calibrate(net, here, state)
        users = _calibrate(net, here, state, "--cell", str(mine))
    finally:
        stop_deixis(up)
    assert demo.returncode == 0, demo.stderr[-2000:]
    written = state / "demo" / "workspace.json"
    assert json.loads(written.read_text())["calibration"]["method"] == "aruco"
    assert (state / "demo" / "workspace.csv").is_file()
    assert f"wrote {written} and {state / 'demo' / 'workspace.csv'}" in demo.stdout
    assert f'workspace.file = "{written}"' in demo.stdout
    assert users.returncode == 0, users.stderr[-2000:]
    assert (cells / "mycell.workspace.json").is_file()
    assert (cells / "mycell.workspace.csv").is_file()
    assert f'workspace.file = "{cells / "mycell.workspace.json"}"' in users.stdout
    assert list(here.iterdir()) == []
    assert not list(DEFAULT_CELL_FILE.parent.glob("*workspace*"))


def test_calibrate_web_with_nothing_running_says_so_keeps_serving_and_names_its_file(
    tmp_path: Path,
) -> None:
    port = free_port()
    env = dict(_nothing_at(port), DEIXIS_STATE_DIR=str(tmp_path))
    web = start_deixis("calibrate", "web", "--port", "0", env=env)
    try:
        saves, _ = _first_stderr_line(web, 60)
        said, took = _first_stderr_line(web, 10)  # after the page is up
        assert web.poll() is None, "the page stopped instead of waiting for the camera"
    finally:
        code, out, err = stop_deixis(web)
    assert saves.strip() == f"calibrate web: Save writes {tmp_path / 'demo' / 'workspace.json'}"
    assert said.startswith(
        f"calibrate web: no Zenoh router or peer reachable at tcp/127.0.0.1:{port}"
    ), said + err
    assert took <= OWN_WAIT_S, f"said {took:.2f} s after the page was up"
    assert "open http://127.0.0.1:" in out
    assert code == 0, err
