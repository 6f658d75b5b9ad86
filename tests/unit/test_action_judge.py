"""`deixis up`'s task judge: results matched to the scripted step performed at selection time."""

from __future__ import annotations

from cli.task_judge import TaskJudge
from schemas.action import (
    GoalFeedback,
    GoalState,
    GoalStatus,
    GoalStatusArray,
    ResultResponse,
    TaskResult,
)
from schemas.base import Point3
from schemas.interaction import RobotCommand
from schemas.sim import SimTruth
from settings.sim import ScriptConfig, ScriptStep, SimConfig


def truth(stamp: float, index: int) -> SimTruth:
    return SimTruth(
        camera_id="cam0", frame_seq=int(stamp * 30), stamp=stamp, joints={}, keypoints={},
        gesture_index=index,
    )  # fmt: skip


def result(goal_id: str, target: str, at: float) -> ResultResponse:
    p = Point3(frame="workplane", x=0.1, y=0.2, z=0.0)
    cmd = RobotCommand(
        task_id=goal_id, action="pick", target_id=target, target_name=target, position=p, stamp=at
    )
    r = TaskResult(
        task="pick", target_id=target, target_name=target, strategy="gesture-pick", position=p,
        time_to_select_s=0.5, command=cmd,
    )  # fmt: skip
    return ResultResponse(goal_id=goal_id, status=GoalState.SUCCEEDED, result=r.model_dump())


def test_tasks_are_judged_against_the_step_being_performed() -> None:
    sim = SimConfig(
        script=ScriptConfig(
            steps=[
                ScriptStep(target="T1"),
                ScriptStep(target="bolt_b1", say="pick"),
                ScriptStep(target="T8", say="place it there", expect="left"),
            ]
        )
    )
    judge = TaskJudge(sim)
    for i in range(300):
        t = 100.0 + i / 30
        judge.add_truth(truth(t, 1 if t < 105 else -1))
    judge.add_feedback(
        GoalFeedback(
            goal_id="g1", feedback={"stage": "started", "text": "", "task": "pick"}, stamp=101.0
        )
    )
    due = judge.add_status(
        GoalStatusArray(
            server="o",
            statuses=[
                GoalStatus(goal_id="g1", status=GoalState.SUCCEEDED, stamp=102.0),
                GoalStatus(goal_id="g2", status=GoalState.ABORTED, stamp=103.0, reason="timed out"),
                GoalStatus(goal_id="g3", status=GoalState.EXECUTING, stamp=104.0),
            ],
            stamp=104.0,
        )
    )
    assert due == ["g1", "g2"]
    judge.add_result(result("g1", "bolt_b1", 102.0))
    tasks = judge.summary()
    assert tasks[0] == {
        "task": "pick",
        "status": "SUCCEEDED",
        "strategy": "gesture-pick",
        "target": "bolt_b1",
        "expected": "bolt_b1",
        "correct": True,
        "time_to_select_s": 0.5,
        "reason": "",
    }
    assert tasks[1]["status"] == "ABORTED" and tasks[1]["correct"] is False
    assert tasks[2]["status"] == "EXECUTING"
    assert judge.expected_at(106.0) is None  # between gestures
    assert judge.expected_at(50.0) is None  # before any truth
