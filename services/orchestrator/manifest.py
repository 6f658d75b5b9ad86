"""The orchestrator's keys (checked by its node at every declaration; rendered into README.md)."""

from __future__ import annotations

from schemas.action import (
    SelectionFeedback,
    SelectionGoal,
    SelectionResult,
    TaskFeedback,
    TaskGoal,
    TaskResult,
)
from schemas.interaction import RobotCommand, Say, Transcript
from schemas.pointer import PointedPoint, PointingConfirmation
from services.runtime.manifest import (
    KeyUse,
    Manifest,
    Policy,
    action_client,
    action_server,
    announced,
    follows_robot_frame,
    follows_workspace,
)

MANIFEST = Manifest(
    "orchestrator",
    "a task to a robot command, by asking the snap strategies and deciding between them",
    (
        KeyUse(
            "subscribe",
            "deixis/{cell}/speech/transcript",
            Transcript,
            Policy.FIFO,
            256,
            note="a spoken command starts a task",
        ),
        KeyUse(
            "subscribe",
            "deixis/{cell}/pointer/{cam}/{hand}",
            PointedPoint,
            Policy.LATEST,
            1,
            note="the wrist, for hand-over",
        ),
        *follows_workspace(),
        KeyUse(
            "publish",
            "deixis/{cell}/robot/command",
            RobotCommand,
            exclusive=True,
            note="workplane frame; robot_base too once a robot frame is known",
        ),
        KeyUse("publish", "deixis/{cell}/feedback/say", Say, note="text for a speech synthesiser"),
        KeyUse(
            "publish",
            "deixis/{cell}/pointer/{cam}/confirm",
            PointingConfirmation,
            when="pointer.online_correction.enabled",
            note="a gesture pick commanded (grasp) or a spoken yes after it",
        ),
        *follows_robot_frame("a new robot frame from `deixis calibrate robot`"),
        *action_server("deixis/{cell}/orchestrator", TaskGoal, TaskFeedback, TaskResult),
        *action_client(
            "deixis/{cell}/snap/{strategy}", SelectionGoal, SelectionFeedback, SelectionResult
        ),
        *announced(),
    ),
    acl_user="orchestrator",
)
