"""The manifests are true: every service and tool runs as a real process over real Zenoh, and
what each one declares (its node logs every declaration at DEBUG) is compared with its manifest,
both ways: no declared key is missing from the manifest, and every manifest entry was declared
by one of the runs (configured so that each `when` comes true once)."""

from __future__ import annotations

import asyncio
import logging
import signal
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from cli.manifests import all_manifests
from schemas import keys
from services.runtime.manifest import Declared, KeyUse, Manifest, Policy
from services.runtime.node import Node
from services.runtime.session import open_hub
from settings import Settings
from tests.helpers.net import Net, free_port
from tests.helpers.paths import ROOT
from tests.helpers.processes import deixis_cmd, wait_until

pytestmark = pytest.mark.integration

CELL = "demo"
DECLARED = "services.runtime.node: declared "
#: Manifest entries no run here can make happen on cue, and why.
UNPROVOKED = {
    (
        "orchestrator",
        "query_tokens",
        "deixis/{cell}/snap/{strategy}/_action/alive/*",
    ): "asked only when a strategy stops answering get_result while its token is gone",
    # The same question about the goal's own server, when its token is known: it comes only when a
    # result poll goes unanswered, which a loaded machine sometimes provokes and a quiet one never.
    (
        "orchestrator",
        "query_tokens",
        "deixis/{cell}/snap/{strategy}/_action/alive/{instance}",
    ): "asked only when a strategy's get_result poll goes unanswered",
    (
        "task",
        "query_tokens",
        "deixis/{cell}/orchestrator/_action/alive/{instance}",
    ): "asked only when the orchestrator's get_result poll goes unanswered",
    # The ROS 2 node is the orchestrator's client only for a task a ROS user sends
    # (tests/integration/test_ros2_node.py sends one); no ROS graph runs here.
    **{
        ("ros2", role, f"deixis/{{cell}}/orchestrator/_action/{part}"): "a ROS 2 task goal"
        for role, part in (
            ("query", "send_goal"),
            ("query", "cancel_goal"),
            ("query", "get_result"),
            ("watch_tokens", "alive/{instance}"),
            ("query_tokens", "alive/*"),
            ("query_tokens", "alive/{instance}"),
        )
    },
}
#: Each process: its manifest, and its command after `deixis` (DEBUG logging is added). The
#: operator points but never speaks and the plain snap hosts only the speech strategies, so the
#: task below stays open until it is cancelled.
SERVICES = {
    "camera": ("camera", ["run", "camera", "--set", 'sim.script.steps=[{target="T1"}]']),
    "pose": ("pose", ["run", "pose"]),
    # Online correction on, so the pointer subscribes to confirmations and the orchestrator
    # publishes them (both declare those keys only when it is enabled).
    "pointer": (
        "pointer",
        [
            *("run", "pointer", "--set", 'pointer.modes=["deixis","reference"]'),
            *("--set", "pointer.online_correction.enabled=true"),
        ],
    ),
    "snap": (
        "snap",
        ["run", "snap", "--set", 'snap.strategies=["speech-object","speech-location"]'],
    ),
    "snap-reference": (
        "snap",
        "run snap --name snap-reference --set snap.variant=reference "
        "--set snap.pointer_mode=reference".split(),
    ),
    "orchestrator": (
        "orchestrator",
        ["run", "orchestrator", "--set", "pointer.online_correction.enabled=true"],
    ),
    "ros2": ("ros2", ["run", "ros2"]),
    # Any free port: the view serves its WebSocket beside the Zenoh keys it declares.
    "view": ("view", ["run", "view", "--set", "view.port=0"]),
}


@dataclass
class Run:
    name: str
    manifest: str
    args: list[str]
    log: Path

    def overrides(self) -> list[str]:
        return [self.args[i + 1] for i, a in enumerate(self.args) if a == "--set"]

    def settings(self, net: Net) -> Settings:
        return net.settings(*self.overrides())

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def declarations(self) -> list[Declared]:
        return [
            Declared.from_text(line.split(DECLARED, 1)[1])
            for line in self.text().splitlines()
            if DECLARED in line
        ]


def _start(run: Run, net: Net) -> subprocess.Popen[str]:
    with open(run.log, "w") as out:
        return subprocess.Popen(
            deixis_cmd(*run.args, "--log-level", "DEBUG"),
            cwd=ROOT,
            env=net.env,
            stdout=out,
            stderr=subprocess.STDOUT,
            text=True,
            stdin=subprocess.DEVNULL,
        )


def _stop(proc: subprocess.Popen[str], timeout: float = 15.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Net, list[Run]]]:
    """The demo cell's five services and a second snap, then each tool against them."""
    net = Net(free_port())
    logs = tmp_path_factory.mktemp("manifest")
    hub = open_hub(net.settings().zenoh)
    services = [Run(n, m, a, logs / f"{n}.log") for n, (m, a) in SERVICES.items()]
    tools: list[Run] = []
    procs = [_start(r, net) for r in services]
    try:
        for r in services:
            assert wait_until(lambda r=r: f"lifecycle: {r.name} ready" in r.text(), 90), (
                r.name + ":\n" + r.text()[-3000:]
            )

        # The workspace's followers serve its queryable once they have one (the sim's table).
        for r in (r for r in services if r.name in ("pointer", "orchestrator", "view", "ros2")):
            assert wait_until(lambda r=r: "workspace published on" in r.text(), 90), (
                r.name + ":\n" + r.text()[-3000:]
            )

        def tool(name: str, manifest: str, *args: str) -> Run:
            t = Run(name, manifest, list(args), logs / f"{name}.log")
            tools.append(t)
            return t

        health = tool("health", "health", "health", "pose", "--timeout", "20")
        say = tool("say", "say", "say", "hello there")
        for t in (health, say):
            assert _start(t, net).wait(timeout=60) == 0, t.text()[-3000:]
        # A task cancelled with Ctrl-C once the strategies work on it: the task tool and the
        # orchestrator then send every query of the action protocol.
        task = tool("task", "task", "task", "pick", "--timeout", "30")
        proc = _start(task, net)
        assert wait_until(lambda: "accepted as" in task.text(), 30), task.text()[-3000:]
        orchestrator = next(r for r in services if r.name == "orchestrator")
        assert wait_until(lambda: "/_action/alive/" in _watched(orchestrator), 20)
        assert _stop(proc, 30) == 130, task.text()[-3000:]
        out = logs / "ws.json"
        calibrate = tool(
            "calibrate", "calibrate", "calibrate", "aruco", "--samples", "3", "--out", str(out)
        )
        assert _start(calibrate, net).wait(timeout=120) == 0, calibrate.text()[-3000:]
        robot = tool(
            "calibrate-robot", "calibrate", "calibrate", "robot", "--source", "sim",
            "--out", str(logs / "robot.json"), "--set", "calibrate.robot.still_s=0.3",
        )  # fmt: skip
        assert _start(robot, net).wait(timeout=120) == 0, robot.text()[-3000:]
        time.sleep(1.0)
    finally:
        for p in reversed(procs):
            _stop(p)
        hub.close()  # type: ignore[no-untyped-call]
    yield net, services + tools


def _watched(run: Run) -> str:
    return " ".join(d.key for d in run.declarations() if d.role == "watch_tokens")


MANIFESTS = {m.service: m for m in all_manifests()}


@pytest.mark.parametrize("name", sorted(MANIFESTS))
def test_every_declared_key_is_in_the_manifest(runs: tuple[Net, list[Run]], name: str) -> None:
    net, all_runs = runs
    manifest = MANIFESTS[name]
    mine = [r for r in all_runs if r.manifest == name]
    assert mine, f"no run of {name}"
    for r in mine:
        declared = r.declarations()
        assert declared, f"{r.name} logged no declarations:\n{r.text()[-3000:]}"
        settings = r.settings(net)
        missing = [d.to_text() for d in declared if manifest.match(d, CELL, settings) is None]
        assert missing == [], f"{r.name} declared what services/.../manifest.py lacks"
        assert "manifest (services/" not in r.text()  # the node's own check agreed


@pytest.mark.parametrize("name", sorted(MANIFESTS))
def test_every_manifest_entry_was_declared(runs: tuple[Net, list[Run]], name: str) -> None:
    net, all_runs = runs
    manifest = MANIFESTS[name]
    used: set[KeyUse] = set()
    for r in (r for r in all_runs if r.manifest == name):
        settings = r.settings(net)
        used |= {u for d in r.declarations() for u in manifest.uses if u.matches(d, CELL, settings)}
    unused = [
        f"{u.role} {u.template}"
        for u in manifest.uses
        if u not in used and (name, u.role, u.template) not in UNPROVOKED
    ]
    assert unused == [], f"{name}'s manifest lists what no run declared"


def test_the_node_catches_a_key_its_manifest_lacks(
    net: Net, caplog: pytest.LogCaptureFixture
) -> None:
    """A new publisher, subscription or query not in the manifest: a warning and a count."""
    manifest = Manifest(
        "pose",
        "the pose service without its output",
        (KeyUse("subscribe", "deixis/{cell}/camera/{cam}/frame", None, Policy.LATEST, 1),),
    )

    async def main() -> Node:
        node = Node("pose", net.settings(), announce=False, manifest=manifest)
        try:
            node.subscribe_raw(keys.camera_frame(CELL, "cam0"), Policy.LATEST)
            node.publisher(keys.pose_people(CELL, "cam0"))
            node.subscribe_raw(keys.camera_frame(CELL, "cam0"), Policy.FIFO, 8)  # wrong queue
            await node.get(keys.workspace(CELL), timeout_s=0.1)
            return node
        finally:
            await node.close()

    with caplog.at_level(logging.WARNING, "services.runtime.node"):
        node = asyncio.run(main())
    assert node.metrics["manifest_mismatches"] == 3
    bad = [d for d, ok in node.declarations.items() if not ok]
    assert [(d.role, d.key) for d in bad] == [
        ("publish", "deixis/demo/pose/cam0/people"),
        ("subscribe", "deixis/demo/camera/cam0/frame"),
        ("query", "deixis/demo/workspace"),
    ]
    assert sum("not in the pose manifest" in r.getMessage() for r in caplog.records) == 3
