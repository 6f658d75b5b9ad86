"""Every top-level message type by schema name: the list JSON Schema export and `echo` work from."""

from __future__ import annotations

from schemas.action import (
    CancelRequest,
    CancelResponse,
    GoalFeedback,
    GoalRequest,
    GoalResponse,
    GoalStatusArray,
    ResultRequest,
    ResultResponse,
    SelectionFeedback,
    SelectionGoal,
    SelectionResult,
    TaskFeedback,
    TaskGoal,
    TaskResult,
)
from schemas.base import Message
from schemas.camera import CameraInfo, Frame
from schemas.interaction import Detections, RobotCommand, Say, Transcript
from schemas.pointer import PointedPoint, PointingConfirmation, PointingReset
from schemas.pose import People2D
from schemas.robot import RobotFrame, TcpPose
from schemas.sim import SimTruth
from schemas.status import ServiceStatus
from schemas.workspace import Workspace

MESSAGE_TYPES: tuple[type[Message], ...] = (
    Frame,
    CameraInfo,
    People2D,
    PointedPoint,
    PointingConfirmation,
    PointingReset,
    Workspace,
    SimTruth,
    ServiceStatus,
    Transcript,
    Detections,
    RobotCommand,
    RobotFrame,
    TcpPose,
    Say,
    GoalRequest,
    GoalResponse,
    CancelRequest,
    CancelResponse,
    ResultRequest,
    ResultResponse,
    GoalFeedback,
    GoalStatusArray,
    SelectionGoal,
    SelectionResult,
    SelectionFeedback,
    TaskGoal,
    TaskResult,
    TaskFeedback,
)

BY_NAME: dict[str, type[Message]] = {cls.schema_name: cls for cls in MESSAGE_TYPES}
