"""The `[ros2]` section: the ROS 2 node `deixis run ros2` plays on rmw_zenoh's keys.

Names follow ROS 2: a topic starting with `/` is absolute, any other is relative to the node's
namespace; TF frame ids are single names. Rates in hertz.
"""

from __future__ import annotations

import re
from typing import Literal

from pydantic import Field, field_validator

from settings.base import Section

#: A ROS 2 name token: letters, digits and underscores, not starting with a digit.
_TOKEN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def check_ros_name(value: str, what: str, *, absolute_ok: bool = True) -> str:
    """A topic or namespace: `/`-separated tokens (ROS 2's rules); `~` and `{}` are not supported."""
    body = value[1:] if value.startswith("/") else value
    if value.startswith("/") and not absolute_ok:
        raise ValueError(f"{what} {value!r}: give a relative name (no leading '/')")
    if body == "" and what == "namespace":
        return value
    tokens = body.split("/")
    if not all(_TOKEN.match(t) for t in tokens):
        raise ValueError(
            f"{what} {value!r} is not a ROS 2 name: use '/'-separated tokens of letters, "
            "digits and '_' (not starting with a digit), no trailing '/'"
        )
    return value


class Ros2Topics(Section):
    """Topic names: relative ones sit under `ros2.namespace`."""

    pointed: str = Field(
        default="pointed",
        description="PointStamped per hand and frame: {pointed}/{hand}/camera|workplane|robot",
    )
    markers: str = Field(default="markers", description="MarkerArray for RViz: table, rays, points")
    tf_static: str = Field(default="/tf_static", description="TFMessage, transient local")
    robot_command: str = Field(default="robot_command", description="deixis_msgs/RobotCommand")
    selection: str = Field(
        default="selection", description="PointStamped: the commanded target, workplane frame"
    )
    transcript: str = Field(
        default="transcript", description="std_msgs/String in: a final transcript for deixis"
    )
    task: str = Field(
        default="task", description="std_msgs/String in: 'pick the red bolt' starts a task"
    )
    task_status: str = Field(
        default="task_status", description="deixis_msgs/TaskStatus of tasks started from ROS"
    )

    @field_validator("*")
    @classmethod
    def _ros_name(cls, value: str) -> str:
        return check_ros_name(value, "topic")


class Ros2Settings(Section):
    """What `deixis run ros2` is in the ROS 2 graph."""

    domain_id: int = Field(default=0, ge=0, le=232, description="ROS_DOMAIN_ID")
    namespace: str = Field(default="/deixis", description="the node's namespace ('/' for none)")
    node_name: str = Field(default="deixis", description="the node's name")
    points_from: Literal["pointer", "node"] = Field(
        default="pointer",
        description="who puts the pointed points on their ROS 2 topics when the cell runs ros2 "
        "(`services`): the pointer itself, as its own ROS 2 node (no relay hop), or this node",
    )
    pointer_node_name: str = Field(
        default="deixis_pointer", description="the pointer's node name, with points_from=pointer"
    )
    enclave: str = Field(default="/", description="SROS enclave ('/' for none)")
    camera_frame: str = Field(
        default="deixis_camera", description="TF frame id of the camera (camera:{cam} points)"
    )
    workplane_frame: str = Field(default="deixis_workplane", description="TF frame id of the table")
    robot_frame: str = Field(default="base_link", description="TF frame id of the robot base")
    markers_hz: float = Field(
        default=10.0, gt=0, description="MarkerArray at most this often (the rest counted dropped)"
    )
    task_timeout_s: float = Field(default=30.0, gt=0, description="tasks started from ROS")
    topics: Ros2Topics = Field(default_factory=Ros2Topics)

    @field_validator("namespace")
    @classmethod
    def _namespace(cls, value: str) -> str:
        if not value.startswith("/"):
            raise ValueError(f"namespace {value!r}: a namespace starts with '/'")
        if value != "/" and value.endswith("/"):
            raise ValueError(f"namespace {value!r}: no trailing '/'")
        return check_ros_name(value, "namespace")

    @field_validator(
        "node_name", "pointer_node_name", "camera_frame", "workplane_frame", "robot_frame"
    )
    @classmethod
    def _token(cls, value: str) -> str:
        if not _TOKEN.match(value):
            raise ValueError(
                f"{value!r} is not a ROS 2 name token: letters, digits and '_', "
                "not starting with a digit"
            )
        return value

    @field_validator("enclave")
    @classmethod
    def _enclave(cls, value: str) -> str:
        if not value.startswith("/"):
            raise ValueError(f"enclave {value!r}: an enclave starts with '/'")
        return value
