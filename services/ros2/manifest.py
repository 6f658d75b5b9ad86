"""The ros2 service's deixis keys (checked by its node; rendered into README.md).

Its ROS 2 keys (`<domain>/<topic>/<type>/<hash>` and `@ros2_lv/<domain>/...` tokens) are not
deixis keys: `services/rmw/names.py` builds them and the README lists them.
"""

from __future__ import annotations

from schemas.action import TaskFeedback, TaskGoal, TaskResult
from schemas.interaction import RobotCommand, Transcript
from schemas.pointer import PointedPoint
from services.runtime.manifest import (
    KeyUse,
    Manifest,
    Policy,
    action_client,
    announced,
    follows_robot_frame,
    follows_workspace,
)

MANIFEST = Manifest(
    "ros2",
    "a ROS 2 node on rmw_zenoh: pointed points, markers, TF, commands out; transcripts, tasks in",
    (
        KeyUse(
            "subscribe",
            "deixis/{cell}/pointer/{cam}/{hand}",
            PointedPoint,
            note="on Zenoh's thread, no queue: markers, and PointStamped per frame unless the "
            "pointer puts them (ros2.points_from)",
        ),
        KeyUse(
            "subscribe",
            "deixis/{cell}/robot/command",
            RobotCommand,
            Policy.FIFO,
            64,
            note="as deixis_msgs/RobotCommand and the target's PointStamped",
        ),
        *follows_workspace("a calibrator's new table: /tf_static"),
        *follows_robot_frame("robot-frame points and the robot base on /tf_static"),
        KeyUse(
            "publish",
            "deixis/{cell}/speech/transcript",
            Transcript,
            note="a std_msgs/String from the ROS transcript topic",
        ),
        *action_client("deixis/{cell}/orchestrator", TaskGoal, TaskFeedback, TaskResult),
        *announced(),
    ),
)
