"""The camera as the page sees it: the newest frame, its JPEGs encoded once per frame.

The depth view is the reference's "median-blurred depth" made readable: a 5 px median, then a
turbo colour map stretched over the 2nd-98th percentile of the valid depth; no depth is black.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from schemas.camera import Frame
from services.geometry import Intrinsics
from services.geometry.intrinsics import intrinsics_of
from services.runtime.images import color_array, depth_array

JPEG_QUALITY = 85


def colourise_depth(depth: NDArray[np.uint16]) -> NDArray[np.uint8]:
    """RGB view of a z16 depth image (near = red, far = blue, no depth = black)."""
    blurred = cv2.medianBlur(depth, 5)
    valid = blurred > 0
    out = np.zeros((*depth.shape, 3), np.uint8)
    if not valid.any():
        return out
    lo, hi = np.percentile(blurred[valid], [2, 98])
    span = max(float(hi - lo), 1.0)
    scaled = np.clip((blurred.astype(np.float32) - lo) / span, 0, 1)
    gray = (255 - scaled * 255).astype(np.uint8)
    bgr = cv2.applyColorMap(gray, cv2.COLORMAP_TURBO)
    out[valid] = bgr[valid][:, ::-1]
    return out


def _jpeg(rgb: NDArray[np.uint8]) -> bytes:
    ok, buf = cv2.imencode(
        ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]
    )
    if not ok:
        raise ValueError("JPEG encoding failed")
    return bytes(buf)


@dataclass
class LatestFrame:
    """The newest usable frame (colour + aligned depth) and lazily encoded views of it."""

    frame: Frame | None = None
    depth: NDArray[np.uint16] | None = None
    intr: Intrinsics | None = None
    received: float = 0.0
    count: int = 0
    _views: dict[str, bytes] = field(default_factory=dict)

    def update(self, frame: Frame) -> None:
        """Take a frame that has depth; raises ImageError/ValueError for an unusable one."""
        if frame.depth is None:
            raise ValueError("the frame has no aligned depth: the corners need depth")
        depth = depth_array(frame.depth)
        intr = intrinsics_of(frame.info)
        self.frame, self.depth, self.intr = frame, depth, intr
        self.received = time.monotonic()
        self.count += 1
        self._views = {}

    def view(self, which: str) -> bytes | None:
        """'color' or 'depth' as JPEG bytes, or None before the first frame."""
        if self.frame is None or self.depth is None:
            return None
        if which not in self._views:
            if which == "color":
                self._views[which] = _jpeg(np.ascontiguousarray(color_array(self.frame.color)))
            elif which == "depth":
                self._views[which] = _jpeg(colourise_depth(self.depth))
            else:
                raise ValueError(f"unknown view {which!r}")
        return self._views[which]
