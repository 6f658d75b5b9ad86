"""A pointing scene for the pointer's tests: a flat table 1.2 m in front of a 640x480 camera, the
depth image and the 2D person that a set of 3D joints make, and a decoded frame around a depth."""

from __future__ import annotations

import numpy as np

from schemas.camera import CameraInfo, Frame
from schemas.pose import BBox, Keypoint2D, People2D, Person2D
from services.geometry import Intrinsics, project
from services.pointer.service import _FrameDecoded
from services.runtime.images import depth_image, rgb_image
from settings import Settings, load_settings

CORNERS = np.array([[-0.4, 0.3, 1.2], [-0.4, -0.3, 1.2], [0.4, -0.3, 1.2], [0.4, 0.3, 1.2]])
INTR = Intrinsics(width=640, height=480, fx=500.0, fy=500.0, ppx=320.0, ppy=240.0)
#: This scene's arms are joints only, with no eyes and no finger in the depth image, so tests of
#: the pointer's parts (correction, modes, robot frame) cast the reference's line through them;
#: tests/unit/test_pointer_locate_rays.py draws a finger for the default ray.
SHOULDER_WRIST = 'pointer.ray="shoulder_wrist"'


def scene_settings(overrides: list[str] | tuple[str, ...] = ()) -> Settings:
    """The default settings with these overrides, deixis casting shoulder->wrist."""
    return load_settings(overrides=[SHOULDER_WRIST, *overrides])


def depth_with(points: dict[str, np.ndarray], table_z: float = 1.2) -> np.ndarray:
    """The table's depth with a 7x7 patch at each joint's depth (what RealSense sees of an arm)."""
    depth = np.full((480, 640), int(table_z * 1000), np.uint16)
    for p in points.values():
        u, v = project(INTR, p)[0]
        r, c = round(float(v)), round(float(u))
        depth[r - 3 : r + 4, c - 3 : c + 4] = round(float(p[2]) * 1000)
    return depth


def paint_segment(
    depth: np.ndarray, start: np.ndarray, end: np.ndarray, half_width_px: int = 2
) -> np.ndarray:
    """`depth` with a limb from `start` to `end` (camera frame) drawn in, 2 * half_width + 1
    pixels wide, each pixel at the depth of the segment's point there: a finger, say."""
    for k in np.linspace(0.0, 1.0, 400):
        p = start + k * (end - start)
        u, v = project(INTR, p)[0]
        r, c = round(float(v)), round(float(u))
        w = half_width_px
        depth[r - w : r + w + 1, c - w : c + w + 1] = round(float(p[2]) * 1000)
    return depth


def person_at(points: dict[str, np.ndarray], score: float = 0.9) -> Person2D:
    """The person whose keypoints are these 3D joints projected into the camera."""
    kps = {}
    for name, p in points.items():
        u, v = project(INTR, p)[0]
        kps[name] = Keypoint2D(u=float(u), v=float(v), score=score)
    return Person2D(score=0.9, bbox=BBox(x0=0, y0=0, x1=640, y1=480), keypoints=kps)


def decoded_frame(depth: np.ndarray, seq: int) -> _FrameDecoded:
    """Frame `seq` of a 30 fps camera with a black image and this depth, as the pointer decodes it."""
    info = CameraInfo(
        camera_id="cam0",
        width=640,
        height=480,
        fx=500,
        fy=500,
        ppx=320,
        ppy=240,
        depth_scale=0.001,
        fps=30,
    )
    frame = Frame(
        camera_id="cam0",
        seq=seq,
        stamp=100.0 + seq / 30,
        info=info,
        color=rgb_image(np.zeros((480, 640, 3), np.uint8)),
        depth=depth_image(depth),
    )
    return _FrameDecoded(frame, depth, INTR)


def people_of(person: Person2D, seq: int, stamp: float = 100.0) -> People2D:
    """One person's People2D for frame `seq`, as the simulated pose backend would publish it."""
    return People2D(
        camera_id="cam0",
        frame_seq=seq,
        frame_stamp=stamp,
        stamp=stamp,
        width=640,
        height=480,
        people=[person],
        backend="simulated",
        inference_ms=1.0,
    )
