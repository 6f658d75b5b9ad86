"""The pose service: latest frame in, People2D out, paired to the frame by camera id and seq.

Frames are taken latest-only, so a slow model skips frames (counted) instead of falling behind.
Every backend's persons go through the tracker, which sets `track_id` (a backend's own ids, such
as the simulated operator's, are replaced), so ids behave the same whatever the backend.
"""

from __future__ import annotations

import asyncio
import logging
import time

from schemas import keys
from schemas.camera import Frame
from schemas.pose import LAYOUTS, People2D
from schemas.sim import SimTruth
from services.pose.backends import BackendError, check_pose_settings, make_backend
from services.pose.tracker import Tracker
from services.runtime.bridge import Policy
from services.runtime.images import ImageError, color_array
from services.runtime.lifecycle import ServiceFatal
from services.runtime.meters import Window
from services.runtime.node import Node
from services.runtime.pairing import SeqRing

log = logging.getLogger(__name__)

TRUTH_WAIT_S = 0.25


async def main(node: Node) -> None:
    s = node.settings
    cam = s.camera.id
    check_pose_settings(s)  # a bad [pose.<backend>] table stops with exit 2, naming the field
    try:
        # Loading a model takes a moment: keep the loop (status, liveliness) responsive.
        backend = await asyncio.to_thread(make_backend, s)
    except BackendError as exc:
        raise ServiceFatal(str(exc)) from exc
    log.info("pose backend: %s", backend.describe())
    tracker = Tracker(s.pose.tracker, LAYOUTS[backend.layout]) if s.pose.tracker.enabled else None
    frame_key = keys.camera_frame(s.cell, cam)
    frames = node.subscribe(frame_key, Frame, Policy.LATEST)
    publisher = node.publisher(keys.pose_people(s.cell, cam))
    truths: SeqRing[SimTruth] = SeqRing(90)
    tasks = []
    if backend.needs_truth:
        tasks.append(asyncio.create_task(_collect_truth(node, cam, truths)))
    fps = node.rate_meter("fps")
    inference = Window()
    processed = 0
    try:
        async for item in frames:
            frame = item.msg
            if frame.camera_id != cam:
                node.reject_kind(item.key, "wrong_camera", f"frame of {frame.camera_id!r}")
                continue
            try:
                rgb = color_array(frame.color)
            except ImageError as exc:
                node.reject_kind(item.key, exc.kind, exc.detail)
                continue
            truth = None
            if backend.needs_truth:
                truth = await truths.wait_for(frame.seq, TRUTH_WAIT_S)
                if truth is None:
                    node.drop(item.key)
                    node.counters.dropped["no_truth"] += 1
                    continue
            t0 = time.perf_counter()
            try:
                if backend.needs_truth:
                    people = backend.infer(rgb, truth)
                else:
                    people = await asyncio.to_thread(backend.infer, rgb, truth)
            except BackendError as exc:  # this frame only; the model loaded and ran before
                node.reject_kind(item.key, "inference_failed", str(exc))
                continue
            ms = (time.perf_counter() - t0) * 1000.0
            if tracker is not None:
                people = tracker.update(people)
            publisher.put(
                People2D(
                    camera_id=cam,
                    frame_seq=frame.seq,
                    frame_stamp=frame.stamp,
                    stamp=time.time(),
                    width=frame.info.width,
                    height=frame.info.height,
                    layout=backend.layout,
                    backend=backend.name,
                    inference_ms=ms,
                    people=people,
                )
            )
            processed += 1
            fps.tick()
            inference.add(ms)
            node.metrics.update(
                inference_ms_p50=inference.percentile(50),
                inference_ms_p99=inference.percentile(99),
                processed=processed,
                dropped_frames=node.counters.dropped.get(frame_key, 0),
                rejected_frames=node.counters.rejected.get(frame_key, 0),
                people=len(people),
                latency_ms=(time.time() - frame.stamp) * 1000.0,
            )
    finally:
        for task in tasks:
            task.cancel()


async def _collect_truth(node: Node, cam: str, ring: SeqRing[SimTruth]) -> None:
    s = node.settings
    async for item in node.subscribe(keys.sim_truth(s.cell, cam), SimTruth, Policy.FIFO, 64):
        ring.put(item.msg.frame_seq, item.msg)
