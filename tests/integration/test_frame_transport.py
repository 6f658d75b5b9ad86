"""Frames over real Zenoh sessions: put from the loop and from a capture thread, shared memory on
and off; what arrives is the frame that was sent, its arrays views of the received payload."""

from __future__ import annotations

import asyncio
import threading
import time

import numpy as np
import pytest

from schemas import keys
from schemas.camera import CameraInfo, Frame
from services.runtime.bridge import Policy
from services.runtime.images import color_array, depth_array, depth_image, rgb_image
from services.runtime.node import Node
from tests.helpers.net import Net

pytestmark = pytest.mark.integration


def _frame(seq: int) -> tuple[Frame, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seq)
    rgb = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    depth = rng.integers(0, 65536, (480, 640), dtype=np.uint16)
    info = CameraInfo(
        camera_id="cam0", width=640, height=480, fx=600, fy=600, ppx=320, ppy=240,
        depth_scale=0.001, fps=30,
    )  # fmt: skip
    frame = Frame(
        camera_id="cam0",
        seq=seq,
        stamp=time.time(),
        info=info,
        color=rgb_image(rgb),
        depth=depth_image(depth),
    )
    return frame, rgb.copy(), depth.copy()


@pytest.mark.parametrize("shared_memory", [True, False], ids=["shm", "bytes"])
def test_frames_from_the_loop_and_a_capture_thread_arrive_whole(
    net: Net, hub: object, shared_memory: bool
) -> None:
    async def body() -> None:
        settings = net.settings(f"zenoh.shared_memory={str(shared_memory).lower()}")
        camera, pose = Node("camera", settings), Node("pose", settings)
        try:
            key = keys.camera_frame("demo", "cam0")
            sub = pose.subscribe(key, Frame, Policy.FIFO, maxsize=8)
            pub = camera.publisher(key)
            await asyncio.sleep(0.8)  # the peers find each other through the hub
            sent = [_frame(0), _frame(1)]
            pub.put(sent[0][0])
            worker = threading.Thread(target=pub.put_threadsafe, args=(sent[1][0],))
            worker.start()
            worker.join()
            got = [await asyncio.wait_for(sub.receive(), 10.0) for _ in sent]
            for item, (frame, rgb, depth) in zip(got, sent, strict=True):
                assert item.msg == frame
                assert item.msg.depth is not None
                np.testing.assert_array_equal(color_array(item.msg.color), rgb)
                np.testing.assert_array_equal(depth_array(item.msg.depth), depth)
                assert isinstance(item.msg.color.data, memoryview)  # a view, not a copy
            await asyncio.sleep(0.05)  # the thread's count runs on the loop
            assert camera.counters.published[key] == 2
            assert pose.counters.received[key] == 2 and pose.counters.rejected[key] == 0
            assert camera.shm.written == (2 if shared_memory else 0)
        finally:
            await camera.close()
            await pose.close()

    asyncio.run(body())
