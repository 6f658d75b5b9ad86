"""`deixis up`: the cell's services as separate OS processes around a local Zenoh hub.

The hub is a router-mode session in this process, listening on `zenoh.hub`; services and other
commands (`deixis echo`, a plain zenoh-python session) connect to that endpoint, so nothing but
loopback is used and no router binary is needed.

It supervises: a service that dies is restarted with backoff (0.5 s doubling to 8 s), and one
that cannot start (exit 2 or 3, or dying right at each start) stops the cell with a non-zero
exit, unless `--keep-going` runs the rest without it.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import os
import signal
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from cli.args import positive
from cli.record_cmd import bad_arguments
from cli.task_judge import TaskJudge, watch_tasks
from cli.truth_errors import TruthErrors
from cli.view_extra import missing_view
from schemas import keys
from schemas.base import Hand
from schemas.jsonview import dumps
from schemas.pointer import PointedPoint
from schemas.pose import People2D
from schemas.sim import SimTruth
from schemas.workspace import Workspace
from services.launch import Child, LocalCell, die_with_parent
from services.recorder.child import READY_TEXT, record_command
from services.runtime.bridge import Policy
from services.runtime.node import Node
from settings import Settings

log = logging.getLogger("deixis.up")
#: How long `--record` waits for the recorder to subscribe, and for it to finish its file.
RECORDER_START_S = 20.0
RECORDER_STOP_S = 60.0


class PoseSummary:
    """What the pose service put out, as `up --json` reports it: which backend, how many frames,
    the median number of persons per frame, and the inference time per frame."""

    def __init__(self, configured: str) -> None:
        self.backends: defaultdict[str, int] = defaultdict(int)
        self.configured = configured
        self.persons: list[int] = []
        self.inference_ms: list[float] = []

    def add(self, people: People2D) -> None:
        self.backends[people.backend] += 1
        self.persons.append(len(people.people))
        self.inference_ms.append(people.inference_ms)

    def summary(self) -> dict[str, Any]:
        backend = max(self.backends, key=self.backends.__getitem__, default=self.configured)
        ms = np.array(self.inference_ms, dtype=float)
        return {
            "backend": backend,
            "frames": len(self.persons),
            "persons_median": float(np.median(self.persons)) if self.persons else None,
            "inference_ms": {
                "median": float(np.median(ms)) if ms.size else None,
                "p99": float(np.percentile(ms, 99)) if ms.size else None,
            },
        }


class UpRun:
    """One `up` session: hub, children, observation, summary."""

    def __init__(self, settings: Settings, args: argparse.Namespace) -> None:
        self.settings = settings
        self.args = args
        self.cell = LocalCell(
            settings,
            args.cell,
            args.overrides,
            args.log_level,
            echo=not (args.quiet or args.json),
            supervise=True,
            on_give_up=self._gave_up,
        )
        self.stop = asyncio.Event()
        self.cannot_start: list[str] = []
        self.counts: defaultdict[str, int] = defaultdict(int)
        self.errors = TruthErrors()
        # With several pointer.modes, each mode's own stream is scored on the same frames too.
        self.mode_errors: dict[str, TruthErrors] = (
            {m: TruthErrors() for m in settings.pointer.modes}
            if len(settings.pointer.modes) > 1
            else {}
        )
        self.tasks = TaskJudge(settings.sim)
        self.pose = PoseSummary(settings.pose.backend)
        self.latest: dict[str, tuple[float, PointedPoint]] = {}
        self.last_truth: SimTruth | None = None
        self.started = time.monotonic()
        self.workspace: dict[str, Any] | None = None
        self.recorder: asyncio.subprocess.Process | None = None
        self._recorder_pump: asyncio.Task[None] | None = None
        self.recording: dict[str, Any] | None = None

    def _gave_up(self, child: Child, why: str) -> None:
        self.cannot_start.append(child.name)
        if self.args.keep_going:
            print(f"deixis up: running on without {child.name} (--keep-going)", file=sys.stderr)
        else:
            print(
                f"deixis up: stopping the cell: {child.name} cannot start ({why}); "
                "--keep-going runs the rest without it",
                file=sys.stderr,
                flush=True,
            )
            self.stop.set()

    def _count(self, sample: zenoh.Sample) -> None:
        self.counts[str(sample.key_expr)] += 1  # Zenoh thread; a dict increment is GIL-safe

    async def run(self) -> int:
        s = self.settings
        hub = self.cell.open_hub() if self.cell.needs_hub else None
        node = Node("up", s, announce=False)
        counter = (hub or node.session).declare_subscriber(
            f"{keys.cell_prefix(s.cell)}/**", self._count
        )
        tasks = [
            asyncio.create_task(self._watch_truth(node)),
            asyncio.create_task(watch_tasks(node, self.tasks)),
            asyncio.create_task(self._watch_people(node)),
        ] + [
            asyncio.create_task(self._watch_points(node, key))
            for key in keys.pointer_hands(s.cell, s.camera.id)
        ]
        tasks += [
            asyncio.create_task(self._watch_mode_points(node, mode, hand))
            for mode in self.mode_errors
            for hand in ("left", "right")
        ]
        stop = self.stop
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        if self.args.seconds is not None:
            loop.call_later(self.args.seconds, stop.set)
        if self.args.record is not None and not await self._start_recorder():
            await self._stop_recorder()
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            await node.close()
            counter.undeclare()  # type: ignore[no-untyped-call]
            self.cell.close_hub()
            return 1
        await self.cell.start(list(s.services))
        print(
            f"deixis up: cell {s.cell}, services {', '.join(s.services) or '(none)'}; "
            + (f"hub {s.zenoh.hub}" if hub is not None else f"router {s.zenoh.connect}")
            + (
                f"; stopping after {self.args.seconds:g} s"
                if self.args.seconds
                else "; Ctrl-C stops"
            ),
            file=sys.stderr,
            flush=True,
        )
        progress = asyncio.create_task(self._progress(stop))
        await stop.wait()
        progress.cancel()
        self.workspace = await self._workspace_in_use(node)
        await self.cell.stop()
        await self._stop_recorder()
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, progress, return_exceptions=True)
        await node.close()
        counter.undeclare()  # type: ignore[no-untyped-call]
        self.cell.close_hub()
        summary = self.summary()
        if self.args.json:
            print(dumps(summary), flush=True)
        else:
            print(self.human(summary), flush=True)
        recorded = self.recording is None or self.recording.get("exit_code") == 0
        if self.cannot_start and not self.args.keep_going:
            return 1
        return 0 if self.cell.all_exited_cleanly(self.args.keep_going) and recorded else 1

    async def _start_recorder(self) -> bool:
        """`deixis record FILE` as a child process (its own GIL and writer thread), started and
        subscribed before the services so it sees their first samples."""
        cmd = record_command(
            self.args.record, self.args.cell, self.args.overrides, self.args.log_level
        )
        self.recorder = await asyncio.create_subprocess_exec(
            *cmd,
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE,
            stdin=asyncio.subprocess.DEVNULL,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
            start_new_session=True,  # Ctrl-C reaches us; we stop it after the services
            preexec_fn=die_with_parent if sys.platform == "linux" else None,
        )
        ready = asyncio.Event()
        self._recorder_pump = asyncio.create_task(self._pump_recorder(ready))
        waiter = asyncio.create_task(ready.wait())
        exited = asyncio.create_task(self.recorder.wait())
        await asyncio.wait(
            {waiter, exited}, timeout=RECORDER_START_S, return_when=asyncio.FIRST_COMPLETED
        )
        waiter.cancel()
        exited.cancel()
        if not ready.is_set():
            print(f"deixis up: the recorder did not start ({self.args.record})", file=sys.stderr)
            return False
        return True

    async def _pump_recorder(self, ready: asyncio.Event) -> None:
        assert self.recorder is not None and self.recorder.stderr is not None
        async for raw in self.recorder.stderr:
            line = raw.decode(errors="replace").rstrip()
            if line.startswith(READY_TEXT):
                ready.set()
            if (
                not (self.args.quiet or self.args.json)
                or " ERROR " in line
                or "deixis record: " in line
            ):
                print(f"[record] {line}", file=sys.stderr, flush=True)

    async def _stop_recorder(self) -> None:
        """SIGINT the recorder once the services stopped; it finishes the file and reports."""
        proc = self.recorder
        if proc is None:
            return
        if proc.returncode is None:
            proc.send_signal(signal.SIGINT)
        assert proc.stdout is not None
        try:
            out = await asyncio.wait_for(proc.stdout.read(), RECORDER_STOP_S)
            code = await asyncio.wait_for(proc.wait(), RECORDER_STOP_S)
        except TimeoutError:
            print("deixis up: the recorder did not finish in time; killing it", file=sys.stderr)
            proc.kill()
            out, code = b"", await proc.wait()
        if self._recorder_pump is not None:
            await asyncio.gather(self._recorder_pump, return_exceptions=True)
        lines = [line for line in out.decode(errors="replace").splitlines() if line.strip()]
        report: dict[str, Any] = {"file": self.args.record, "exit_code": code}
        if lines:
            try:
                found = json.loads(lines[-1])
            except ValueError:
                found = {}
            for name in ("messages", "payload_mb", "file_mb", "dropped", "queue_max", "error"):
                if name in found:
                    report[name] = found[name]
        self.recording = report

    async def _workspace_in_use(self, node: Node) -> dict[str, Any] | None:
        """The workspace the services answer with (source: sim, cell, aruco, web, file)."""
        if "pointer" not in self.settings.services:
            return None
        msg = await node.get_message(keys.workspace(self.settings.cell), Workspace, timeout_s=1.0)
        if msg is None:
            return None
        return {"source": msg.source, "camera_id": msg.camera_id, "stamp": msg.stamp}

    async def _watch_points(self, node: Node, key: str) -> None:
        async for item in node.subscribe(key, PointedPoint, Policy.FIFO, maxsize=4096):
            self.errors.add_point(item.msg)
            if item.msg.valid:
                self.latest[item.msg.hand] = (time.monotonic(), item.msg)

    async def _watch_mode_points(self, node: Node, mode: str, hand: Hand) -> None:
        key = keys.pointer_hand_mode(self.settings.cell, self.settings.camera.id, hand, mode)
        async for item in node.subscribe(key, PointedPoint, Policy.FIFO, maxsize=4096):
            self.mode_errors[mode].add_point(item.msg)

    async def _watch_people(self, node: Node) -> None:
        key = keys.pose_people(self.settings.cell, self.settings.camera.id)
        async for item in node.subscribe(key, People2D, Policy.FIFO, maxsize=4096):
            self.pose.add(item.msg)

    async def _watch_truth(self, node: Node) -> None:
        key = keys.sim_truth(self.settings.cell, self.settings.camera.id)
        async for item in node.subscribe(key, SimTruth, Policy.FIFO, maxsize=4096):
            self.errors.add_truth(item.msg)
            for errors in self.mode_errors.values():
                errors.add_truth(item.msg)
            self.tasks.add_truth(item.msg)
            self.last_truth = item.msg

    async def _progress(self, stop: asyncio.Event) -> None:
        if self.args.quiet or self.args.json:
            return
        while not stop.is_set():
            await asyncio.sleep(2.0)
            now = time.monotonic()
            hands = self.errors.summary()
            parts = [f"{now - self.started:5.1f}s"]
            truth = self.last_truth
            if truth is not None and truth.aimed_target and truth.phase == "holding":
                parts.append(f"operator aims at {truth.aimed_target} with the {truth.hand} hand")
            for hand, st in hands.items():
                seen = self.latest.get(hand)
                if seen is not None and now - seen[0] < 1.0 and seen[1].point_workplane:
                    p = seen[1].point_workplane
                    parts.append(f"{hand} hand points at table ({p.x:+.3f}, {p.y:+.3f}) m")
                elif st["published"]:
                    parts.append(f"{hand} hand not pointing")
                err = st["mean_error_m"]
                if err is not None:
                    parts[-1] += f" [mean error so far {err * 100:.1f} cm, n={st['evaluated']}]"
            print("deixis up: " + "; ".join(parts), file=sys.stderr, flush=True)

    def summary(self) -> dict[str, Any]:
        return {
            "services": {
                name: {
                    "pid": c.proc.pid,
                    "exit_code": c.exit_code,
                    "restarts": c.restarts.count,
                    "cannot_start": c.gave_up or None,
                }
                for name, c in self.cell.children.items()
            },
            "messages": dict(sorted(self.counts.items())),
            "pointer": self.errors.summary(),
            **(
                {"pointer_modes": {m: e.summary() for m, e in self.mode_errors.items()}}
                if self.mode_errors
                else {}
            ),
            "workspace": self.workspace,
            "pose": self.pose.summary(),
            "tasks": self.tasks.summary(),
            "seconds": round(time.monotonic() - self.started, 2),
            **({"record": self.recording} if self.recording is not None else {}),
        }

    @staticmethod
    def human(summary: dict[str, Any]) -> str:
        lines = ["deixis up summary:"]
        for name, st in summary["services"].items():
            lines.append(
                f"  {name:10s} pid {st['pid']:7d} exit {st['exit_code']}"
                + (f", restarted {st['restarts']}x" if st["restarts"] else "")
                + (f", cannot start: {st['cannot_start']}" if st["cannot_start"] else "")
            )
        for hand, st in summary["pointer"].items():
            if st["mean_error_m"] is not None:
                lines.append(
                    f"  {hand} hand: {st['samples']} valid points, error vs truth mean "
                    f"{st['mean_error_m'] * 100:.2f} cm, median {st['median_error_m'] * 100:.2f} cm"
                )
        for t in summary.get("tasks", []):
            took = t["time_to_select_s"]
            lines.append(
                f"  task {t['task']:5s} {t['status']:9s} {t['target'] or '-':12s} by "
                f"{t['strategy'] or '-':15s} correct {t['correct']}"
                + (f", selected in {took:.2f} s" if took is not None else f" ({t['reason']})")
            )
        return "\n".join(lines)


def run_up(settings: Settings, args: argparse.Namespace) -> int:
    if args.record is not None:
        if missing_view("deixis up --record"):
            return 2
        wrong = bad_arguments(Path(args.record), [])
        if wrong is not None:
            print(f"deixis up: --record: {wrong}", file=sys.stderr)
            return 2
    return asyncio.run(UpRun(settings, args).run())


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seconds", type=positive, default=None, help="stop after this long")
    p.add_argument("--json", action="store_true", help="print a JSON summary as the last line")
    p.add_argument("--quiet", action="store_true", help="no periodic progress lines")
    p.add_argument(
        "--record",
        metavar="FILE.mcap",
        default=None,
        help="record every key of the cell to FILE.mcap meanwhile (as deixis record)",
    )
    p.add_argument(
        "--keep-going",
        action="store_true",
        help="run on without a service that cannot start (default: stop the cell, exit 1)",
    )


run = run_up
