"""geometry_msgs/msg/PointStamped straight to CDR, without building rosbags messages.

The pointed points are the ROS 2 node's hot path: rosbags' generic way (four dataclasses, then
its serializer) costs about 60 us a point, this about 2. The layout is XCDR1 little-endian as
rmw_zenoh puts it: the 4-byte encapsulation header, then std_msgs/Header (stamp sec int32,
nanosec uint32, frame_id as a uint32 length counting the NUL, the bytes, the NUL) and the point's
three float64 aligned to 8 bytes from the start of the data. tests/unit/test_ros2_wire.py checks
it byte for byte against rosbags.
"""

from __future__ import annotations

import struct

ENCAPSULATION_LE = b"\x00\x01\x00\x00"
_STAMP = struct.Struct("<iII")  # sec, nanosec, frame_id length
_POINT = struct.Struct("<ddd")


def stamp_parts(seconds: float) -> tuple[int, int]:
    """builtin_interfaces/Time (sec, nanosec) of Unix seconds, rounded to the nanosecond."""
    ns = round(seconds * 1e9)
    return ns // 1_000_000_000, ns % 1_000_000_000


def point_stamped_cdr(at: float, frame_id: str, x: float, y: float, z: float) -> bytes:
    """The CDR bytes of a PointStamped at Unix time `at` in `frame_id`."""
    sec, nanosec = stamp_parts(at)
    name = frame_id.encode() + b"\x00"
    head = _STAMP.pack(sec, nanosec, len(name)) + name
    pad = b"\x00" * (-len(head) % 8)
    return ENCAPSULATION_LE + head + pad + _POINT.pack(x, y, z)
