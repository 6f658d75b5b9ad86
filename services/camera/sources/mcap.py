"""The frames of a deixis MCAP recording (`deixis record`) as a FrameSource.

The camera service then publishes them as it would a live camera's (its own seq, the host clock
as stamp, the recorded stamp in `extra`), so the other services run live on recorded images.
Frames come from `deixis/*/camera/{camera.id}/frame`, else from the recording's only frame key.
The recorded Workspace of that camera (the simulated board, a calibration) is the source's own
table, published and answered like the simulated cell's when the cell has none calibrated.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from pathlib import Path

from schemas.camera import CameraInfo, Frame
from schemas.codec import DecodeError, decode, parse_encoding
from schemas.workspace import Workspace
from services.camera.sources.base import Capture, SourceEnded, SourceError
from services.mcaplog.reader import RecordedSample, RecordingError, read_samples
from services.runtime.images import ImageError, color_array, depth_array

log = logging.getLogger(__name__)

#: How far past the first frame (log time) open() looks for the recorded workspace.
WORKSPACE_LOOKAHEAD_S = 5.0


def _is_frame_key(key: str) -> bool:
    parts = key.split("/")
    return len(parts) == 5 and parts[0] == "deixis" and parts[2] == "camera" and parts[4] == "frame"


class McapSource:
    """Frames of one camera key of a recording, paced by their log times (`realtime`) or as
    fast as they are read, once or looping."""

    def __init__(self, path: str | Path, camera_id: str, realtime: bool, loop: bool) -> None:
        self.path = Path(path)
        self.camera_id = camera_id
        self.realtime = realtime
        self.loop = loop
        self.paced = realtime
        self.passes = 0
        self.key: str | None = None
        self._info: CameraInfo | None = None
        self._table: Workspace | None = None
        self._samples: Iterator[RecordedSample] | None = None
        self._start_mono = 0.0
        self._first_log: int | None = None

    def open(self) -> CameraInfo:
        """Find the frame key and its first frame (the intrinsics); SourceError names the file."""
        if not self.path.is_file():
            raise SourceError(f"recording {self.path} not found (camera.mcap.path)")
        first: Frame | None = None
        first_log = 0
        keys: list[str] = []
        try:
            for sample in read_samples(self.path):
                name = parse_encoding(sample.encoding)[1]
                if name == "Workspace" and self._table is None:
                    self._table = self._recorded_table(sample)
                if name != "Frame" or not _is_frame_key(sample.key):
                    if (
                        first is not None
                        and sample.log_time_ns - first_log > WORKSPACE_LOOKAHEAD_S * 1e9
                    ):
                        break
                    continue
                if sample.key not in keys:
                    keys.append(sample.key)
                if first is None and sample.key.split("/")[3] == self.camera_id:
                    first, first_log = self._decode(sample), sample.log_time_ns
                    self.key = sample.key
                if first is not None and self._table is not None:
                    break
        except RecordingError as exc:
            if first is None:
                raise SourceError(f"cannot read recording: {exc}") from exc
        if first is None and len(keys) == 1:
            self.key = keys[0]
            first = self._first_frame(keys[0])
        if first is None or self.key is None:
            found = ", ".join(keys) or "none"
            raise SourceError(
                f"recording {self.path} has no frames of camera {self.camera_id} "
                f"(frame keys: {found}); set camera.id to one of them"
            )
        self._info = first.info.model_copy(
            update={"camera_id": self.camera_id, "source": f"mcap:{self.path}"}
        )
        log.info(
            "playing frames of %s from %s (%s, %s)",
            self.key,
            self.path,
            "real time" if self.realtime else "as fast as read",
            "looping" if self.loop else "once",
        )
        self._restart()
        return self._info

    def _first_frame(self, key: str) -> Frame:
        for sample in read_samples(self.path):
            if sample.key == key:
                return self._decode(sample)
        raise SourceError(f"recording {self.path}: {key} has no readable frame")

    def _recorded_table(self, sample: RecordedSample) -> Workspace | None:
        try:
            table = decode(sample.payload, Workspace, sample.encoding)
        except DecodeError:
            return None
        if table.camera_id != self.camera_id:
            return None
        return table

    def _decode(self, sample: RecordedSample) -> Frame:
        try:
            return decode(sample.payload, Frame, sample.encoding)
        except DecodeError as exc:
            raise SourceError(
                f"recording {self.path}: a frame on {sample.key} is bad: {exc}"
            ) from exc

    def _restart(self) -> None:
        self._samples = read_samples(self.path)
        self._first_log = None
        self.passes += 1

    def read(self) -> Capture:
        """The next recorded frame (on its schedule when `realtime`); SourceEnded at the end."""
        while True:
            if self._samples is None:
                raise SourceEnded(f"end of recording {self.path}")
            try:
                sample = next(self._samples, None)
            except RecordingError as exc:
                self._samples = None
                raise SourceError(f"recording stopped: {exc}") from exc
            if sample is None:
                if not self.loop:
                    self._samples = None
                    raise SourceEnded(f"end of recording {self.path}")
                self._restart()
                continue
            if sample.key != self.key:
                continue
            frame = self._decode(sample)
            self._wait_for(sample.log_time_ns)
            try:
                color = color_array(frame.color)
                depth = None if frame.depth is None else depth_array(frame.depth)
            except ImageError as exc:
                log.warning("recording %s: frame %d skipped: %s", self.path, frame.seq, exc)
                continue
            return Capture(
                color=color,
                depth=depth,
                stamp=time.time(),
                extra={"recorded_stamp": frame.stamp, "recorded_seq": frame.seq},
            )

    def _wait_for(self, log_ns: int) -> None:
        if self._first_log is None:
            self._first_log = log_ns
            self._start_mono = time.monotonic()
        if not self.realtime:
            return
        due = self._start_mono + (log_ns - self._first_log) / 1e9
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)

    def workspace(self) -> Workspace | None:
        """The recorded table of this camera, if the recording has one."""
        return self._table

    def close(self) -> None:
        self._samples = None
