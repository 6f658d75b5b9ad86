"""The deixis wire contract: pydantic messages, msgpack codec and key expressions."""

from schemas.action import (
    CancelRequest,
    CancelResponse,
    GoalFeedback,
    GoalRequest,
    GoalResponse,
    GoalState,
    GoalStatus,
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
from schemas.base import ROBOT_BASE_FRAME, WORKPLANE_FRAME, Message, Point3, camera_frame, now
from schemas.camera import CameraInfo, DistortionModel, Frame, Image
from schemas.codec import DecodeError, decode, encode, encoding_of
from schemas.interaction import Detection, Detections, RobotCommand, Say, Transcript
from schemas.pointer import PointedPoint, PointingConfirmation, PointingReset
from schemas.pose import COCO17, BBox, Keypoint2D, People2D, Person2D
from schemas.robot import RobotFrame, TcpPose
from schemas.sim import SimTruth
from schemas.status import ServiceStatus
from schemas.workspace import Plane, WorkplaneFrame, Workspace

__all__ = [
    "COCO17",
    "ROBOT_BASE_FRAME",
    "WORKPLANE_FRAME",
    "BBox",
    "CameraInfo",
    "CancelRequest",
    "CancelResponse",
    "DecodeError",
    "Detection",
    "Detections",
    "DistortionModel",
    "Frame",
    "GoalFeedback",
    "GoalRequest",
    "GoalResponse",
    "GoalState",
    "GoalStatus",
    "GoalStatusArray",
    "Image",
    "Keypoint2D",
    "Message",
    "People2D",
    "Person2D",
    "Plane",
    "Point3",
    "PointedPoint",
    "PointingConfirmation",
    "PointingReset",
    "ResultRequest",
    "ResultResponse",
    "RobotCommand",
    "RobotFrame",
    "Say",
    "SelectionFeedback",
    "SelectionGoal",
    "SelectionResult",
    "ServiceStatus",
    "SimTruth",
    "TaskFeedback",
    "TaskGoal",
    "TaskResult",
    "TcpPose",
    "Transcript",
    "WorkplaneFrame",
    "Workspace",
    "camera_frame",
    "decode",
    "encode",
    "encoding_of",
    "now",
]
