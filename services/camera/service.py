"""The camera service: a source's captures as Frame messages (and SimTruth for the simulation)."""

from __future__ import annotations

import asyncio
import logging
import time
from typing import Any

from pydantic import ValidationError

from schemas import keys
from schemas.camera import CameraInfo, Frame
from schemas.codec import encode_unchecked
from services.camera.senses_publisher import SimSession
from services.camera.sources.base import (
    Capture,
    FrameSource,
    SourceEnded,
    SourceError,
    SourceLost,
)
from services.camera.sources.faults import INJECTED, CaptureDropped, FaultySource
from services.camera.sources.synthetic import SyntheticSource, truth_message
from services.camera.table import SourceTable
from services.runtime.bridge import off_loop
from services.runtime.images import depth_image, rgb_image
from services.runtime.lifecycle import ServiceFatal
from services.runtime.node import Node, QueryIn
from settings import Settings

log = logging.getLogger(__name__)


def make_source(settings: Settings) -> FrameSource:
    cam = settings.camera
    if cam.source == "synthetic":
        return SyntheticSource(settings.sim, cam.id, cam.width, cam.height, cam.fps)
    if cam.source == "realsense":
        from services.camera.sources.realsense import RealSenseSource

        rs = cam.realsense
        return RealSenseSource(
            cam.width,
            cam.height,
            cam.fps,
            rs.serial,
            cam.id,
            rs.reconnect_initial_s,
            rs.reconnect_max_s,
        )
    if cam.source == "mcap":
        from services.camera.sources.mcap import McapSource

        if not cam.mcap.path:
            raise ServiceFatal("camera.source = mcap needs camera.mcap.path (a deixis recording)")
        return McapSource(cam.mcap.path, cam.id, cam.mcap.realtime, cam.mcap.loop)
    from services.camera.sources.playback import PlaybackSource

    if not cam.playback.path:
        raise ServiceFatal("camera.source = playback needs camera.playback.path (a .bag or .db3)")
    return PlaybackSource(cam.playback.path, cam.id, cam.playback.realtime, cam.playback.loop)


class BadCapture(Exception):
    """A capture that makes no valid Frame (depth of another size than colour, ...)."""


class FrameWatch:
    """The camera's own state from its frames: `waiting`, with what is wrong in the detail,
    when no frame came for `stale_s` (a stalled or reconnecting source), `running` again at the
    next frame; outages are counted in the metrics."""

    def __init__(self, node: Node, camera_id: str, fps: float) -> None:
        self.node = node
        self.camera_id = camera_id
        self.stale_s = max(0.5, 5.0 / fps)
        self.last = time.monotonic()
        self.reason = ""
        node.metrics.setdefault("camera_outages", 0.0)

    def frame(self) -> None:
        now = time.monotonic()
        if self.node.state == "waiting":
            gap = now - self.last
            self.node.state, self.node.detail, self.reason = "running", "", ""
            self.node.metrics["camera_outages"] += 1.0
            self.node.metrics["camera_last_outage_s"] = round(gap, 3)
            log.info("camera %s: frames again after %.2f s", self.camera_id, gap)
        self.last = now

    def lost(self, reason: str) -> None:
        """The source said why (a disconnect, a reopen failing): shown until frames return."""
        self.reason = reason
        self.check()

    def check(self) -> None:
        age = time.monotonic() - self.last
        if age < self.stale_s and not self.reason:
            return
        if self.node.state == "running":
            log.warning("camera %s: no frame for %.1f s %s", self.camera_id, age, self.reason)
        if self.node.state in ("running", "waiting"):
            self.node.state = "waiting"
            why = f" ({self.reason})" if self.reason else ""
            self.node.detail = f"camera {self.camera_id}: no frame for {age:.1f} s{why}"

    async def run(self) -> None:
        while True:
            await asyncio.sleep(min(0.25, self.stale_s / 2))
            self.check()


async def reopen(source: FrameSource, s: Settings, watch: FrameWatch, why: str) -> CameraInfo:
    """Close a source that went away and open it again, waiting ever longer between attempts
    (camera.reconnect_initial_s doubling up to reconnect_max_s), until it opens."""
    cam = s.camera
    watch.lost(f"{why}; reconnecting")
    await asyncio.to_thread(source.close)
    delay = cam.reconnect_initial_s
    attempt = 0
    while True:
        await asyncio.sleep(delay)
        attempt += 1
        try:
            info = await off_loop(source.open)
        except SourceError as exc:
            delay = min(delay * 2.0, cam.reconnect_max_s)
            watch.lost(f"{why}; reopen attempt {attempt} failed: {exc}; next in {delay:.2f} s")
            log.warning("camera %s: reopen attempt %d failed: %s", cam.id, attempt, exc)
            continue
        watch.node.metrics["reconnects"] = watch.node.metrics.get("reconnects", 0.0) + 1.0
        watch.reason = "reopened, waiting for a frame"
        log.info("camera %s: reopened after %d attempt(s)", cam.id, attempt)
        return info


async def main(node: Node) -> None:
    s = node.settings
    cam = s.camera
    # Building the simulated scene takes seconds, a device may take as long to open: off the
    # loop, so status, liveliness and a stop signal are served meanwhile.
    raw = await off_loop(make_source, s)
    source: FrameSource = FaultySource(raw, cam.faults) if cam.faults.enabled else raw
    if cam.faults.enabled:
        log.warning("camera %s: injecting faults %s", cam.id, cam.faults.model_dump())
    try:
        info = await off_loop(source.open)
    except SourceError as exc:
        raise ServiceFatal(f"camera {cam.id}: {exc}") from exc
    log.info(
        "camera %s: %s %dx%d at %.0f fps", cam.id, info.source, info.width, info.height, info.fps
    )
    simulated = isinstance(raw, SyntheticSource)
    # A recording played as fast as possible goes as fast as its consumers allow: block on
    # congestion instead of dropping frames. Live sources drop, as a camera would.
    as_fast_as_possible = not source.paced and not simulated
    frame_pub = node.publisher(keys.camera_frame(s.cell, cam.id), block=as_fast_as_possible)
    info_pub = node.publisher(keys.camera_info(s.cell, cam.id))
    truth_pub = (
        node.publisher(keys.sim_truth(s.cell, cam.id)) if cam.source == "synthetic" else None
    )

    current = [info]  # the intrinsics of the source as last opened

    async def answer_info(_: QueryIn) -> CameraInfo:
        return current[0]

    node.queryable(keys.camera_info(s.cell, cam.id), answer_info)
    info_pub.put(info)
    table = source.workspace()
    calibrated = bool(s.workspace.file or s.workspace.corners)
    table_task = (
        asyncio.create_task(SourceTable(node, table).run())
        if table is not None and not calibrated
        else None
    )
    node.ready()  # publishes only: no subscription wait would say it
    session = (
        SimSession(node, s.sim, raw.cell.operator) if isinstance(raw, SyntheticSource) else None
    )
    watch = FrameWatch(node, cam.id, cam.fps)
    watch_task = asyncio.create_task(watch.run())

    def capture_and_publish(seq: int) -> Capture:
        """Read and publish in the capture thread: no hand-over to the loop between the
        capture stamp and the put (the Frame hop)."""
        capture = source.read()
        fields: dict[str, Any] = dict(
            camera_id=cam.id,
            seq=seq,
            stamp=capture.stamp,
            info=current[0],
            color=rgb_image(capture.color),
            depth=None if capture.depth is None else depth_image(capture.depth),
        )
        if INJECTED in capture.extra:  # a test's bad frame: for the subscribers to reject
            frame_pub.put_raw_threadsafe(*encode_unchecked(Frame.model_construct(**fields)), Frame)
            return capture
        try:
            frame = Frame(**fields)
        except ValidationError as exc:  # a source's bad capture: not published, counted
            raise BadCapture(str(exc.errors()[0].get("msg", exc))) from exc
        frame_pub.put_threadsafe(frame)
        return capture

    rate = node.rate_meter("fps")
    skipped = 0
    start = time.monotonic()
    seq = 0
    try:
        while cam.max_frames == 0 or seq < cam.max_frames:
            if isinstance(raw, SyntheticSource):
                # Simulated time follows the wall clock: when rendering falls behind, skip frames
                # (counted) rather than slow the world down.
                due = start + seq / cam.fps
                now = time.monotonic()
                if now < due:
                    await asyncio.sleep(due - now)
                else:
                    behind = int((now - start) * cam.fps) - seq
                    if behind > 0:
                        seq += behind
                        skipped += behind
                        node.drop("camera_behind", behind)
                raw.seek(seq)
            try:
                capture = await asyncio.to_thread(capture_and_publish, seq)
            except SourceEnded:
                log.info("camera %s: end of recording after %d frames", cam.id, seq)
                return
            except CaptureDropped:
                seq += 1
                continue
            except BadCapture as exc:
                node.reject_kind(keys.camera_frame(s.cell, cam.id), "bad_capture", str(exc))
                seq += 1
                continue
            except SourceLost as exc:
                log.warning("camera %s: source lost: %s", cam.id, exc)
                current[0] = await reopen(source, s, watch, f"source lost: {exc}")
                info_pub.put(current[0])
                continue
            except SourceError as exc:
                raise ServiceFatal(f"camera {cam.id}: {exc}") from exc
            watch.frame()
            stamp = capture.stamp
            sim = capture.extra.get("sim")
            if truth_pub is not None and sim is not None:
                truth_pub.put(truth_message(sim, cam.id, stamp))
            if session is not None:
                session.advance(seq / cam.fps)
            seq += 1
            rate.tick()
            node.metrics.update(frames=seq, skipped=skipped)
            if isinstance(source, FaultySource):
                node.metrics.update({f"fault_{k}": float(v) for k, v in source.injected.items()})
    finally:
        watch_task.cancel()
        if table_task is not None:
            table_task.cancel()
        await asyncio.gather(
            watch_task, *([table_task] if table_task else []), return_exceptions=True
        )
        await asyncio.to_thread(source.close)
