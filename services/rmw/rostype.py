"""A ROS 2 message type as rmw_zenoh keys it: its name, its DDS name and its RIHS01 hash. Pure.

The hash of the one type a service publishes without the `ros2` extra (PointStamped, from the
pointer) is kept here as a constant; tests/unit/test_ros2_wire.py checks it against rosbags.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RosType:
    """One message type: its ROS name, its DDS name (the key chunk) and its RIHS01 hash."""

    name: str
    dds_name: str
    hash: str


def dds_name(ros_name: str) -> str:
    """`std_msgs/msg/String` -> `std_msgs::msg::dds_::String_`, as rmw_zenoh's key chunk."""
    parts = ros_name.split("/")
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"{ros_name!r} is not a ROS 2 type name (package/msg/Name)")
    package, kind, name = parts
    return f"{package}::{kind}::dds_::{name}_"


#: geometry_msgs/msg/PointStamped of ROS 2 Jazzy (REP-2016 RIHS01).
POINT_STAMPED = RosType(
    "geometry_msgs/msg/PointStamped",
    dds_name("geometry_msgs/msg/PointStamped"),
    "RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897",
)
