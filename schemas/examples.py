"""One valid example of every message: golden payloads for other languages and round-trip tests.

`example_variants` adds named second examples where one message has shapes worth pinning
separately (People2D in each keypoint layout); their files are `NAME.VARIANT.msgpack/json`."""

from __future__ import annotations

from schemas.action import (
    CancelRequest,
    CancelResponse,
    Candidate,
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
from schemas.base import Message, Point3
from schemas.camera import CameraInfo, DistortionModel, Frame, Image
from schemas.interaction import Detection, Detections, RobotCommand, Say, Transcript
from schemas.pointer import PointedPoint, PointingConfirmation, PointingReset, TableCovariance
from schemas.pose import BBox, Keypoint2D, People2D, Person2D
from schemas.robot import RobotFrame, TcpPose
from schemas.sim import SimTruth
from schemas.status import ServiceStatus
from schemas.workspace import Plane, WorkplaneFrame, Workspace

STAMP = 1_765_000_000.25
GOAL = "6f1c2b8e-0000-4000-8000-000000000001"
CAM = "camera:cam0"


def _p(frame: str, x: float, y: float, z: float) -> Point3:
    return Point3(frame=frame, x=x, y=y, z=z)


def example_messages() -> list[Message]:
    info = CameraInfo(
        camera_id="cam0",
        width=4,
        height=2,
        fx=560.0,
        fy=560.0,
        ppx=2.0,
        ppy=1.0,
        model=DistortionModel.BROWN_CONRADY,
        coeffs=(0.1, -0.05, 0.001, 0.0, 0.0),
        depth_scale=0.001,
        fps=30.0,
        source="synthetic",
        stamp=STAMP,
    )
    frame = Frame(
        camera_id="cam0",
        seq=7,
        stamp=STAMP,
        info=info,
        color=Image(encoding="rgb8", width=4, height=2, data=bytes(range(24))),
        depth=Image(encoding="z16", width=4, height=2, data=bytes([0xE8, 0x03] * 8)),
    )
    person = Person2D(
        score=0.9,
        bbox=BBox(x0=1.0, y0=0.0, x1=3.0, y1=2.0),
        keypoints={
            "right_shoulder": Keypoint2D(u=1.5, v=0.5, score=0.95),
            "right_wrist": Keypoint2D(u=2.5, v=1.5, score=0.8),
        },
        track_id=1,
    )
    result = SelectionResult(
        strategy="gesture-pick",
        kind="object",
        target_id="bolt_big",
        target_name="big bolt",
        position=_p("workplane", 0.4, 0.3, 0.0),
        gesture_point=_p("workplane", 0.41, 0.29, 0.0),
        spread_m=0.012,
        distance_m=0.014,
        hand="right",
        candidates=[
            Candidate(
                id="bolt_big",
                name="big bolt",
                group="big_bolt",
                position=_p("workplane", 0.4, 0.3, 0.0),
                distance_m=0.014,
                probability=0.97,
            )
        ],
        evidence_stamp=STAMP - 0.03,
        decision="posterior",
        samples=6,
        stamp=STAMP,
    )
    command = RobotCommand(
        task_id=GOAL,
        action="pick",
        target_id="bolt_big",
        target_name="big bolt",
        position=_p("workplane", 0.4, 0.3, 0.0),
        strategy="gesture-pick",
        position_robot=_p("robot_base", 0.65, 0.0, 0.0),  # the RobotFrame example's base
        stamp=STAMP,
    )
    return [
        frame,
        info,
        People2D(
            camera_id="cam0",
            frame_seq=7,
            frame_stamp=STAMP,
            stamp=STAMP + 0.01,
            width=4,
            height=2,
            backend="simulated",
            inference_ms=1.5,
            people=[person],
        ),
        PointedPoint(
            camera_id="cam0",
            hand="right",
            valid=True,
            point=_p(CAM, 0.1, 0.2, 1.3),
            point_workplane=_p("workplane", 0.4, 0.3, 0.0),
            point_robot=_p("robot_base", 0.65, 0.0, 0.0),
            raw_point=_p(CAM, 0.11, 0.19, 1.31),
            shoulder=_p(CAM, 0.2, -0.3, 1.9),
            elbow=_p(CAM, 0.18, -0.2, 1.75),
            wrist=_p(CAM, 0.15, -0.1, 1.6),
            index_knuckle=_p(CAM, 0.14, -0.05, 1.55),
            eye=_p(CAM, 0.18, -0.5, 1.95),
            ray="shoulder_wrist",
            covariance=TableCovariance(xx=0.0009, xy=0.0002, yy=0.0016),
            bias_sigma_m=0.025,
            track_id=1,
            frame_seq=7,
            frame_stamp=STAMP,
            stamp=STAMP + 0.02,
        ),
        PointingConfirmation(
            camera_id="cam0",
            hand="right",
            gesture_point=_p("workplane", 0.41, 0.29, 0.0),
            target=_p("workplane", 0.4, 0.3, 0.0),
            source="grasp",
            track_id=1,
            task_id=GOAL,
            stamp=STAMP + 0.5,
        ),
        PointingReset(camera_id="cam0", hand=None, reason="new operator", stamp=STAMP),
        Workspace(
            camera_id="cam0",
            corners=[
                _p(CAM, -0.4, 0.3, 1.2),
                _p(CAM, -0.4, -0.1, 1.7),
                _p(CAM, 0.4, -0.1, 1.7),
                _p(CAM, 0.4, 0.3, 1.2),
            ],
            plane=Plane(frame=CAM, normal=(0.0, -0.78, -0.62), d=0.98, residual_m=0.001),
            frame=WorkplaneFrame(
                parent=CAM, origin=(-0.4, 0.3, 1.2), quaternion=(0.9, 0.0, 0.0, 0.43)
            ),
            source="aruco",
            stamp=STAMP,
        ),
        RobotFrame(
            translation=(1.05, 0.3, 0.0),
            quaternion=(0.0, 0.0, 1.0, 0.0),  # turned 180 degrees about the workplane's z
            residuals_m=[0.0008, 0.0011, 0.0006, 0.0009],
            labels=["100", "101", "102", "103"],
            rms_m=0.00087,
            max_residual_m=0.005,
            source="tcp",
            stamp=STAMP,
        ),
        TcpPose(
            position=_p("robot_base", 0.65, 0.0, 0.0),
            quaternion=(1.0, 0.0, 0.0, 0.0),
            source="ur-driver",
            stamp=STAMP,
        ),
        SimTruth(
            camera_id="cam0",
            frame_seq=7,
            stamp=STAMP,
            joints={"right_wrist": _p(CAM, 0.15, -0.1, 1.6)},
            keypoints={"right_wrist": Keypoint2D(u=2.5, v=1.5, score=1.0)},
            fingertips={"right_index": Keypoint2D(u=3.5, v=2.0, score=1.0)},
            visible={"right_wrist": True, "right_index": True},
            hand="right",
            phase="holding",
            gesture_index=3,
            aimed_target="T4",
            aimed_point=_p(CAM, 0.1, 0.2, 1.3),
            ray_hit=_p(CAM, 0.12, 0.21, 1.29),
            aimed_point_workplane=_p("workplane", 0.4, 0.3, 0.0),
        ),
        ServiceStatus(
            service="pointer",
            instance="host-1234",
            stamp=STAMP,
            uptime_s=12.5,
            received={"deixis/demo/pose/cam0/people": 300},
            rejected={"deixis/demo/camera/cam0/frame": 2},
            rejected_reasons={"not_msgpack": 2},
            dropped={"deixis/demo/pose/cam0/people": 4},
            published={"deixis/demo/pointer/cam0/right": 296},
            metrics={"fps": 29.5},
        ),
        Transcript(text="pick the big bolt", confidence=0.93, source="sim", stamp=STAMP),
        Detections(
            source="sim",
            stamp=STAMP,
            objects=[
                Detection(
                    id="bolt_big",
                    class_name="bolt",
                    group="big_bolt",
                    position=_p("workplane", 0.4, 0.3, 0.0),
                    score=0.97,
                )
            ],
        ),
        command,
        Say(text="Picking the big bolt.", task_id=GOAL, stamp=STAMP),
        GoalRequest(goal_id=GOAL, goal={"task": "pick", "group": None, "timeout_s": 20.0}),
        GoalResponse(
            goal_id=GOAL,
            accepted=True,
            server="deixis/demo/snap/gesture-pick/_action/alive/host-1234",
            stamp=STAMP,
        ),
        CancelRequest(goal_id=GOAL),
        CancelResponse(goal_id=GOAL, return_code="NONE"),
        ResultRequest(goal_id=GOAL, wait_s=10.0),
        ResultResponse(
            goal_id=GOAL, status=GoalState.SUCCEEDED, result=result.model_dump(mode="json")
        ),
        GoalFeedback(goal_id=GOAL, feedback={"text": "pointing not stable yet"}, stamp=STAMP),
        GoalStatusArray(
            server="deixis/demo/snap/gesture-pick",
            statuses=[GoalStatus(goal_id=GOAL, status=GoalState.EXECUTING, stamp=STAMP)],
            stamp=STAMP,
        ),
        SelectionGoal(task="pick", group="small_bolt", since=STAMP - 1.0),
        result,
        SelectionFeedback(text="pointing not stable yet: spread 7.2 cm", samples=9, spread_m=0.072),
        TaskGoal(task="give", text="give me the screwdriver", since=STAMP - 0.5, timeout_s=15.0),
        TaskResult(
            task="pick",
            target_id="bolt_big",
            target_name="big bolt",
            strategy="gesture-pick",
            position=_p("workplane", 0.4, 0.3, 0.0),
            time_to_select_s=1.9,
            command=command,
            strategies=["gesture-pick"],
        ),
        TaskFeedback(
            stage="selecting", text="gesture-pick: pointing: 9 of 15 samples", task="pick"
        ),
    ]


def example_variants() -> dict[str, Message]:
    """Extra golden payloads by file stem `NAME.VARIANT` (NAME: the message's schema name)."""
    landmarks = {
        "right_eye": Keypoint2D(u=1.4, v=0.2, score=0.9),
        "right_shoulder": Keypoint2D(u=1.5, v=0.5, score=0.95),
        "right_wrist": Keypoint2D(u=2.5, v=1.5, score=0.8),
        "right_index": Keypoint2D(u=2.8, v=1.7, score=0.7),
    }
    return {
        "People2D.blazepose33": People2D(
            camera_id="cam0",
            frame_seq=7,
            frame_stamp=STAMP,
            stamp=STAMP + 0.012,
            width=4,
            height=2,
            layout="blazepose33",
            backend="blazepose",
            inference_ms=11.5,
            people=[
                Person2D(
                    score=0.97,
                    bbox=BBox(x0=1.0, y0=0.0, x1=3.0, y1=2.0),
                    keypoints=landmarks,
                    track_id=1,
                )
            ],
        )
    }
