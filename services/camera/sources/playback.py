"""Replay a RealSense recording (rosbag2 `.db3`, or a ROS 1 `.bag`) as a FrameSource.

What pyrealsense2 2.59 playback needs, found by trying it:

- `set_real_time(False)` must be set, and the playback paused, *before* `pipeline.start`: the
  pipeline starts the sensors one at a time and a running playback drops the frames of sensors not
  started yet (the first frames were lost in about half the runs, sometimes a whole stream). The
  playback device is reachable before the start through `config.resolve(...)`, which the pipeline
  then reuses. It is resumed once the pipeline runs, on a helper thread: `resume()` waits for the
  playback thread, which can be blocked until someone reads frames; resumed inline it stalled for
  10 s (librealsense's own deadlock timeout) in about one open in ten.
- `wait_for_frames` pads a frameset with the last frame of a stream that has no new one;
  `FrameConverter` drops such repeats so colour and depth always come from one exposure.
- End of file: `playback.current_status()` becomes `stopped` while the last frames are still
  queued, so the end is two empty waits in a row with the status `stopped`.
- `pipeline.stop()` is preceded by `playback.pause()` (see `_quiesce`), or it races the playback
  thread at the end of the file and can abort the process.
- Looping is done here, by restarting the playback at the end of the file, not with
  `repeat_playback=True`: librealsense's own repeat drops the first colour frame at some wraps,
  sometimes loses the colour stream for good and stops (about one run in twenty), and a process
  that then built a new pipeline once died with a segmentation fault.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path
from typing import Any

from schemas.camera import CameraInfo
from services.camera.sources.base import Capture, SourceEnded, SourceError
from services.camera.sources.realsense import (
    WAIT_SLICE_S,
    FrameConverter,
    camera_info_from_intrinsics,
    check_color_format,
    import_pyrealsense2,
    needs_align,
)

log = logging.getLogger(__name__)

#: Depth scale reported for a recording without a depth stream (the D4xx default).
DEFAULT_DEPTH_SCALE = 0.001
#: Empty waits in a row, with the playback stopped, that mean the file is done.
_END_EMPTY_WAITS = 2
#: librealsense gives up on a blocked playback thread after 10 s; wait a little longer for it.
_THREAD_JOIN_S = 15.0


class PlaybackSource:
    """A recording replayed in real time (`paced`) or as fast as it is read, once or looping.

    Captures are stamped with the host clock when they are read, so that downstream staleness
    checks work on replays; the recorded stamp is in `extra["device_stamp_ms"]`.
    """

    def __init__(self, path: str | Path, camera_id: str, realtime: bool, loop: bool) -> None:
        self.path = Path(path)
        self.camera_id = camera_id
        self.realtime = realtime
        self.loop = loop
        self.paced = realtime
        self.info: CameraInfo | None = None
        #: Times the recording was started from its beginning (1 after open, +1 per loop).
        self.passes = 0
        self._rs: Any = None
        self._pipeline: Any = None
        self._playback: Any = None
        self._converter: FrameConverter | None = None
        self._resumer: threading.Thread | None = None
        self._stall_s = 10.0
        self._ended = False
        self._lock = threading.Lock()

    def open(self) -> CameraInfo:
        """Open the file and start replaying; SourceError names the path when it cannot be read."""
        self._rs = import_pyrealsense2()
        if not self.path.is_file():
            raise SourceError(f"RealSense recording {self.path} not found (no such file)")
        with self._lock:
            self._stop()
            self.info = self._start()
            self._ended = False
        log.info(
            "replaying %s (%dx%d, %s, %s)",
            self.path,
            self.info.width,
            self.info.height,
            "real time" if self.realtime else "as fast as read",
            "looping" if self.loop else "once",
        )
        return self.info

    def read(self) -> Capture:
        """The next capture; SourceEnded after the last frame of a non-looping recording."""
        if self._ended:
            raise SourceEnded(f"end of recording {self.path}")
        empty_stopped = 0
        waited = 0.0
        while True:
            with self._lock:
                if self._pipeline is None or self._converter is None:
                    raise SourceError(f"playback of {self.path} is not open")
                try:
                    got, frames = self._pipeline.try_wait_for_frames(int(WAIT_SLICE_S * 1000))
                except RuntimeError as exc:
                    raise SourceError(f"playback of {self.path} failed: {exc}") from exc
                if got:
                    capture = self._converter.convert(frames)
                    if capture is not None:
                        return capture
                    waited, empty_stopped = 0.0, 0
                    continue
                stopped = self._playback.current_status() == self._rs.playback_status.stopped
                empty_stopped = empty_stopped + 1 if stopped else 0
                if empty_stopped >= _END_EMPTY_WAITS:
                    if not self.loop:
                        self._ended = True
                        raise SourceEnded(f"end of recording {self.path}")
                    self._stop()
                    self._start()
                    waited, empty_stopped = 0.0, 0
                    continue
            waited += WAIT_SLICE_S
            if waited >= self._stall_s:
                raise SourceError(f"playback of {self.path} stalled: no frame for {waited:.0f} s")

    def workspace(self) -> None:
        """A real camera knows no table: a calibrator publishes it."""
        return None

    def close(self) -> None:
        """Stop the playback; safe to call twice."""
        with self._lock:
            self._stop()

    def _start(self) -> CameraInfo:
        """Start the pipeline on the file from its beginning (called with the lock held)."""
        rs = self._rs
        pipeline = rs.pipeline()
        config = rs.config()
        try:
            config.enable_device_from_file(str(self.path), repeat_playback=False)
            resolved = config.resolve(rs.pipeline_wrapper(pipeline))
        except RuntimeError as exc:
            raise SourceError(f"cannot read RealSense recording {self.path}: {exc}") from exc
        streams = {s.stream_type(): s for s in resolved.get_streams()}
        color = streams.get(rs.stream.color)
        depth = streams.get(rs.stream.depth)
        if color is None:
            raise SourceError(f"RealSense recording {self.path} has no colour stream")
        check_color_format(rs, color)
        playback = resolved.get_device().as_playback()
        playback.set_real_time(self.realtime)
        playback.pause()
        try:
            pipeline.start(config)
        except RuntimeError as exc:
            raise SourceError(f"cannot replay RealSense recording {self.path}: {exc}") from exc
        try:
            depth_scale = DEFAULT_DEPTH_SCALE
            if depth is not None:
                depth_scale = resolved.get_device().first_depth_sensor().get_depth_scale()
            info = camera_info_from_intrinsics(
                color.as_video_stream_profile().get_intrinsics(),
                camera_id=self.camera_id,
                depth_scale=depth_scale,
                fps=color.fps(),
                source=f"playback:{self.path}",
            )
            converter = FrameConverter(
                rs,
                has_depth=depth is not None,
                align=depth is not None and needs_align(depth, color),
                fps=color.fps() if depth is None else min(color.fps(), depth.fps()),
                stamp=lambda _frame: time.time(),
            )
            duration_s = playback.get_duration().total_seconds()
        except BaseException as exc:
            pipeline.stop()
            if isinstance(exc, RuntimeError):
                raise SourceError(f"cannot replay RealSense recording {self.path}: {exc}") from exc
            raise
        # Real-time playback may legitimately be silent for as long as the recording lasts.
        self._stall_s = max(10.0, duration_s + 5.0) if self.realtime else 10.0
        self._pipeline, self._playback, self._converter = pipeline, playback, converter
        self.passes += 1
        self._resumer = threading.Thread(
            target=playback.resume, name="playback-resume", daemon=True
        )
        self._resumer.start()
        return info

    def _stop(self) -> None:
        """Stop the pipeline if it runs (called with the lock held)."""
        pipeline, self._pipeline = self._pipeline, None
        playback, self._playback = self._playback, None
        self._converter = None  # release held frames before the pipeline goes
        if pipeline is not None:
            if playback is not None:
                _quiesce(pipeline, playback)
            try:
                pipeline.stop()
            except RuntimeError as exc:
                log.debug("pipeline.stop(): %s", exc)
        resumer, self._resumer = self._resumer, None
        if resumer is not None:
            resumer.join(timeout=_THREAD_JOIN_S)


def _quiesce(pipeline: Any, playback: Any) -> None:
    """Pause the playback thread before `pipeline.stop()`.

    Stopping while the playback thread reaches the end of the file (and stops the sensors itself)
    killed the process ("terminate called without an active exception", about one close in 300).
    `pause()` runs on the playback thread, so once it returns that thread is idle. It can wait for
    the thread to push a frame into a full queue, so frames are drained meanwhile.
    """
    pauser = threading.Thread(target=_pause, args=(playback,), name="playback-pause", daemon=True)
    pauser.start()
    deadline = time.monotonic() + _THREAD_JOIN_S
    while pauser.is_alive() and time.monotonic() < deadline:
        try:
            pipeline.poll_for_frames()
        except RuntimeError:
            break
        pauser.join(timeout=0.005)
    pauser.join(timeout=max(0.0, deadline - time.monotonic()))


def _pause(playback: Any) -> None:
    try:
        playback.pause()
    except RuntimeError as exc:
        log.debug("playback.pause(): %s", exc)
