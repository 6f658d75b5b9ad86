"""The view's keys (checked by its node at every declaration; rendered into README.md).

It only subscribes (asks for the workspace and robot frame once at start, and answers with the
robot frame it uses, as every service that follows it does): an observer, never in the
pipeline. Every stream is latest-only or a short queue, so a slow view drops, never delays.
"""

from __future__ import annotations

from schemas.action import GoalFeedback, GoalStatusArray, SelectionFeedback, TaskFeedback
from schemas.camera import Frame
from schemas.interaction import Detections, RobotCommand, Say
from schemas.pointer import PointedPoint
from services.runtime.manifest import (
    KeyUse,
    Manifest,
    Policy,
    announced,
    follows_robot_frame,
    follows_workspace,
)

MANIFEST = Manifest(
    "view",
    "a Foxglove WebSocket server: the cell in 3D, its images and what it said (observer)",
    (
        KeyUse(
            "subscribe",
            "deixis/{cell}/camera/{cam}/frame",
            Frame,
            Policy.LATEST,
            1,
            note="colour and depth JPEGs and the calibration, view.image_hz",
        ),
        KeyUse(
            "subscribe",
            "deixis/{cell}/pointer/{cam}/projection",
            None,
            Policy.LATEST,
            1,
            encoding="image/jpeg",
            note="passed on, view.image_hz",
        ),
        KeyUse(
            "subscribe",
            "deixis/{cell}/pointer/{cam}/{hand}",
            PointedPoint,
            Policy.FIFO,
            64,
            note="every point: the smoothing window is the last pointer.window",
        ),
        *follows_workspace(),
        KeyUse("subscribe", "deixis/{cell}/detections", Detections, Policy.LATEST, 1),
        KeyUse(
            "subscribe",
            "deixis/{cell}/orchestrator/_action/status",
            GoalStatusArray,
            Policy.FIFO,
            16,
            note="which tasks run",
        ),
        KeyUse(
            "subscribe",
            "deixis/{cell}/orchestrator/_action/feedback",
            GoalFeedback,
            Policy.FIFO,
            64,
            inner=TaskFeedback,
            note="each task's name and stages",
        ),
        KeyUse(
            "subscribe",
            "deixis/{cell}/snap/{strategy}/_action/feedback",
            GoalFeedback,
            Policy.FIFO,
            64,
            inner=SelectionFeedback,
            note="what each strategy waits for (snap.strategies)",
        ),
        KeyUse(
            "subscribe",
            "deixis/{cell}/robot/command",
            RobotCommand,
            Policy.FIFO,
            16,
            note="the commanded target: the winner",
        ),
        KeyUse("subscribe", "deixis/{cell}/feedback/say", Say, Policy.FIFO, 64),
        *follows_robot_frame("the robot base on /tf"),
        *announced(),
    ),
)
