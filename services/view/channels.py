"""The Foxglove topics the view serves, each a typed channel (protobuf on the wire).

One place names them, so the README's topic table, the service and the tests agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import foxglove
from foxglove.channels import (
    CameraCalibrationChannel,
    CompressedImageChannel,
    FrameTransformsChannel,
    LogChannel,
    SceneUpdateChannel,
)


def topics(cam: str) -> dict[str, str]:
    """Channel name -> Foxglove topic."""
    return {
        "tf": "/tf",
        "scene": "/scene",
        "color": f"/camera/{cam}/color",
        "depth": f"/camera/{cam}/depth",
        "calibration": f"/camera/{cam}/calibration",
        "projection": f"/pointer/{cam}/projection",
        "feedback": "/feedback",
    }


@dataclass(frozen=True)
class Channels:
    tf: FrameTransformsChannel
    scene: SceneUpdateChannel
    color: CompressedImageChannel
    depth: CompressedImageChannel
    calibration: CameraCalibrationChannel
    projection: CompressedImageChannel
    feedback: LogChannel

    @classmethod
    def open(cls, context: foxglove.Context, cam: str) -> Channels:
        t = topics(cam)
        return cls(
            tf=FrameTransformsChannel(t["tf"], context=context),
            scene=SceneUpdateChannel(t["scene"], context=context),
            color=CompressedImageChannel(t["color"], context=context),
            depth=CompressedImageChannel(t["depth"], context=context),
            calibration=CameraCalibrationChannel(t["calibration"], context=context),
            projection=CompressedImageChannel(t["projection"], context=context),
            feedback=LogChannel(t["feedback"], context=context),
        )

    def close(self) -> None:
        for ch in (
            self.tf,
            self.scene,
            self.color,
            self.depth,
            self.calibration,
            self.projection,
            self.feedback,
        ):
            ch.close()
