"""JSON views of the wire: any sample as JSON (deixis schemas decoded and validated, other
msgpack as is), and the one strict JSON writer."""

from __future__ import annotations

import base64
import json
import math
from enum import Enum
from typing import Any

from schemas.codec import DecodeError, decode, parse_encoding, unpackb
from schemas.registry import BY_NAME


def jsonable(value: Any, full: bool = False) -> Any:
    """Bytes become a length note (or base64 with `full`); NaN becomes null; enums their value."""
    if isinstance(value, bytes | bytearray | memoryview):
        data = bytes(value)
        return {"base64": base64.b64encode(data).decode()} if full else f"<{len(data)} bytes>"
    if isinstance(value, dict):
        return {str(k): jsonable(v, full) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v, full) for v in value]
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def sample_to_json(key: str, payload: bytes, encoding: str, full: bool = False) -> dict[str, Any]:
    """One echo line: key, encoding, and the decoded message or the reason it is not one."""
    line: dict[str, Any] = {"key": key, "encoding": encoding}
    mime, name, _ = parse_encoding(encoding)
    cls = BY_NAME.get(name or "")
    if cls is not None:
        try:
            line["message"] = jsonable(decode(payload, cls, encoding).model_dump(), full)
        except DecodeError as err:
            line["error"] = f"{err.kind}: {err.detail}"
        return line
    if mime == "application/msgpack":
        try:
            line["message"] = jsonable(unpackb(payload), full)
        except DecodeError as err:
            line["error"] = f"{err.kind}: {err.detail}"
        return line
    if mime.startswith("text/") or mime == "application/json":
        line["text"] = payload.decode("utf-8", errors="replace")
        return line
    line["payload"] = jsonable(payload, full)
    return line


def _finite(value: Any) -> Any:
    """NaN and infinity are not JSON: write them as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def dumps(obj: Any, indent: int | None = None, compact: bool = True) -> str:
    """The one JSON writer of every command and report: strict JSON (NaN and infinity as null);
    compact for machine lines, spaced or indented for what people read."""
    separators = (",", ":") if compact and indent is None else None
    return json.dumps(_finite(obj), indent=indent, separators=separators, allow_nan=False)
