"""The camera source interface: something that yields colour + aligned depth with intrinsics."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from schemas.camera import CameraInfo
from schemas.workspace import Workspace


class SourceError(Exception):
    """The source cannot deliver (no device, unreadable file). The message says what to check."""


class SourceLost(SourceError):
    """The device went away mid-stream; `open()` again may bring it back (the service retries
    with backoff)."""


class SourceEnded(Exception):
    """A finite source (a recording without loop) has no more frames."""


@dataclass(slots=True)
class Capture:
    """One capture: RGB colour (H, W, 3) uint8 and depth aligned to it (H, W) uint16 or None."""

    color: NDArray[np.uint8]
    depth: NDArray[np.uint16] | None
    stamp: float  # Unix epoch seconds of the exposure when the source knows it
    extra: dict[str, Any] = field(default_factory=dict)  # e.g. {"truth": SimFrame truth}


class FrameSource(Protocol):
    """Blocking API; the camera service runs it on a worker thread.

    `paced` is True when `read()` itself waits for the next frame (a device, real-time playback);
    otherwise the service paces reads to the configured fps.
    """

    paced: bool

    def open(self) -> CameraInfo:
        """Start streaming; raise SourceError with a plain message when that is impossible."""
        ...

    def read(self) -> Capture:
        """The next capture; SourceEnded at the end of a finite stream, SourceError on failure."""
        ...

    def workspace(self) -> Workspace | None:
        """The table as the source itself knows it (the simulated cell's board), else None:
        a real camera's table comes from a calibrator."""
        ...

    def close(self) -> None: ...
