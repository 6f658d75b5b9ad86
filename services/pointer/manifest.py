"""The pointer's keys (checked by its node at every declaration; rendered into README.md)."""

from __future__ import annotations

from schemas.camera import Frame
from schemas.pointer import PointedPoint, PointingConfirmation, PointingReset
from schemas.pose import People2D
from services.runtime.manifest import (
    KeyUse,
    Manifest,
    Policy,
    announced,
    follows_robot_frame,
    follows_workspace,
)

MANIFEST = Manifest(
    "pointer",
    "People2D and the exact frame they came from -> pointed points on the table",
    (
        KeyUse(
            "subscribe",
            "deixis/{cell}/pose/{cam}/people",
            People2D,
            Policy.LATEST,
            1,
            stream=True,
        ),
        KeyUse(
            "subscribe",
            "deixis/{cell}/camera/{cam}/frame",
            Frame,
            Policy.FIFO,
            "pointer.frame_ring",
            note="every frame, decoded once into a ring; People2D paired by seq",
            stream=True,
        ),
        KeyUse(
            "publish",
            "deixis/{cell}/pointer/{cam}/{hand}",
            PointedPoint,
            note="the first of pointer.modes",
        ),
        KeyUse(
            "publish",
            "deixis/{cell}/pointer/{cam}/{hand}/{mode}",
            PointedPoint,
            note="each of pointer.modes, same frames and person",
        ),
        KeyUse(
            "publish",
            "deixis/{cell}/pointer/{cam}/projection",
            encoding="image/jpeg",
            note="annotated view, pointer.projection_fps",
        ),
        KeyUse(
            "subscribe",
            "deixis/{cell}/pointer/{cam}/confirm",
            PointingConfirmation,
            Policy.FIFO,
            256,
            when="pointer.online_correction.enabled",
            note="a confirmed selection: a pair for the online correction",
        ),
        KeyUse(
            "subscribe",
            "deixis/{cell}/pointer/{cam}/confirm/reset",
            PointingReset,
            Policy.FIFO,
            256,
            when="pointer.online_correction.enabled",
            note="forget the online correction",
        ),
        *follows_workspace(),
        *follows_robot_frame("a new robot frame from `deixis calibrate robot`"),
        *announced(),
    ),
)
