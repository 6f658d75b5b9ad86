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


INT32 = (-(2**31), 2**31 - 1)


def stamp_parts(seconds: float) -> tuple[int, int]:
    """builtin_interfaces/Time (sec, nanosec) of Unix seconds, rounded to the nanosecond;
    ValueError for a time its int32 seconds cannot hold (before 1901 or after 2038), checked
    before the nanoseconds are made: a huge finite stamp times 1e9 is infinite."""
    if not (INT32[0] - 1 <= seconds <= INT32[1] + 1):  # also False for NaN
        raise ValueError(f"stamp {seconds!r} s does not fit builtin_interfaces/Time (int32 s)")
    ns = round(seconds * 1e9)
    sec = ns // 1_000_000_000
    if not INT32[0] <= sec <= INT32[1]:
        raise ValueError(f"stamp {seconds!r} s does not fit builtin_interfaces/Time (int32 s)")
    return sec, ns % 1_000_000_000


def point_stamped_cdr(at: float, frame_id: str, x: float, y: float, z: float) -> bytes:
    """The CDR bytes of a PointStamped at Unix time `at` in `frame_id`."""
    sec, nanosec = stamp_parts(at)
    name = frame_id.encode() + b"\x00"
    head = _STAMP.pack(sec, nanosec, len(name)) + name
    pad = b"\x00" * (-len(head) % 8)
    return ENCAPSULATION_LE + head + pad + _POINT.pack(x, y, z)
