"""Shift every Unix time stamp of a recorded deixis message by one offset (`replay --restamp`).

The services judge freshness against the wall clock (detections older than `snap.stale_s`, a
selection older than `orchestrator.max_selection_age_s`), so a recording replayed as recorded is
stale to them. Restamped, a sample stamped t at log time l arrives at wall time T0 + (l - l0)
with stamp t + (T0 - l0): as old as it was live. Durations between stamps are unchanged.
"""

from __future__ import annotations

from typing import Any

import msgpack

from schemas.codec import MSGPACK_MIME, packb, parse_encoding

#: The fields of deixis messages (at any depth) that hold Unix epoch seconds; a unit test keeps
#: this equal to the schemas' own stamp fields.
TIME_FIELDS = frozenset({"stamp", "frame_stamp", "since", "evidence_stamp"})


def restamp(payload: bytes, encoding: str, offset_s: float) -> bytes:
    """`payload` with its time fields shifted by `offset_s`; other payloads as they are.

    A stamp of 0 means unset (CameraInfo's) and stays 0. Unreadable payloads pass unchanged:
    the services count them as they would live.
    """
    mime, name, _ = parse_encoding(encoding)
    if mime != MSGPACK_MIME or name is None or offset_s == 0.0:
        return payload
    try:
        data = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception:
        return payload
    return packb(_shift(data, offset_s))


def _shift(value: Any, offset_s: float) -> Any:
    if isinstance(value, dict):
        return {
            k: (v + offset_s if k in TIME_FIELDS and _is_time(v) else _shift(v, offset_s))
            for k, v in value.items()
        }
    if isinstance(value, list):
        return [_shift(v, offset_s) for v in value]
    return value


def _is_time(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and value > 0
