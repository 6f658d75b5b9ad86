"""The action protocol (ROS 2 actions over Zenoh) envelopes and the goal types of deixis's actions."""

from __future__ import annotations

from enum import StrEnum
from typing import Any, Literal

from pydantic import Field

from schemas.base import Finite, Message, Model, Point3
from schemas.interaction import RobotCommand, TaskName


class GoalState(StrEnum):
    """Server states, plus REJECTED and LOST which only a client sees."""

    ACCEPTED = "ACCEPTED"
    EXECUTING = "EXECUTING"
    CANCELING = "CANCELING"
    SUCCEEDED = "SUCCEEDED"
    CANCELED = "CANCELED"
    ABORTED = "ABORTED"
    REJECTED = "REJECTED"
    LOST = "LOST"
    UNKNOWN = "UNKNOWN"


TERMINAL_STATES = frozenset(
    {GoalState.SUCCEEDED, GoalState.CANCELED, GoalState.ABORTED, GoalState.REJECTED, GoalState.LOST}
)

CancelCode = Literal["NONE", "REJECTED", "UNKNOWN_GOAL_ID", "GOAL_TERMINATED"]


class GoalRequest(Message):
    """Query payload of `_action/send_goal`."""

    schema_name = "GoalRequest"

    goal_id: str = Field(min_length=1, description="UUID")
    goal: dict[str, Any]


class GoalResponse(Message):
    schema_name = "GoalResponse"

    goal_id: str
    accepted: bool
    reason: str = ""
    server: str = Field(
        default="", description="liveliness token of the server; the goal is LOST when it vanishes"
    )
    stamp: Finite


class CancelRequest(Message):
    schema_name = "CancelRequest"

    goal_id: str


class CancelResponse(Message):
    schema_name = "CancelResponse"

    goal_id: str
    return_code: CancelCode


class ResultRequest(Message):
    """Query payload of `_action/get_result`: a long poll bounded by `wait_s`."""

    schema_name = "ResultRequest"

    goal_id: str
    wait_s: Finite = Field(default=30.0, ge=0.0)


class ResultResponse(Message):
    schema_name = "ResultResponse"

    goal_id: str
    status: GoalState
    result: dict[str, Any] | None = None
    reason: str = ""


class GoalFeedback(Message):
    schema_name = "GoalFeedback"

    goal_id: str
    feedback: dict[str, Any]
    stamp: Finite


class GoalStatus(Model):
    goal_id: str
    status: GoalState
    stamp: Finite
    reason: str = ""


class GoalStatusArray(Message):
    schema_name = "GoalStatusArray"

    server: str
    statuses: list[GoalStatus]
    stamp: Finite


# --- goal types of the snap strategies ----------------------------------------------------------


class SelectionGoal(Message):
    """Select a target. `group` restricts a gesture pick to one group (the speech->gesture flow)."""

    schema_name = "SelectionGoal"

    task: TaskName | Literal["any"] = "any"
    group: str | None = None
    timeout_s: Finite = Field(default=20.0, gt=0.0)
    since: Finite | None = Field(
        default=None,
        description="use only evidence stamped at or after this Unix time; None: a lookback",
    )
    text: str | None = Field(default=None, description="an utterance to interpret first")
    allow_ambiguous: bool = Field(
        default=False, description="answer an ambiguous gesture (flagged) instead of waiting"
    )


class Candidate(Model):
    """One target a selection weighed, with its distance from the gesture (if any)."""

    id: str
    name: str
    group: str | None = None
    position: Point3
    distance_m: Finite | None = None
    probability: Finite | None = Field(
        default=None, ge=0.0, le=1.0, description="posterior of this target (snap.decision)"
    )


class SelectionResult(Message):
    schema_name = "SelectionResult"
    #: 2: candidates carry `probability`; `decision` and `samples` say how it was decided.
    schema_version = 2

    strategy: str
    kind: Literal["object", "group", "area", "location", "hand"]
    target_id: str
    target_name: str
    group_members: list[str] = Field(default_factory=list)
    position: Point3 | None = Field(default=None, description="workplane frame")
    gesture_point: Point3 | None = Field(default=None, description="stable mean, workplane frame")
    spread_m: Finite | None = None
    distance_m: Finite | None = None
    ambiguous: bool = False
    confidence: Finite = Field(default=1.0, ge=0.0, le=1.0)
    hand: Literal["left", "right"] | None = None
    candidates: list[Candidate] = Field(
        default_factory=list, description="group members or the nearest targets, nearest first"
    )
    evidence_stamp: Finite | None = Field(
        default=None, description="stamp of the newest evidence the selection rests on"
    )
    decision: Literal["window", "posterior", "deadline", "other"] = Field(
        default="other",
        description="how a gesture selection was made: the fixed window rule, the posterior "
        "passing its threshold, or the best candidate when the deadline passed",
    )
    samples: int | None = Field(default=None, ge=0, description="pointed points it rests on")
    stamp: Finite


class SelectionFeedback(Message):
    schema_name = "SelectionFeedback"

    text: str
    samples: int = 0
    spread_m: Finite | None = None


# --- goal types of the orchestrator -------------------------------------------------------------


class TaskGoal(Message):
    schema_name = "TaskGoal"

    task: TaskName
    object: str | None = Field(default=None, description="object or group already named")
    criterion: Literal["speed", "fusion"] | None = None
    timeout_s: Finite = Field(default=30.0, gt=0.0)
    text: str | None = Field(default=None, description="the spoken command that started it")
    since: Finite | None = Field(default=None, description="stamp of that command")


class TaskResult(Message):
    schema_name = "TaskResult"
    #: 2: its `command` is a RobotCommand/2 (robot-frame positions).
    schema_version = 2

    task: TaskName
    target_id: str
    target_name: str
    strategy: str
    position: Point3
    time_to_select_s: Finite
    command: RobotCommand | None = None
    handover: Point3 | None = Field(default=None, description="give: where, workplane frame")
    strategies: list[str] = Field(default_factory=list, description="answers the decision used")


class TaskFeedback(Message):
    schema_name = "TaskFeedback"

    stage: str
    text: str
    task: TaskName | None = None
