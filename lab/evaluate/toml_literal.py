"""Python values as TOML inline literals, so a protocol can hand its scenario to the services
as ordinary `--set key=value` overrides (what every child process already accepts)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any


def toml_literal(value: Any) -> str:
    """`[{target = "T1", hold_s = 4.0}]` from `[{"target": "T1", "hold_s": 4.0}]`."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"TOML has no literal for {value}")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid TOML basic string
    if isinstance(value, Mapping):
        items = ", ".join(f"{_key(k)} = {toml_literal(v)}" for k, v in value.items())
        return "{" + items + "}"
    if isinstance(value, Sequence):
        return "[" + ", ".join(toml_literal(v) for v in value) + "]"
    raise TypeError(f"no TOML literal for {type(value).__name__}")


def _key(key: object) -> str:
    text = str(key)
    if text and all(c.isalnum() or c in "_-" for c in text):
        return text
    return json.dumps(text)


def override(dotted: str, value: Any) -> str:
    """One `--set` argument."""
    return f"{dotted}={toml_literal(value)}"
