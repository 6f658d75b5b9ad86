"""Touching board markers with the tool tip: when the tip is still on a marker, record it.

`StillTip` is the pure part: fed the TCP positions of one touch, it answers once the tip has
left the previous marker and then held within `radius_m` of its mean for `still_s`; the mean
is the touch. `collect_touches` prompts marker by marker and feeds it from
`deixis/{cell}/robot/tcp`; `on_prompt` lets the simulated robot react as a person would.
"""

from __future__ import annotations

import asyncio
import sys
import time
from collections import deque
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from schemas import keys
from schemas.robot import TcpPose
from services.runtime.bridge import Policy
from services.runtime.node import Node

F64 = NDArray[np.float64]

#: How far the tip must move from the last touch before a new one counts (the lift between
#: markers): a tip still resting on the previous marker is not the next one.
LEAVE_M = 0.02


class TouchError(RuntimeError):
    """No usable touch; the message says which marker and what to check."""


class StillTip:
    """Decides when a touch is done, from (time, position) samples."""

    def __init__(self, radius_m: float, still_s: float, previous: F64 | None = None) -> None:
        self.radius_m = radius_m
        self.still_s = still_s
        self.previous = previous
        self.left = previous is None
        self.samples = 0
        self._window: deque[tuple[float, F64]] = deque()

    def add(self, t: float, position: F64) -> F64 | None:
        """The touch (mean of the still window) once there is one, else None."""
        self.samples += 1
        p = np.asarray(position, dtype=np.float64)
        if not self.left:
            assert self.previous is not None
            if float(np.linalg.norm(p - self.previous)) < LEAVE_M:
                return None
            self.left = True
        w = self._window
        w.append((t, p))
        # Keep just enough history to span still_s.
        while len(w) > 2 and w[1][0] <= t - self.still_s:
            w.popleft()
        pts = np.array([q for _, q in w])
        mean = pts.mean(axis=0)
        if float(np.max(np.linalg.norm(pts - mean, axis=1))) > self.radius_m:
            # Moving: restart the window at this sample.
            w.clear()
            w.append((t, p))
            return None
        if t - w[0][0] >= self.still_s:
            return mean  # type: ignore[no-any-return]
        return None


Prompt = Callable[[str, F64], None]


async def collect_touches(
    node: Node,
    points: dict[str, F64],
    radius_m: float,
    still_s: float,
    timeout_s: float,
    on_prompt: Prompt | None = None,
) -> dict[str, F64]:
    """Marker name -> the tip's still position on it (robot base frame), in `points` order."""
    key = keys.robot_tcp(node.cell)
    sub = node.subscribe(key, TcpPose, Policy.FIFO, maxsize=256)
    touches: dict[str, F64] = {}
    received = 0
    try:
        previous: F64 | None = None
        for i, (name, wp) in enumerate(points.items(), start=1):
            print(
                f"calibrate robot: [{i}/{len(points)}] touch {name} at workplane "
                f"({wp[0]:.3f}, {wp[1]:.3f}, {wp[2]:.3f}) m with the tool tip and hold it "
                f"still for {still_s:g} s",
                file=sys.stderr,
                flush=True,
            )
            if on_prompt is not None:
                on_prompt(name, wp)
            tip = StillTip(radius_m, still_s, previous)
            deadline = time.monotonic() + timeout_s
            found: F64 | None = None
            while found is None:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                try:
                    item = await asyncio.wait_for(sub.receive(), left)
                except TimeoutError:
                    break
                received += 1
                pos = item.msg.position
                found = tip.add(item.msg.stamp, np.array(pos.as_tuple()))
            if found is None:
                if received == 0:
                    raise TouchError(
                        f"no TcpPose on {key} within {timeout_s:g} s: is the robot driver "
                        "publishing its tool tip there (robot_base frame), with the same cell "
                        "and zenoh settings?"
                    )
                what = "never left the last marker" if not tip.left else "was never still"
                raise TouchError(
                    f"the tool tip {what} on {name} within {timeout_s:g} s ({tip.samples} TCP "
                    f"poses): hold it within {radius_m * 1000:g} mm for {still_s:g} s "
                    "(calibrate.robot.still_radius_m, still_s)"
                )
            touches[name] = found
            previous = found
            print(
                f"calibrate robot:   {name}: robot ({found[0]:+.4f}, {found[1]:+.4f}, "
                f"{found[2]:+.4f}) m",
                file=sys.stderr,
                flush=True,
            )
    finally:
        sub.close()
    return touches
