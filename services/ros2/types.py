"""The ROS 2 message types the node speaks: Jazzy's standard ones and the `deixis_msgs` shipped
in `msg/`, with their RIHS01 hashes and CDR (de)serialisation, all through `rosbags` (no ROS).

The hashes are REP-2016's, computed by rosbags from the type definitions: the same strings
`rosidl` generates, so a key built from them is the key a ROS 2 node on rmw_zenoh uses.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from services.rmw.rostype import RosType, dds_name

MSG_DIR = Path(__file__).with_name("msg")
PACKAGE = "deixis_msgs"

STRING = "std_msgs/msg/String"
POINT_STAMPED = "geometry_msgs/msg/PointStamped"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
ROBOT_COMMAND = f"{PACKAGE}/msg/RobotCommand"
TASK_STATUS = f"{PACKAGE}/msg/TaskStatus"

#: Every type a topic of the node carries.
USED = (STRING, POINT_STAMPED, MARKER_ARRAY, TF_MESSAGE, ROBOT_COMMAND, TASK_STATUS)


class CdrError(ValueError):
    """A payload that is not a CDR message of the expected type."""


def deixis_definitions() -> dict[str, str]:
    """The shipped `.msg` files: type name -> definition text."""
    return {
        f"{PACKAGE}/msg/{path.stem}": path.read_text("utf-8")
        for path in sorted(MSG_DIR.glob("*.msg"))
    }


@cache
def typestore() -> Typestore:
    """Jazzy's types plus `deixis_msgs`, built once per process (about 0.1 s)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for name, text in deixis_definitions().items():
        store.register(get_types_from_msg(text, name))
    return store


@cache
def ros_type(name: str) -> RosType:
    return RosType(name, dds_name(name), typestore().hash_rihs01(name))


def new(name: str, **fields: Any) -> Any:
    """An instance of message type `name` (rosbags' dataclass)."""
    return typestore().types[name](**fields)


def serialize(message: Any, name: str) -> bytes:
    """CDR little-endian with its 4-byte encapsulation header, as rmw_zenoh puts it."""
    return bytes(typestore().serialize_cdr(message, name))


def deserialize(payload: bytes, name: str) -> Any:
    """The message in `payload`, or CdrError saying why not."""
    try:
        return typestore().deserialize_cdr(payload, name)
    except (SerdeError, IndexError, KeyError) as exc:
        raise CdrError(f"not a CDR {name}: {exc}") from exc
