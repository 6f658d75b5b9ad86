"""The robot frame a running service uses: from `robot.file`, a publication or a late query.

A `Follower` (services/workspace/follower.py), as `LiveWorkspace` is: it answers
`deixis/{cell}/robot/frame` (once it knows a frame), takes a RobotFrame published there by
`deixis calibrate robot`, and reloads `robot.file` when it changes. At start it loads the file,
else asks the cell once (a service that already has one answers). Unusable input is counted as a
rejection with the reason and logged; the frame in use does not change. No frame at all is fine:
robot-frame fields stay None.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from schemas import keys
from schemas.robot import RobotFrame
from services.runtime.node import Node
from services.workspace.follower import Follower
from services.workspace.robot_frame import RobotFrameModel, load_robot_frame

Listener = Callable[[RobotFrameModel], None]


class LiveRobotFrame(Follower[RobotFrameModel, RobotFrame]):
    """Holds the current robot frame (or None); `run()` serves and updates it until cancelled."""

    what = "robot frame"
    message = RobotFrame
    bad_message_kind = "bad_robot_frame"
    bad_file_kind = "bad_robot_frame_file"

    def __init__(
        self,
        node: Node,
        file: str | Path | None = None,
        watch_s: float = 1.0,
        on_change: Listener | None = None,
    ) -> None:
        super().__init__(node, keys.robot_frame(node.cell), None, file, watch_s, on_change)
        if self.file is not None:
            self.load_file("no robot frame yet")

    def load(self, file: Path) -> RobotFrameModel:
        return load_robot_frame(file)

    def from_message(self, msg: RobotFrame) -> RobotFrameModel:
        return RobotFrameModel.from_message(msg)

    def to_message(self, model: RobotFrameModel) -> RobotFrame:
        return model.to_message()

    def same(self, a: RobotFrameModel, b: RobotFrameModel) -> bool:
        return a.same_as(b)

    def describe(self, model: RobotFrameModel) -> str:
        t = model.base.translation
        return (
            f"source {model.source}, base at ({t[0]:.3f}, {t[1]:.3f}, {t[2]:.3f}) m in the "
            f"workplane, rms {model.rms_m * 1000:.1f} mm"
        )
