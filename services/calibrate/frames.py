"""The camera's frames, decoded, for anything that measures markers (calibration, targets).

The time allowed is for seeing the markers, so it starts with the first frame: a camera that is
still starting does not eat it (the first frame itself is waited for as long).
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncGenerator, Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from schemas import keys
from schemas.camera import Frame
from services.geometry import Intrinsics
from services.geometry.intrinsics import intrinsics_of
from services.runtime.bridge import Policy
from services.runtime.images import ImageError, color_array, depth_array
from services.runtime.node import Node


@dataclass(frozen=True)
class DecodedFrame:
    frame: Frame
    rgb: NDArray[np.uint8]
    depth: NDArray[np.uint16] | None
    intr: Intrinsics


async def marker_frames(
    node: Node, timeout_s: float, done: Callable[[], bool]
) -> AsyncGenerator[DecodedFrame, None]:
    """Latest frames of this cell's camera until `done()` or `timeout_s` after the first one;
    undecodable frames are counted as rejected (`bad_frame`) and skipped."""
    s = node.settings
    sub = node.subscribe(keys.camera_frame(s.cell, s.camera.id), Frame, Policy.LATEST, maxsize=1)
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    started = False
    try:
        while not done():
            remaining = deadline - loop.time()
            if remaining <= 0:
                return
            try:
                item = await asyncio.wait_for(sub.__anext__(), remaining)
            except TimeoutError:
                return
            frame = item.msg
            if frame.camera_id != s.camera.id:
                continue
            try:
                rgb = color_array(frame.color)
                depth = depth_array(frame.depth) if frame.depth is not None else None
                intr = intrinsics_of(frame.info)
            except (ImageError, ValueError) as exc:
                node.reject_kind(item.key, "bad_frame", str(exc))
                continue
            if not started:
                started = True
                deadline = loop.time() + timeout_s
            yield DecodedFrame(frame, rgb, depth, intr)
    finally:
        sub.close()
