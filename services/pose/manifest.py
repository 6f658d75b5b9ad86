"""The pose service's keys (checked by its node at every declaration; rendered into README.md)."""

from __future__ import annotations

from schemas.camera import Frame
from schemas.pose import People2D
from schemas.sim import SimTruth
from services.runtime.manifest import KeyUse, Manifest, Policy, announced

MANIFEST = Manifest(
    "pose",
    "people and their keypoints (COCO-17, or BlazePose's 33) in each frame",
    (
        KeyUse(
            "subscribe",
            "deixis/{cell}/camera/{cam}/frame",
            Frame,
            Policy.LATEST,
            1,
            note="stale frames dropped and counted",
            stream=True,
        ),
        KeyUse(
            "subscribe",
            "deixis/{cell}/sim/{cam}/truth",
            SimTruth,
            Policy.FIFO,
            64,
            when="pose.backend = simulated",
            note="paired to the frame by seq",
        ),
        KeyUse(
            "publish",
            "deixis/{cell}/pose/{cam}/people",
            People2D,
            note="frame_seq = the frame's seq",
        ),
        *announced(),
    ),
)
