"""`deixis bench soak`: the demo cell run for a long time, watched for what grows with uptime.

The cell's services run as processes around a hub in this process, as `deixis up` runs them,
while this process sends a gesture-pick goal to snap every `--goal-every` seconds (each ends by
its own short timeout or a selection), so the action-goal history is exercised all along. Every
SAMPLE_S it reads each service's RSS (psutil, with any processes it started), split by
/proc/PID/status into private and shared-memory pages, the shared-memory segments it maps and its
open file descriptors (/proc/PID/fd), and from the service's latest ServiceStatus its
subscription queue depths, the drops it counted and its open and kept action goals. Each
`--every` seconds it prints a line per service; at the end the private RSS slope per hour (and
the whole RSS's), fitted after the warm-up, and the verdicts of lab/bench/growth.py. It exits 1
when a service's private RSS slope is above `--max-slope` MB/h, its shared-memory segments keep
being mapped, a queue depth grows, or a service died.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from typing import Any

import psutil

from lab.bench.growth import Sample, Verdict, judge
from lab.bench.live import START_TIMEOUT_S, BenchFailed
from lab.bench.rss import memory_parts
from schemas import keys
from schemas.action import SelectionFeedback, SelectionGoal, SelectionResult
from schemas.jsonview import dumps
from schemas.pointer import PointedPoint
from schemas.status import ServiceStatus
from services.launch import LocalCell
from services.runtime.actions import ActionClient
from services.runtime.bridge import Policy
from services.runtime.node import Node
from settings import Settings, load_settings

SAMPLE_S = 5.0
STRATEGY = "gesture-pick"
#: A goal's own timeout: short, so goals keep ending while new ones come.
GOAL_TIMEOUT_S = 1.0


def warmup_s(total_s: float) -> float:
    """The part of the run left out of the fits: a sixth of it, at most five minutes."""
    return min(total_s / 6.0, 300.0)


def fds(pid: int) -> int:
    try:
        return int(psutil.Process(pid).num_fds())
    except (psutil.NoSuchProcess, psutil.AccessDenied):
        return -1


def _metric_sum(status: ServiceStatus | None, prefix: str) -> int:
    if status is None:
        return 0
    return int(sum(v for k, v in status.metrics.items() if k.startswith(prefix)))


def _metric_max(status: ServiceStatus | None, prefix: str) -> int:
    if status is None:
        return 0
    return int(max((v for k, v in status.metrics.items() if k.startswith(prefix)), default=0))


class SoakProbe:
    """The latest ServiceStatus per service, the samples per service, the goals sent."""

    def __init__(self) -> None:
        self.status: dict[str, ServiceStatus] = {}
        self.samples: dict[str, list[Sample]] = {}
        self.goals_sent = 0
        self.goals_ended: dict[str, int] = {}
        self.first_point = asyncio.Event()
        self.t0 = time.monotonic()

    async def statuses(self, node: Node, key: str) -> None:
        async for item in node.subscribe(key, ServiceStatus, Policy.FIFO):
            self.status[item.msg.service] = item.msg

    async def points(self, node: Node, key: str) -> None:
        async for _ in node.subscribe(key, PointedPoint, Policy.LATEST):
            self.first_point.set()

    def sample(self, cell: LocalCell) -> None:
        t = time.monotonic() - self.t0
        for name, child in cell.children.items():
            if child.proc.returncode is not None:
                continue
            mem = memory_parts(child.proc.pid)
            if mem is None:
                continue
            st = self.status.get(name)
            m = st.metrics if st is not None else {}
            self.samples.setdefault(name, []).append(
                Sample(
                    t_s=t,
                    rss=mem.rss,
                    fds=fds(child.proc.pid),
                    queue_max=int(m.get("queue_depth_max", 0)),
                    queue_total=int(m.get("queue_depth_total", 0)),
                    dropped=sum(st.dropped.values()) if st is not None else 0,
                    goals_open=_metric_sum(st, "goals_open."),
                    goals_kept=_metric_sum(st, "goals_kept."),
                    goals_kept_most=_metric_max(st, "goals_kept."),
                    rss_shmem=mem.shmem,
                    shm_mapped=mem.shm_mapped,
                )
            )

    async def goals(
        self, client: ActionClient[SelectionResult, SelectionFeedback], every_s: float
    ) -> None:
        """A gesture-pick goal every `every_s`; each is followed to its end in its own task."""
        pending: set[asyncio.Task[None]] = set()
        try:
            while True:
                task = asyncio.create_task(self._one_goal(client))
                pending.add(task)
                task.add_done_callback(pending.discard)
                await asyncio.sleep(every_s)
        finally:
            for task in pending:
                task.cancel()

    async def _one_goal(self, client: ActionClient[SelectionResult, SelectionFeedback]) -> None:
        goal = SelectionGoal(task="pick", since=time.time(), timeout_s=GOAL_TIMEOUT_S)
        self.goals_sent += 1
        g = await client.send_goal(goal)
        await g.wait(GOAL_TIMEOUT_S + 5.0)
        state = g.status.value if g.done() else "NO_RESULT"
        self.goals_ended[state] = self.goals_ended.get(state, 0) + 1


def minute_lines(probe: SoakProbe, elapsed_s: float) -> list[str]:
    lines = [f"t={elapsed_s / 60.0:6.1f} min, goals sent {probe.goals_sent}"]
    for name, samples in sorted(probe.samples.items()):
        s = samples[-1]
        lines.append(
            f"  {name:14s} rss {s.rss / 1e6:8.1f} MB (shm {s.rss_shmem / 1e6:5.1f} of "
            f"{s.shm_mapped / 1e6:5.1f})  fds {s.fds:4d}  queue max {s.queue_max:4d} "
            f"total {s.queue_total:4d}  dropped {s.dropped:7d}  goals open {s.goals_open:3d} "
            f"kept {s.goals_kept:4d}"
        )
    return lines


def human(report: dict[str, Any]) -> str:
    lines = [
        f"deixis bench soak: {report['minutes']:g} min, warm-up {report['warmup_s']:.0f} s left "
        f"out of the fits, RSS bound {report['max_slope_mb_per_h']:g} MB/h; goals sent "
        f"{report['goals_sent']}, ended {report['goals_ended']}",
        f"{'service':14s}{'slope MB/h':>11s}{'with shm':>9s}{'peak MB':>9s}{'shm MB':>13s}"
        f"{'max queue':>10s}{'dropped':>9s}{'fds':>10s}{'goals open/kept':>17s}",
    ]
    for name, v in report["services"].items():
        slope, total = v["rss_slope_mb_per_h"], v["rss_total_slope_mb_per_h"]
        shm = f"{v['shm_mapped_mb'][0]:.0f}->{v['shm_mapped_mb'][1]:.0f}"
        lines.append(
            f"  {name:12s}{('-' if slope is None else f'{slope:.2f}'):>11s}"
            f"{('-' if total is None else f'{total:.2f}'):>9s}"
            f"{v['peak_rss_mb']:9.1f}{shm:>13s}{v['max_queue']:10d}{v['dropped']:9d}"
            f"{str(v['fds_start']) + '->' + str(v['fds_end']):>10s}"
            f"{str(v['goals_open_max']) + '/' + str(v['goals_kept_max']):>17s}"
        )
        for failure in v["failures"]:
            lines.append(f"    FAIL: {failure}")
    return "\n".join(lines)


async def soak(settings: Settings, args: argparse.Namespace) -> dict[str, Any]:
    s = load_settings(args.cell, args.overrides)
    total_s = args.minutes * 60.0
    warm = warmup_s(total_s) if args.warmup is None else min(args.warmup, total_s)
    cell = LocalCell(s, args.cell, args.overrides, args.log_level, echo=False)
    cell.open_hub()
    probe = SoakProbe()
    verdicts: dict[str, Verdict] = {}
    try:
        node = Node("bench", s, announce=False)
        tasks = [
            asyncio.create_task(probe.statuses(node, keys.status_all(s.cell))),
            asyncio.create_task(
                probe.points(node, keys.pointer_hand(s.cell, s.camera.id, s.pointer.hands[0]))
            ),
        ]
        try:
            await cell.start(list(s.services))
            loop = asyncio.get_running_loop()
            deadline = loop.time() + START_TIMEOUT_S
            while not probe.first_point.is_set():
                _check_alive(cell)
                if loop.time() > deadline:
                    raise BenchFailed(f"no PointedPoint within {START_TIMEOUT_S:.0f} s")
                await asyncio.sleep(0.25)
            if "snap" in s.services:
                client: ActionClient[SelectionResult, SelectionFeedback] = ActionClient(
                    node,
                    keys.snap_action(s.cell, STRATEGY, s.snap.variant),
                    SelectionResult,
                    SelectionFeedback,
                )
                tasks.append(asyncio.create_task(probe.goals(client, args.goal_every)))
            probe.t0 = time.monotonic()
            next_print = args.every
            while (elapsed := time.monotonic() - probe.t0) < total_s:
                _check_alive(cell)
                probe.sample(cell)
                if elapsed >= next_print:
                    next_print += args.every
                    _print_lines(minute_lines(probe, elapsed), args.json)
                await asyncio.sleep(min(SAMPLE_S, max(0.1, total_s - elapsed)))
            probe.sample(cell)
            _print_lines(minute_lines(probe, time.monotonic() - probe.t0), args.json)
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            await cell.stop()
            await node.close()
    finally:
        cell.close_hub()
    for name, samples in sorted(probe.samples.items()):
        verdicts[name] = judge(samples, warm, args.max_slope)
    exit_codes = {n: c.exit_code for n, c in cell.children.items()}
    return {
        "bench": "soak",
        "minutes": args.minutes,
        "warmup_s": warm,
        "sample_s": SAMPLE_S,
        "max_slope_mb_per_h": args.max_slope,
        "goals_sent": probe.goals_sent,
        "goals_ended": dict(sorted(probe.goals_ended.items())),
        "services": {name: v.to_json() for name, v in verdicts.items()},
        "exit_codes": exit_codes,
    }


def _print_lines(lines: list[str], to_stderr: bool) -> None:
    """The minute lines: on stdout, or on stderr when stdout carries the one JSON line."""
    print("\n".join(lines), file=sys.stderr if to_stderr else sys.stdout, flush=True)


def _check_alive(cell: LocalCell) -> None:
    dead = {n: c.exit_code for n, c in cell.children.items() if c.exit_code is not None}
    if dead:
        raise BenchFailed(f"services exited during the soak, exit codes {dead}")


def run_soak(settings: Settings, args: argparse.Namespace) -> int:
    try:
        report = asyncio.run(soak(settings, args))
    except BenchFailed as exc:
        print(f"deixis bench soak: {exc}", file=sys.stderr)
        return 1
    print(dumps(report) if args.json else human(report), flush=True)
    failed = [f"{n}: {f}" for n, v in report["services"].items() for f in v["failures"]]
    unclean = {n: c for n, c in report["exit_codes"].items() if c != 0}
    if unclean:
        failed.append(f"services exited uncleanly: {unclean}")
    for line in failed:
        print(f"deixis bench soak: {line}", file=sys.stderr)
    return 1 if failed else 0
