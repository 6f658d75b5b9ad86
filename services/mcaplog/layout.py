"""How a Zenoh sample becomes an MCAP message in deixis's recordings (and back).

Topic = the Zenoh key. A deixis message (`application/msgpack;deixis.Name/V`) goes on a channel
with message encoding `msgpack` and the message's JSON Schema (the same text as
`schemas/json/Name.json`); anything else (the projection JPEG, a plain put) gets a schema-less
channel whose message encoding is the Zenoh encoding's MIME type. The full Zenoh encoding string
is kept in the channel metadata, so replay puts every sample back with exactly its encoding.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

from schemas.binpack import unpack_views
from schemas.codec import MSGPACK_MIME, parse_encoding
from schemas.export import render_all

#: MCAP's well-known message encoding for msgpack payloads.
MSGPACK_ENCODING = "msgpack"
#: The schema encoding of deixis's schemas.
SCHEMA_ENCODING = "jsonschema"
#: Channel metadata key holding the sample's Zenoh encoding string.
ZENOH_ENCODING = "zenoh_encoding"
#: MCAP header profile of deixis recordings.
PROFILE = "deixis"
#: Message encoding of a channel whose samples had no encoding at all.
UNSPECIFIED = "zenoh/bytes"


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    """What an MCAP channel of one (key, Zenoh encoding) looks like."""

    topic: str
    message_encoding: str
    schema_name: str | None  # a deixis message, else None (schema-less)
    zenoh_encoding: str


def channel_spec(key: str, encoding: str) -> ChannelSpec:
    """The channel for samples on `key` with Zenoh encoding `encoding`."""
    mime, name, version = parse_encoding(encoding)
    if mime == MSGPACK_MIME and name is not None and version is not None:
        if f"{name}.json" in _schemas():
            return ChannelSpec(key, MSGPACK_ENCODING, name, encoding)
    if mime == MSGPACK_MIME:
        return ChannelSpec(key, MSGPACK_ENCODING, None, encoding)
    return ChannelSpec(key, mime or UNSPECIFIED, None, encoding)


def load_schemas() -> None:
    """Render the JSON Schemas now (pydantic takes ~0.1 s, holding the GIL): a recorder does it
    before it subscribes, or the first samples' receive times wait for it."""
    _schemas()


def schema_text(name: str) -> bytes:
    """The JSON Schema of message `name`, as `deixis schema` writes it."""
    return _schemas()[f"{name}.json"].encode("utf-8")


@functools.cache
def _schemas() -> dict[str, str]:
    return render_all()


def stamp_of(payload: bytes, encoding: str) -> float | None:
    """The `stamp` (Unix seconds) a deixis message carries at its top level, else None.

    Frames are read with views (no copy of their images); anything unreadable is None: the
    recorder records bytes, it does not judge them.
    """
    mime, name, _ = parse_encoding(encoding)
    if mime != MSGPACK_MIME or name is None:
        return None
    try:
        data = unpack_views(payload)
    except Exception:
        return None
    if not isinstance(data, dict):
        return None
    stamp = data.get("stamp")
    if isinstance(stamp, int | float) and not isinstance(stamp, bool) and stamp > 0:
        return float(stamp)
    return None
