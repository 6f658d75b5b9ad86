"""A source that injects faults into another: stalls, lost captures, a depth frame of the wrong
size, and disconnects (`camera.faults`). It is how the pipeline is tested against a camera that
misbehaves, on the synthetic and playback sources as a real camera would misbehave.

A disconnect makes `read()` raise SourceLost and every `open()` fail until it is over, as an
unplugged device does; the camera service then reopens with backoff.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import numpy as np

from schemas.camera import CameraInfo
from schemas.workspace import Workspace
from services.camera.sources.base import Capture, FrameSource, SourceError, SourceLost
from settings.camera import CameraFaults

log = logging.getLogger(__name__)

#: `Capture.extra` key of an injected bad capture: the camera puts it on the wire unvalidated,
#: so that it reaches the subscribers, as one from a faulty producer would.
INJECTED = "injected_fault"


class CaptureDropped(Exception):
    """An injected lost capture: the service publishes nothing for this frame number (the
    simulated world still moves on, so the next frame's truth stays its own)."""


class FaultySource:
    """Wraps `inner`; `clock` (monotonic seconds) is injectable for tests."""

    def __init__(
        self,
        inner: FrameSource,
        faults: CameraFaults,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.inner = inner
        self.faults = faults
        self.paced = inner.paced
        self._clock = clock
        self._opened: float | None = None  # the first open: fault times count from it
        self._captures = 0
        self._next_stall = faults.every_s
        self._closed = threading.Event()
        #: What was injected so far, by kind (tests and logs read it).
        self.injected: dict[str, int] = {}

    def _count(self, kind: str) -> None:
        self.injected[kind] = self.injected.get(kind, 0) + 1

    def _elapsed(self) -> float:
        return 0.0 if self._opened is None else self._clock() - self._opened

    def _disconnected(self) -> float | None:
        """Seconds left of the disconnect under way, or None."""
        t = self._elapsed()
        for start in self.faults.disconnect_at:
            if start <= t < start + self.faults.disconnect_s:
                return start + self.faults.disconnect_s - t
        return None

    def open(self) -> CameraInfo:
        if self._opened is None:
            self._opened = self._clock()
        self._closed.clear()
        left = self._disconnected()
        if left is not None:
            raise SourceError(f"camera unreachable (injected disconnect, {left:.1f} s left)")
        return self.inner.open()

    def read(self) -> Capture:
        """The inner source's next capture, or the fault due now: SourceLost during a
        disconnect, a blocking stall, CaptureDropped, a half-size depth frame."""
        f = self.faults
        left = self._disconnected()
        if left is not None:
            self._count("disconnect")
            raise SourceLost(f"injected disconnect for {f.disconnect_s:g} s")
        if f.stall_s > 0 and f.every_s > 0 and self._elapsed() >= self._next_stall:
            self._next_stall = self._elapsed() + f.every_s
            self._count("stall")
            log.warning("camera fault: stalling %.2f s", f.stall_s)
            if self._closed.wait(f.stall_s):
                raise SourceError("source closed during an injected stall")
        capture = self.inner.read()
        self._captures += 1
        if f.drop_every and self._captures % f.drop_every == 0:
            self._count("drop")
            raise CaptureDropped(f"capture {self._captures}")
        if self._captures in f.wrong_depth_size_at and capture.depth is not None:
            self._count("wrong_depth_size")
            capture.depth = np.ascontiguousarray(capture.depth[::2, ::2])
            capture.extra[INJECTED] = "wrong_depth_size"
        return capture

    def workspace(self) -> Workspace | None:
        return self.inner.workspace()

    def close(self) -> None:
        self._closed.set()
        self.inner.close()
