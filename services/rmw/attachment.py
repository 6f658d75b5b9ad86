"""rmw_zenoh's per-message attachment and an entity's GID. Pure.

The attachment (design.md, "Publishers"): the sequence number as int64 little-endian, the source
timestamp in ns since the Unix epoch as int64 little-endian, one byte with the GID's length
(always 16), then the 16-byte GID of the publisher.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import xxhash

GID_SIZE = 16
_HEAD = struct.Struct("<qqB")
SIZE = _HEAD.size + GID_SIZE  # 33


class AttachmentError(ValueError):
    """Bytes that are not an rmw_zenoh attachment."""


@dataclass(frozen=True)
class Attachment:
    sequence: int
    timestamp_ns: int
    gid: bytes

    def encode(self) -> bytes:
        if len(self.gid) != GID_SIZE:
            raise ValueError(f"a GID has {GID_SIZE} bytes, not {len(self.gid)}")
        return _HEAD.pack(self.sequence, self.timestamp_ns, GID_SIZE) + self.gid

    @classmethod
    def decode(cls, data: bytes) -> Attachment:
        if len(data) != SIZE:
            raise AttachmentError(f"an attachment has {SIZE} bytes, this one {len(data)}")
        sequence, timestamp_ns, length = _HEAD.unpack_from(data)
        if length != GID_SIZE:
            raise AttachmentError(f"GID length byte is {length}, expected {GID_SIZE}")
        return cls(sequence, timestamp_ns, bytes(data[_HEAD.size :]))


def gid_of(token: str) -> bytes:
    """The entity's GID as rmw_zenoh makes it: XXH3-128 of its full liveliness token, the low
    64 bits then the high 64, each little-endian, so `ros2 topic info -v` shows the same GID."""
    return xxhash.xxh3_128_intdigest(token.encode()).to_bytes(GID_SIZE, "little")
