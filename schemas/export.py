"""JSON Schema and golden payloads, one of each per message, for programs in other languages.

`schemas/json/NAME.json` is the schema; `schemas/examples/NAME.msgpack` is the exact bytes a
deixis service puts on the wire for the example message, and `NAME.json` the same message as
JSON (binary fields as base64 strings), so another language can check its decoder against both.
"""

from __future__ import annotations

import base64
import json
from enum import Enum
from pathlib import Path
from typing import Any

from schemas.codec import encode
from schemas.examples import example_messages, example_variants
from schemas.registry import MESSAGE_TYPES

JSON_DIR = Path(__file__).resolve().parent / "json"
EXAMPLES_DIR = Path(__file__).resolve().parent / "examples"


def render_all() -> dict[str, str]:
    """File name -> JSON text for every message, deterministic so staleness is detectable."""
    out: dict[str, str] = {}
    for cls in MESSAGE_TYPES:
        schema = cls.model_json_schema(mode="validation")
        schema["$id"] = f"https://deixis.invalid/schemas/{cls.schema_name}.json"
        schema["x-deixis-encoding"] = f"application/msgpack;{cls.schema_id()}"
        schema["x-deixis-schema-version"] = cls.schema_version
        out[f"{cls.schema_name}.json"] = json.dumps(schema, indent=2, sort_keys=True) + "\n"
    return out


def write_all(directory: Path = JSON_DIR) -> list[Path]:
    """Write every schema; remove files of messages that no longer exist."""
    directory.mkdir(parents=True, exist_ok=True)
    rendered = render_all()
    for stale in directory.glob("*.json"):
        if stale.name not in rendered:
            stale.unlink()
    paths = []
    for name, text in rendered.items():
        path = directory / name
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths


def json_value(value: Any) -> Any:
    """A decoded msgpack value as JSON: bytes become base64 strings, as in the JSON Schema."""
    if isinstance(value, bytes | bytearray | memoryview):
        return base64.b64encode(bytes(value)).decode("ascii")
    if isinstance(value, dict):
        return {str(k): json_value(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_value(v) for v in value]
    if isinstance(value, Enum):
        return value.value
    return value


def render_examples() -> dict[str, bytes]:
    """File name -> bytes: NAME.msgpack (the wire payload) and NAME.json for every example,
    and NAME.VARIANT.msgpack / .json for every variant."""
    out: dict[str, bytes] = {}
    named = [(type(m).schema_name, m) for m in example_messages()]
    for name, msg in [*named, *example_variants().items()]:
        if name.split(".")[0] != type(msg).schema_name:
            raise ValueError(f"example {name} is a {type(msg).schema_name}: name it after it")
        if f"{name}.msgpack" in out:
            raise ValueError(f"two examples named {name}: golden payloads need one per name")
        payload, _ = encode(msg)
        out[f"{name}.msgpack"] = payload
        text = json.dumps(json_value(msg.model_dump(mode="python")), indent=2, sort_keys=True)
        out[f"{name}.json"] = (text + "\n").encode("utf-8")
    return out


def write_examples(directory: Path = EXAMPLES_DIR) -> list[Path]:
    """Write every golden payload; remove those of messages that no longer exist."""
    directory.mkdir(parents=True, exist_ok=True)
    rendered = render_examples()
    for stale in [*directory.glob("*.msgpack"), *directory.glob("*.json")]:
        if stale.name not in rendered:
            stale.unlink()
    paths = []
    for name, data in rendered.items():
        path = directory / name
        path.write_bytes(data)
        paths.append(path)
    return paths
