"""The camera service: a source's captures as Frame messages (and SimTruth for the simulation)."""

from __future__ import annotations

import asyncio
import logging
import time

from schemas import keys
from schemas.camera import CameraInfo, Frame
from services.camera.senses_publisher import SimSession
from services.camera.sources.base import Capture, FrameSource, SourceEnded, SourceError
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


async def main(node: Node) -> None:
    s = node.settings
    cam = s.camera
    # Building the simulated scene takes seconds, a device may take as long to open: off the
    # loop, so status, liveliness and a stop signal are served meanwhile.
    source = await off_loop(make_source, s)
    try:
        info = await off_loop(source.open)
    except SourceError as exc:
        raise ServiceFatal(f"camera {cam.id}: {exc}") from exc
    log.info(
        "camera %s: %s %dx%d at %.0f fps", cam.id, info.source, info.width, info.height, info.fps
    )
    simulated = isinstance(source, SyntheticSource)
    # A recording played as fast as possible goes as fast as its consumers allow: block on
    # congestion instead of dropping frames. Live sources drop, as a camera would.
    as_fast_as_possible = not source.paced and not simulated
    frame_pub = node.publisher(keys.camera_frame(s.cell, cam.id), block=as_fast_as_possible)
    info_pub = node.publisher(keys.camera_info(s.cell, cam.id))
    truth_pub = (
        node.publisher(keys.sim_truth(s.cell, cam.id)) if cam.source == "synthetic" else None
    )

    async def answer_info(_: QueryIn) -> CameraInfo:
        return info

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
        SimSession(node, s.sim, source.cell.operator)
        if isinstance(source, SyntheticSource)
        else None
    )

    def capture_and_publish(seq: int) -> Capture:
        """Read and publish in the capture thread: no hand-over to the loop between the
        capture stamp and the put (the Frame hop)."""
        capture = source.read()
        frame = Frame(
            camera_id=cam.id,
            seq=seq,
            stamp=capture.stamp,
            info=info,
            color=rgb_image(capture.color),
            depth=None if capture.depth is None else depth_image(capture.depth),
        )
        frame_pub.put_threadsafe(frame)
        return capture

    rate = node.rate_meter("fps")
    skipped = 0
    start = time.monotonic()
    seq = 0
    try:
        while cam.max_frames == 0 or seq < cam.max_frames:
            if isinstance(source, SyntheticSource):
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
                source.seek(seq)
            try:
                capture = await asyncio.to_thread(capture_and_publish, seq)
            except SourceEnded:
                log.info("camera %s: end of recording after %d frames", cam.id, seq)
                return
            except SourceError as exc:
                raise ServiceFatal(f"camera {cam.id}: {exc}") from exc
            stamp = capture.stamp
            sim = capture.extra.get("sim")
            if truth_pub is not None and sim is not None:
                truth_pub.put(truth_message(sim, cam.id, stamp))
            if session is not None:
                session.advance(seq / cam.fps)
            seq += 1
            rate.tick()
            node.metrics.update(frames=seq, skipped=skipped)
    finally:
        if table_task is not None:
            table_task.cancel()
            await asyncio.gather(table_task, return_exceptions=True)
        await asyncio.to_thread(source.close)
