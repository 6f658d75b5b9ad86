"""`deixis bench [all|pipeline|pose]`: the live multi-process pipeline, measured in one run.

`all` (also plain `deixis bench`) starts camera, pose, pointer and snap as processes around a
hub in this process and reports, over one measured window after a warm-up: latency per hop
(frame -> People2D -> PointedPoint), throughput and drops per stage, time to select a stable
gesture through the real gesture-pick server, peak RSS per service, and, on the same hub once
the services have stopped, a raw Zenoh ping-pong of a payload the size of the run's Frame
message, the floor under every hop. When the pipeline's pose backend is the simulated one (no
model), the run ends with in-process inference of the shipped default model, the figure its pose
hop leaves out.
`pipeline` is the same run without snap, the floor and the model.

Every stamp compared comes from one host's clock: the frame's capture stamp (camera), the
People2D stamp (pose), the PointedPoint stamp (pointer), the SelectionResult stamp (snap) and
this process's receive times. Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import os
import statistics
import sys
import time
from typing import Any

import psutil

from lab.bench.pose import bench_overrides as pose_bench_overrides
from lab.bench.pose import bench_pose, inference_ms
from lab.bench.rss import RssSampler
from lab.bench.select import SelectProbe, script_overrides
from lab.bench.stats import (
    CounterSnapshot,
    select_summary,
    shares_of_median,
    stats,
    throughput,
)
from lab.bench.zenoh_floor import zenoh_floor
from lab.evaluate.toml_literal import override
from schemas import keys
from schemas.camera import Frame
from schemas.codec import DecodeError, decode
from schemas.jsonview import dumps
from schemas.pointer import PointedPoint
from schemas.pose import People2D
from schemas.status import ServiceStatus
from services.launch import LocalCell
from services.pose.backends import NAMES as BACKEND_NAMES
from services.pose.backends import BackendError
from services.runtime.bridge import Policy
from services.runtime.node import Node
from settings import Settings, SettingsError, load_settings

__all__ = ["run_bench", "stats"]

#: Measuring starts this long after the first PointedPoint (caches, first allocations).
WARMUP_S = 2.0
#: Services start at their own pace (imports, model load); give up on them after this.
START_TIMEOUT_S = 90.0
MODES = {"deixis": ["deixis"], "both": ["deixis", "reference"]}


def snapshot(status: ServiceStatus) -> CounterSnapshot:
    return CounterSnapshot(
        status.stamp, status.received, status.published, status.dropped, status.rejected
    )


class PipelineProbe:
    """Per-seq stamps of the three streams inside [t0, t_end], the frames' size, the statuses."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.t0 = math.inf
        self.t_end = math.inf
        self.frame_bytes: list[int] = []
        self.frame_hop_ms: list[float] = []
        self.people_stamp: dict[int, float] = {}
        self.pose_ms: list[float] = []
        self.inference_ms: list[float] = []
        self.point_stamp: dict[int, float] = {}
        self.total_ms: list[float] = []
        self.delivered_ms: list[float] = []
        self.status: dict[str, ServiceStatus] = {}
        self.base: dict[str, ServiceStatus] = {}
        self.end: dict[str, ServiceStatus] = {}
        self.first_point = asyncio.Event()

    def inside(self, stamp: float) -> bool:
        return self.t0 <= stamp <= self.t_end

    async def frames(self, node: Node, key: str) -> None:
        """Raw, to weigh each Frame message as it travelled; decoded for its stamp."""
        async for raw in node.subscribe_raw(key, Policy.FIFO, maxsize=64):
            try:
                f = decode(raw.payload, Frame, raw.encoding)
            except DecodeError:
                continue
            if self.inside(f.stamp):
                self.frame_bytes.append(len(raw.payload))
                self.frame_hop_ms.append((raw.received - f.stamp) * 1000.0)

    async def people(self, node: Node, key: str) -> None:
        async for item in node.subscribe(key, People2D, Policy.FIFO, maxsize=256):
            p = item.msg
            self.people_stamp[p.frame_seq] = p.stamp
            if self.inside(p.frame_stamp):
                self.pose_ms.append((p.stamp - p.frame_stamp) * 1000.0)
                self.inference_ms.append(p.inference_ms)

    async def points(self, node: Node, key: str) -> None:
        """One PointedPoint per frame: the first hand's key (the other hand's follows at once)."""
        async for item in node.subscribe(key, PointedPoint, Policy.FIFO, maxsize=256):
            pt = item.msg
            self.first_point.set()
            if not self.inside(pt.frame_stamp):
                continue
            self.total_ms.append((pt.stamp - pt.frame_stamp) * 1000.0)
            self.delivered_ms.append((item.received - pt.frame_stamp) * 1000.0)
            self.point_stamp[pt.frame_seq] = pt.stamp

    def pointer_hop_ms(self) -> list[float]:
        """People2D stamp -> PointedPoint stamp, paired by frame at the end: the two streams
        reach this process independently, so a People2D may arrive after its point."""
        return [
            (stamp - self.people_stamp[seq]) * 1000.0
            for seq, stamp in self.point_stamp.items()
            if seq in self.people_stamp
        ]

    async def statuses(self, node: Node, key: str) -> None:
        async for item in node.subscribe(key, ServiceStatus, Policy.FIFO):
            self.status[item.msg.service] = item.msg

    def mark_start(self) -> None:
        self.base = dict(self.status)

    def mark_end(self) -> None:
        self.end = dict(self.status)

    def throughput(self) -> dict[str, Any]:
        s = self.settings
        cam, prefix = s.camera.id, keys.cell_prefix(s.cell)
        stages = {
            "camera": (None, keys.camera_frame(s.cell, cam)),
            "pose": (keys.camera_frame(s.cell, cam), keys.pose_people(s.cell, cam)),
            "pointer": (
                keys.pose_people(s.cell, cam),
                keys.pointer_hand(s.cell, cam, s.pointer.hands[0]),
            ),
        }
        out: dict[str, Any] = {}
        for name, (input_key, output_key) in stages.items():
            end = self.end.get(name)
            if end is None:
                out[name] = None
                continue
            base = self.base.get(name)
            out[name] = throughput(
                snapshot(end),
                snapshot(base) if base else None,
                input_key=input_key,
                output_key=output_key,
                prefix=prefix,
            )
        return out

    def latency(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "camera_to_observer_frame": stats(self.frame_hop_ms),
            "frame_to_people": stats(self.pose_ms),
            "people_to_point": stats(self.pointer_hop_ms()),
            "frame_to_point": stats(self.total_ms),
            "frame_to_point_delivered": stats(self.delivered_ms),
            "pose_inference": stats(self.inference_ms),
            "pointer_work": None,
        }
        ptr = self.end.get("pointer") or self.status.get("pointer")
        if ptr is not None and "pointer_ms_p50" in ptr.metrics:
            out["pointer_work"] = {
                "median": round(ptr.metrics["pointer_ms_p50"], 3),
                "p99": round(ptr.metrics.get("pointer_ms_p99", 0.0), 3),
            }
        return out


class BenchFailed(RuntimeError):
    """A service died before or while the benchmark measured it: no figures to report."""


def bench_overrides(args: argparse.Namespace) -> list[str]:
    """The user's --set list, then the pose backend and the pointer modes asked for."""
    extra = []
    if args.pose_backend is not None:
        if args.pose_backend not in BACKEND_NAMES:
            raise SettingsError(
                f"--pose-backend: unknown {args.pose_backend!r}; choose one of "
                f"{', '.join(BACKEND_NAMES)} (it sets pose.backend)"
            )
        extra.append(f"pose.backend={args.pose_backend}")
    if args.modes is not None:
        extra.append(override("pointer.modes", MODES[args.modes]))
    if getattr(args, "decision", None) is not None:
        extra.append(override("snap.decision", args.decision))
    return [*args.overrides, *extra]


def _check_alive(cell: LocalCell) -> None:
    dead = {n: c.exit_code for n, c in cell.children.items() if c.exit_code is not None}
    if dead:
        raise BenchFailed(f"services exited during the run, exit codes {dead}")


async def _started(cell: LocalCell, first: asyncio.Event, timeout_s: float) -> bool:
    """Until the first PointedPoint (True), a service exits (BenchFailed) or the timeout."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while not first.is_set() and loop.time() < deadline:
        _check_alive(cell)
        try:
            await asyncio.wait_for(first.wait(), 0.25)
        except TimeoutError:
            pass
    return first.is_set()


def _load() -> float | None:
    try:
        return round(float(psutil.getloadavg()[0]), 2)
    except (OSError, AttributeError):
        return None


async def bench_run(
    settings: Settings, args: argparse.Namespace, *, select: bool, floor: bool
) -> dict[str, Any]:
    overrides = bench_overrides(args)
    if select:
        overrides += script_overrides(load_settings(args.cell, overrides), args.hold)
    s = load_settings(args.cell, overrides)
    cell = LocalCell(s, args.cell, overrides, args.log_level, echo=False)
    cell.open_hub()
    try:
        node = Node("bench", s, announce=False)
        try:
            return await _bench(s, args, cell, node, overrides, select=select, floor=floor)
        finally:
            await node.close()
    finally:
        cell.close_hub()


async def _bench(
    s: Settings,
    args: argparse.Namespace,
    cell: LocalCell,
    node: Node,
    overrides: list[str],
    *,
    select: bool,
    floor: bool,
) -> dict[str, Any]:
    """Start, warm up, measure, stop; then the floor on the same hub; the report."""
    load_start = _load()
    probe = PipelineProbe(s)
    cam = s.camera.id
    tasks = [
        asyncio.create_task(probe.frames(node, keys.camera_frame(s.cell, cam))),
        asyncio.create_task(probe.people(node, keys.pose_people(s.cell, cam))),
        asyncio.create_task(probe.statuses(node, keys.status_all(s.cell))),
        asyncio.create_task(probe.points(node, keys.pointer_hand(s.cell, cam, s.pointer.hands[0]))),
    ]
    selector = SelectProbe(s, node, args.hold) if select else None
    if selector is not None:
        tasks.append(asyncio.create_task(selector.watch()))
    rss = RssSampler(cell)
    notes: list[str] = []
    await cell.start(["camera", "pose", "pointer"] + (["snap"] if select else []))
    tasks.append(asyncio.create_task(rss.run()))
    try:
        if not await _started(cell, probe.first_point, START_TIMEOUT_S):
            notes.append(f"no PointedPoint within {START_TIMEOUT_S:.0f} s of the start")
        if selector is not None and not await selector.wait_server(START_TIMEOUT_S):
            notes.append("the gesture-pick server did not come up")
        await asyncio.sleep(WARMUP_S)
        _check_alive(cell)
        probe.t0 = time.time()
        probe.mark_start()
        probe.t_end = probe.t0 + args.seconds
        if selector is not None:
            selector.t0, selector.t_end = probe.t0, probe.t_end
        await asyncio.sleep(args.seconds)
        probe.mark_end()
        if selector is not None:
            await selector.drain()
        _check_alive(cell)
    finally:
        await cell.stop()
        await asyncio.sleep(0.2)
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
    frame_bytes = int(statistics.median(probe.frame_bytes)) if probe.frame_bytes else None
    report: dict[str, Any] = {
        "bench": "all" if select else "pipeline",
        "seconds": args.seconds,
        "seed": s.sim.seed,
        "pose_backend": s.pose.backend,
        "pointer_modes": list(s.pointer.modes),
        "frame_bytes": frame_bytes,
        "latency_ms": probe.latency(),
    }
    lat = report["latency_ms"]
    report["hop_share_of_median"] = shares_of_median(
        {
            "frame_to_people": lat["frame_to_people"]["median"],
            "people_to_point": lat["people_to_point"]["median"],
        }
    )
    report["throughput"] = probe.throughput()
    if selector is not None:
        report["time_to_select"] = {
            "measured": "from the capture stamp of a gesture's first frame whose SimTruth phase "
            "is holding (the goal's `since`) to the SelectionResult stamp (decided_s) and to its "
            "arrival here (delivered_s)",
            "strategy": "gesture-pick",
            "decision": s.snap.decision,
            "hold_s": args.hold,
            **select_summary(
                sorted(selector.selections, key=lambda x: x.gesture), s.snap.window, s.camera.fps
            ),
        }
    report["peak_rss_bytes"] = dict(sorted(rss.peak.items()))
    if floor:
        if frame_bytes is None:
            report["zenoh_floor"] = {"error": "no Frame was received, so no payload size"}
        else:
            floor_report = await zenoh_floor(args.cell, overrides, frame_bytes, args.pings)
            report["zenoh_floor"] = {
                "measured": "ping-pong between two peer processes over this hub, after the "
                "services stopped; one_way_ms = rtt / 2",
                **floor_report,
            }
    report["machine"] = {
        "cpus": os.cpu_count(),
        "load_1m_start": load_start,
        "load_1m_end": _load(),
    }
    report["exit_codes"] = {n: c.exit_code for n, c in cell.children.items()}
    if notes:
        report["notes"] = notes
    return report


def model_inference(args: argparse.Namespace, overrides: list[str]) -> dict[str, Any] | None:
    """In-process inference of the pose model a model-free pipeline stood in for.

    With the simulated pose backend the People2D hop has no model in it; this is the figure to
    add to it, measured as `deixis bench pose` does (the shipped default model at 640x480, after
    the run).
    """
    if args.model_runs == 0:
        return None
    measured = load_settings(
        args.cell, pose_bench_overrides(load_settings(args.cell, overrides), overrides)
    )
    times, name, size = inference_ms(measured, args.model_runs)
    return {"backend": name, "input": list(size) if size else None, **stats(times)}


def _ms(st: dict[str, Any] | None, key: str) -> str:
    value = None if st is None else st.get(key)
    return f"{value:9.2f}" if isinstance(value, int | float) else f"{'-':>9s}"


def human(report: dict[str, Any]) -> str:
    """The report as tables for a terminal."""
    machine = report["machine"]
    lines = [
        f"deixis bench {report['bench']}: {report['seconds']:g} s measured, seed {report['seed']}, "
        f"pose {report['pose_backend']}, pointer modes {', '.join(report['pointer_modes'])}; "
        f"{machine['cpus']} CPUs, load {machine['load_1m_start']} -> {machine['load_1m_end']}",
        "",
        f"{'latency (ms)':34s}{'median':>9s}{'p99':>9s}{'n':>7s}",
    ]
    names = {
        "camera_to_observer_frame": "capture -> Frame here",
        "frame_to_people": "capture -> People2D (pose hop)",
        "people_to_point": "People2D -> PointedPoint",
        "frame_to_point": "capture -> PointedPoint",
        "frame_to_point_delivered": "capture -> PointedPoint here",
        "pose_inference": "pose inference",
        "pointer_work": "pointer work per frame",
    }
    for key, label in names.items():
        st = report["latency_ms"].get(key)
        n = st.get("n", "") if st else ""
        lines.append(f"  {label:32s}{_ms(st, 'median')}{_ms(st, 'p99')}{n!s:>7s}")
    floor = report.get("zenoh_floor")
    if floor is not None:
        if "error" in floor:
            lines.append(f"  zenoh floor: {floor['error']}")
        else:
            size = floor["payload_bytes"]
            for key, label in (("rtt_ms", "round trip"), ("one_way_ms", "one way")):
                st = floor[key]
                lines.append(
                    f"  {'zenoh ' + label + f' {size} B':32s}{_ms(st, 'median')}"
                    f"{_ms(st, 'p99')}{st['n']!s:>7s}"
                )
    model = report.get("pose_model_inference_ms")
    if model is not None:
        lines.append(
            f"  {'model inference (' + model['backend'] + ')':32s}{_ms(model, 'median')}"
            f"{_ms(model, 'p99')}{model['n']!s:>7s}"
        )
    lines += ["", f"{'throughput':20s}{'received':>10s}{'processed':>10s}{'rate Hz':>9s}  dropped"]
    for name, st in report["throughput"].items():
        if st is None:
            lines.append(f"  {name:18s} no status")
            continue
        by = ", ".join(f"{k} {v}" for k, v in st["dropped_by"].items())
        rate = st["rate_hz"]
        lines.append(
            f"  {name:18s}{st.get('received', '-')!s:>10s}{st['processed']!s:>10s}"
            f"{(f'{rate:.1f}' if rate is not None else '-'):>9s}  {st['dropped']}"
            + (f" ({by})" if by else "")
        )
    sel = report.get("time_to_select")
    if sel is not None:
        lines += [
            "",
            f"time to select ({sel['strategy']}, snap.decision {sel.get('decision', '-')}, "
            f"from the holding onset): {sel['selected']} of "
            f"{sel['gestures']} gestures selected, {sel['correct']} correct"
            + (f", not selected {sel['not_selected']}" if sel["not_selected"] else ""),
        ]
        for key, label in (("decided_s", "decided (s)"), ("delivered_s", "delivered here (s)")):
            st = sel[key]
            lines.append(f"  {label:32s}{_ms(st, 'median')}{_ms(st, 'p99')}{st['n']!s:>7s}")
        lines.append(f"  least possible: {sel['window_floor_s']} s (N points at the camera rate)")
    lines += ["", "peak RSS (MiB)"]
    for name, value in report["peak_rss_bytes"].items():
        lines.append(f"  {name:18s}{value / 2**20:9.1f}")
    for note in report.get("notes", []):
        lines.append(f"note: {note}")
    return "\n".join(lines)


def run_bench(settings: Settings, args: argparse.Namespace) -> int:
    which = args.bench or "all"
    if which == "pose":
        try:
            report = bench_pose(settings, args)
        except BackendError as exc:  # an unknown backend, a missing or unloadable model
            print(f"deixis bench pose: {exc}", file=sys.stderr)
            return 3
        print(dumps(report) if args.json else "\n".join(f"{k}: {v}" for k, v in report.items()))
        return 0
    if which not in ("all", "pipeline"):
        print(f"deixis bench: unknown benchmark {which}", file=sys.stderr)
        return 2
    try:
        report = asyncio.run(bench_run(settings, args, select=which == "all", floor=which == "all"))
    except BenchFailed as exc:
        print(f"deixis bench: {exc}", file=sys.stderr)
        return 1
    if which == "all" and report["pose_backend"] == "simulated":
        try:
            report["pose_model_inference_ms"] = model_inference(args, bench_overrides(args))
        except BackendError as exc:
            print(f"deixis bench: the in-process pose model: {exc}", file=sys.stderr)
            return 3
    print(dumps(report) if args.json else human(report), flush=True)
    failed = {n: c for n, c in report["exit_codes"].items() if c != 0}
    if failed:
        print(f"deixis bench: services exited uncleanly: {failed}", file=sys.stderr)
        return 1
    return 0
