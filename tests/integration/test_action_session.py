"""The scripted session of the default cell, as a user runs it: `deixis up` with every service,
the sim speaking and pointing, the orchestrator racing the strategies; and `deixis task` +
`deixis say` against a running `up`."""

from __future__ import annotations

import json
import subprocess
import time

import pytest

from tests.helpers.net import Net
from tests.helpers.paths import ROOT
from tests.helpers.processes import deixis_cmd, last_json_line, run_deixis

pytestmark = pytest.mark.integration


def test_up_runs_the_scripted_session_with_every_task_correct(net: Net) -> None:
    echo = subprocess.Popen(
        deixis_cmd("echo", "deixis/**/_action/status", "--seconds", "44"),
        cwd=ROOT,
        env=net.env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    try:
        result = run_deixis("up", "--seconds", "45", "--json", env=net.env, timeout=120)
        statuses, _ = echo.communicate(timeout=30)
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()
    assert result.returncode == 0, result.stderr[-3000:]
    summary = last_json_line(result.stdout)
    assert {"snap", "orchestrator"} <= set(summary["services"])
    assert all(s["exit_code"] == 0 for s in summary["services"].values())
    tasks = summary["tasks"]
    assert [t["task"] for t in tasks] == ["pick", "pick", "place", "give"], tasks
    for t in tasks:
        assert t["status"] == "SUCCEEDED" and t["correct"] is True, t
        assert 0.0 <= t["time_to_select_s"] < 3.0, t
    assert [t["target"] for t in tasks] == ["bolt_b1", "bolt_s2", "left", "screwdriver"]
    # The losers of each race were cancelled, and that is visible on the status keys.
    canceled = [
        line for line in statuses.splitlines() if "/snap/" in line and '"status":"CANCELED"' in line
    ]
    assert canceled, statuses[-2000:]


def test_task_from_the_command_line_and_a_spoken_name_select_the_big_bolt(net: Net) -> None:
    # The operator keeps pointing at a bare corner of the board: no gesture selects anything.
    up = subprocess.Popen(
        deixis_cmd(
            "up",
            "--seconds",
            "40",
            "--json",
            "--set",
            'sim.script.steps=[{target="T1", hold_s=6.0}]',
        ),
        cwd=ROOT,
        env=net.env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    try:
        time.sleep(3.0)
        task = subprocess.Popen(
            deixis_cmd("task", "pick", "--timeout", "25"),
            cwd=ROOT,
            env=net.env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            stdin=subprocess.DEVNULL,
        )
        # `deixis task` waits for the orchestrator to come up; say the name once it has.
        accepted = False
        deadline = time.monotonic() + 40
        assert task.stderr is not None
        while time.monotonic() < deadline and task.poll() is None:
            line = task.stderr.readline()
            if "accepted as" in line:
                accepted = True
                break
        assert accepted, "deixis task never got its goal accepted"
        said = run_deixis("say", "pick the big bolt", env=net.env, timeout=30)
        assert said.returncode == 0, said.stderr
        out, err = task.communicate(timeout=40)
        assert task.returncode == 0, err[-2000:]
        outcome = json.loads(out.strip().splitlines()[-1])
        assert outcome["status"] == "SUCCEEDED", outcome
        assert outcome["result"]["target_id"] == "bolt_b1"
        assert outcome["result"]["strategy"] == "speech-object"
        up.send_signal(2)
        up_out, up_err = up.communicate(timeout=30)
        assert up.returncode == 0, up_err[-2000:]
        tasks = last_json_line(up_out)["tasks"]
        assert any(t["target"] == "bolt_b1" and t["status"] == "SUCCEEDED" for t in tasks), tasks
    finally:
        for p in (up,):
            if p.poll() is None:
                p.kill()
                p.wait()
