"""`deixis bench view`: what `deixis view` with one subscribed viewer costs the pipeline.

One session: camera, pose and pointer run throughout; the measured windows alternate without
the view and with it (a `view` process plus one Foxglove client here, subscribed to every
topic and reading everything it is sent), `--rounds` times, so drift over the run (load, the
scripted session) falls on both sides alike. Each window's capture -> PointedPoint latency is
the pointer's stamp minus the frame's capture stamp, one point per frame (the first hand's),
as `deixis bench` measures it. Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import socket
import time
from collections import Counter
from typing import Any

from lab.bench.live import START_TIMEOUT_S, WARMUP_S, BenchFailed, _started
from lab.bench.live import bench_overrides as pipeline_overrides
from lab.bench.stats import stats
from lab.view.client import FoxgloveClient
from schemas import keys
from schemas.pointer import PointedPoint
from schemas.status import ServiceStatus
from services.launch import LocalCell
from services.runtime.bridge import Policy
from services.runtime.node import Node
from services.view.channels import topics
from settings import Settings, load_settings

#: After the view starts: until the client has a scene and a colour image, then this long more.
VIEW_WARMUP_S = 2.0
STOP_S = 5.0


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Latencies:
    """capture -> PointedPoint (stamp) per frame, kept with the capture stamp."""

    def __init__(self) -> None:
        self.samples: list[tuple[float, float]] = []
        self.first = asyncio.Event()

    async def run(self, node: Node, key: str) -> None:
        async for item in node.subscribe(key, PointedPoint, Policy.FIFO, maxsize=256):
            p = item.msg
            self.first.set()
            self.samples.append((p.frame_stamp, (p.stamp - p.frame_stamp) * 1000.0))

    def between(self, t0: float, t1: float) -> list[float]:
        return [ms for stamp, ms in self.samples if t0 <= stamp <= t1]


class Viewer:
    """One Foxglove client subscribed to every topic, counting what it receives."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.client: FoxgloveClient | None = None
        self.counts: Counter[str] = Counter()
        self._task: asyncio.Task[None] | None = None

    async def open(self, cam: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while self.client is None:
            try:
                self.client = await FoxgloveClient(self.url).__aenter__()
            except OSError:
                if time.monotonic() > deadline:
                    raise BenchFailed(f"no Foxglove server at {self.url}") from None
                await asyncio.sleep(0.3)
        wanted = list(topics(cam).values())
        if not await self.client.wait_for(wanted, timeout_s):
            raise BenchFailed(f"the view did not advertise {wanted}")
        await self.client.subscribe(wanted)
        self._task = asyncio.create_task(self._drain())
        first = (topics(cam)["scene"], topics(cam)["color"])
        while not all(self.counts[t] for t in first):
            if time.monotonic() > deadline:
                raise BenchFailed("the view sent no scene or no colour image")
            await asyncio.sleep(0.1)

    async def _drain(self) -> None:
        assert self.client is not None
        async for m in self.client.messages():
            self.counts[m.topic] += 1

    async def close(self) -> int:
        if self._task is not None:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)
        received = 0
        if self.client is not None:
            received = self.client.bytes_received
            await self.client.__aexit__()
        return received


def _running(cell: LocalCell) -> None:
    """Every child not stopped on purpose still runs, else BenchFailed."""
    dead = {
        n: c.exit_code
        for n, c in cell.children.items()
        if c.exit_code is not None and not c.stopping
    }
    if dead:
        raise BenchFailed(f"services exited during the run, exit codes {dead}")


async def _stop_child(cell: LocalCell, label: str) -> int | None:
    child = cell.children[label]
    child.stopping = True
    if child.proc.returncode is None:
        child.proc.send_signal(signal.SIGINT)
    try:
        child.exit_code = await asyncio.wait_for(child.proc.wait(), STOP_S)
    except TimeoutError:
        child.proc.kill()
        child.exit_code = await child.proc.wait()
    return child.exit_code


async def bench_view(args: argparse.Namespace) -> dict[str, Any]:
    overrides = pipeline_overrides(args)
    port = free_port()
    overrides = [*overrides, f"view.port={port}"]
    s = load_settings(args.cell, overrides)
    cell = LocalCell(s, args.cell, overrides, args.log_level, echo=False)
    cell.open_hub()
    try:
        node = Node("bench", s, announce=False)
        try:
            return await _run(s, args, cell, node, f"ws://127.0.0.1:{port}")
        finally:
            await node.close()
    finally:
        cell.close_hub()


async def _run(
    s: Settings, args: argparse.Namespace, cell: LocalCell, node: Node, url: str
) -> dict[str, Any]:
    cam = s.camera.id
    lat = Latencies()
    views: dict[str, ServiceStatus] = {}

    async def statuses() -> None:
        async for item in node.subscribe(keys.status_all(s.cell), ServiceStatus, Policy.FIFO):
            if item.msg.service.startswith("view"):
                views[item.msg.service] = item.msg

    tasks = [
        asyncio.create_task(lat.run(node, keys.pointer_hand(s.cell, cam, s.pointer.hands[0]))),
        asyncio.create_task(statuses()),
    ]
    phases: list[dict[str, Any]] = []
    viewer_counts: Counter[str] = Counter()
    viewer_bytes = 0
    viewer_seconds = 0.0
    await cell.start(["camera", "pose", "pointer"])
    try:
        if not await _started(cell, lat.first, START_TIMEOUT_S):
            raise BenchFailed(f"no PointedPoint within {START_TIMEOUT_S:.0f} s of the start")
        await asyncio.sleep(WARMUP_S)
        for r in range(args.rounds):
            t0 = time.time()
            await asyncio.sleep(args.seconds)
            phases.append({"view": False, "round": r + 1, "t0": t0, "t1": time.time()})
            _running(cell)
            label = f"view-{r + 1}"
            await cell.start_instance(label, "view")
            viewer = Viewer(url)
            try:
                await viewer.open(cam, START_TIMEOUT_S)
                await asyncio.sleep(VIEW_WARMUP_S)
                before = Counter(viewer.counts)
                t0 = time.time()
                await asyncio.sleep(args.seconds)
                t1 = time.time()
                viewer_counts += viewer.counts - before
                viewer_seconds += t1 - t0
                phases.append({"view": True, "round": r + 1, "t0": t0, "t1": t1})
                _running(cell)
            finally:
                viewer_bytes += await viewer.close()
                code = await _stop_child(cell, label)
            phases[-1]["view_exit_code"] = code
    finally:
        await cell.stop()
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
    without = [ms for p in phases if not p["view"] for ms in lat.between(p["t0"], p["t1"])]
    with_view = [ms for p in phases if p["view"] for ms in lat.between(p["t0"], p["t1"])]
    a, b = stats(without), stats(with_view)
    diff = (
        None
        if a["median"] is None or b["median"] is None
        else round(float(b["median"]) - float(a["median"]), 3)
    )
    rate = {t: round(n / viewer_seconds, 2) for t, n in sorted(viewer_counts.items())}
    last_view = views[max(views)] if views else None
    return {
        "bench": "view",
        "measured": "capture -> PointedPoint (stamp), the first hand's point per frame, in "
        "alternating windows without and with `deixis view` + one Foxglove client subscribed "
        "to every topic",
        "seconds": args.seconds,
        "rounds": args.rounds,
        "pose_backend": s.pose.backend,
        "pointer_modes": list(s.pointer.modes),
        "frame_to_point_ms": {"without_view": a, "with_view": b},
        "median_added_ms": diff,
        "p99_added_ms": None
        if a["p99"] is None or b["p99"] is None
        else round(float(b["p99"]) - float(a["p99"]), 3),
        "phases": [
            {
                "round": p["round"],
                "view": p["view"],
                **stats(lat.between(p["t0"], p["t1"])),
                **({"view_exit_code": p["view_exit_code"]} if "view_exit_code" in p else {}),
            }
            for p in phases
        ],
        "viewer_rate_hz": rate,
        "viewer_mib": round(viewer_bytes / 2**20, 1),
        "view_status": None
        if last_view is None
        else {"dropped": last_view.dropped, "metrics": last_view.metrics},
        "exit_codes": {n: c.exit_code for n, c in cell.children.items()},
    }


def human(report: dict[str, Any]) -> str:
    f = report["frame_to_point_ms"]
    lines = [
        f"deixis bench view: {report['rounds']} x ({report['seconds']:g} s without, "
        f"{report['seconds']:g} s with the view + 1 client), pose {report['pose_backend']}",
        f"{'capture -> PointedPoint (ms)':34s}{'median':>9s}{'p99':>9s}{'n':>7s}",
    ]
    for key, label in (("without_view", "without the view"), ("with_view", "with the view")):
        st = f[key]
        med = "-" if st["median"] is None else f"{st['median']:.2f}"
        p99 = "-" if st["p99"] is None else f"{st['p99']:.2f}"
        lines.append(f"  {label:32s}{med:>9s}{p99:>9s}{st['n']!s:>7s}")
    lines.append(
        f"  median added: {report['median_added_ms']} ms, p99 added: {report['p99_added_ms']} ms"
    )
    for p in report["phases"]:
        lines.append(
            f"  round {p['round']} {'with   ' if p['view'] else 'without'}: median {p['median']} "
            f"p99 {p['p99']} n {p['n']}"
        )
    rates = ", ".join(f"{t} {hz:g}" for t, hz in report["viewer_rate_hz"].items())
    lines.append(f"viewer received (Hz): {rates}; {report['viewer_mib']} MiB")
    if report["view_status"] is not None:
        lines.append(f"view dropped: {report['view_status']['dropped']}")
    return "\n".join(lines)
