"""`deixis bench pose`: pose inference in this process, and frame -> People2D through services.

Both on 640x480 frames of the simulated cell. Inference is `backend.infer` alone (letterbox,
model, decode) on frames rendered beforehand. End to end is the camera's capture stamp to the
moment this process receives the People2D for that frame, through the real camera and pose
processes. The configured backend is measured; `simulated` (a test backend) becomes the shipped
default (blazepose), since a benchmark of a model-free backend says nothing.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from schemas import keys
from schemas.pose import People2D
from schemas.status import ServiceStatus
from services.launch import LocalCell
from services.pose.backends import make_backend
from services.pose.backends.onnx_session import default_threads
from services.runtime.bridge import Policy
from services.runtime.node import Node
from settings import Settings
from settings.pose import PoseSettings

log = logging.getLogger(__name__)

WIDTH, HEIGHT = 640, 480
WARMUP_RUNS = 10
WARMUP_S = 1.0  # after the first People2D
START_TIMEOUT_S = 60.0
SCENE_FRAMES = 30


def median_p99(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"median": None, "p99": None}
    arr = np.asarray(values)
    return {
        "median": round(float(np.median(arr)), 3),
        "p99": round(float(np.percentile(arr, 99)), 3),
    }


def bench_overrides(settings: Settings, overrides: list[str]) -> list[str]:
    """The --set list for the measured backend at 640x480."""
    extra = [f"camera.width={WIDTH}", f"camera.height={HEIGHT}"]
    if settings.pose.backend == "simulated":  # no model to time: the shipped default's instead
        extra.append(f"pose.backend={PoseSettings.model_fields['backend'].default}")
    return [*overrides, *extra]


def scene_frames(settings: Settings, count: int) -> list[NDArray[np.uint8]]:
    """Colour frames of the simulated cell spread over its first seconds."""
    from services.sim.cell import SimulatedCell

    cell = SimulatedCell(settings.sim, WIDTH, HEIGHT, settings.camera.fps)
    step = max(1, int(settings.camera.fps // 3))
    return [np.asarray(cell.render(i * step).color, dtype=np.uint8) for i in range(count)]


def inference_ms(settings: Settings, runs: int) -> tuple[list[float], str, tuple[int, int] | None]:
    backend = make_backend(settings)
    frames = scene_frames(settings, min(SCENE_FRAMES, max(1, runs)))
    for i in range(WARMUP_RUNS):
        backend.infer(frames[i % len(frames)])
    times = []
    for i in range(runs):
        t0 = time.perf_counter()
        backend.infer(frames[i % len(frames)])
        times.append((time.perf_counter() - t0) * 1000.0)
    return times, backend.name, backend.input_size(WIDTH, HEIGHT)


class PoseProbe:
    """People2D arrival times after the warm-up, and the services' last status. Frames are not
    subscribed here: a second 1.5 MB subscriber would load the camera it measures."""

    def __init__(self) -> None:
        self.t0 = float("inf")
        self.end_to_end_ms: list[float] = []
        self.status: dict[str, ServiceStatus] = {}
        self.exit_codes: dict[str, int | None] = {}
        self.first = asyncio.Event()

    async def people(self, node: Node, key: str) -> None:
        async for item in node.subscribe(key, People2D, Policy.FIFO, maxsize=256):
            p = item.msg
            self.first.set()
            if p.frame_stamp >= self.t0:
                self.end_to_end_ms.append((item.received - p.frame_stamp) * 1000.0)

    async def statuses(self, node: Node, key: str) -> None:
        async for item in node.subscribe(key, ServiceStatus, Policy.FIFO):
            self.status[item.msg.service] = item.msg


async def end_to_end(
    settings: Settings, args: argparse.Namespace, overrides: list[str]
) -> PoseProbe:
    cell = LocalCell(settings, args.cell, overrides, args.log_level, echo=False)
    cell.open_hub()
    node = Node("bench", settings, announce=False)
    probe = PoseProbe()
    s = settings
    tasks = [
        asyncio.create_task(probe.people(node, keys.pose_people(s.cell, s.camera.id))),
        asyncio.create_task(probe.statuses(node, keys.status_all(s.cell))),
    ]
    await cell.start(["camera", "pose"])
    try:  # services start at their own pace (imports, model load): measure once both answer
        await asyncio.wait_for(probe.first.wait(), START_TIMEOUT_S)
    except TimeoutError:
        log.warning("no People2D within %.0f s of starting the services", START_TIMEOUT_S)
    probe.t0 = time.time() + WARMUP_S
    await asyncio.sleep(WARMUP_S + args.seconds)
    await cell.stop()
    await asyncio.sleep(0.2)
    for task in tasks:
        task.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    await node.close()
    cell.close_hub()
    probe.exit_codes = {n: c.exit_code for n, c in cell.children.items()}
    return probe


def bench_pose(settings: Settings, args: argparse.Namespace) -> dict[str, Any]:
    """The issue's report: inference and end-to-end median/p99, threads, input [h, w], backend."""
    from settings import load_settings

    overrides = bench_overrides(settings, list(args.overrides))
    measured = load_settings(args.cell, overrides)
    times, name, size = inference_ms(measured, args.frames)
    probe = asyncio.run(end_to_end(measured, args, overrides))
    if any(code != 0 for code in probe.exit_codes.values()):
        print(f"deixis bench pose: services failed, exit codes {probe.exit_codes}", file=sys.stderr)
        raise SystemExit(1)
    pose, camera = probe.status.get("pose"), probe.status.get("camera")
    if pose is not None and camera is not None:
        # Context for people reading the figures; stdout keeps to the report's exact shape.
        m = pose.metrics
        print(
            f"deixis bench pose: {len(times)} in-process runs; end to end over "
            f"{len(probe.end_to_end_ms)} People2D; camera published "
            f"{int(camera.metrics.get('frames', 0))} frames, pose processed "
            f"{int(m.get('processed', 0))} ({m.get('fps', 0.0):.1f} fps) and skipped "
            f"{int(m.get('dropped_frames', 0))} stale ones; service inference p50 "
            f"{m.get('inference_ms_p50', 0.0):.1f} ms",
            file=sys.stderr,
        )
    return {
        "inference_ms": median_p99(times),
        "end_to_end_ms": median_p99(probe.end_to_end_ms),
        "threads": measured.pose.threads or default_threads(),
        "input": list(size) if size else None,
        "backend": name,
    }
