"""Hypothesis strategies for hostile payloads of one message type, built on its golden example:
bytes that are not msgpack, msgpack of the wrong shape, the example with one field mutated (NaN,
inf, huge and negative numbers, huge strings, wrong-sized arrays and blobs, nesting 1000 deep,
missing and extra fields), and wrong schema names, versions or mimes in the encoding.

`verdict` says what the service must make of each one, with the same codec and size limit."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import msgpack
from hypothesis import strategies as st

from schemas.base import Message
from schemas.codec import DecodeError, blob_layout, decode, encode, encoding_of
from schemas.examples import example_messages, example_variants

#: 1000 one-element arrays inside each other around a nil: deeper than any unpacker should go.
DEEP = b"\x91" * 1000 + b"\xc0"
_HOLE = "\x00deixis-fuzz-hole\x00"


@dataclass(frozen=True)
class Payload:
    data: bytes
    encoding: str
    what: str  # which generator made it, for failure messages


def golden(cls: type[Message]) -> list[Message]:
    """Every golden example of `cls` (the main one and its variants)."""
    found = [m for m in example_messages() if type(m) is cls]
    found += [m for m in example_variants().values() if type(m) is cls]
    if not found:
        raise LookupError(f"no golden example of {cls.__name__} in schemas/examples.py")
    return found


def verdict(p: Payload, cls: type[Message], limit: int) -> str | None:
    """None when a service must take `p` as a `cls`, else the rejection kind it must count."""
    if len(p.data) > limit:
        return "too_large"
    try:
        decode(p.data, cls, p.encoding)
    except DecodeError as err:
        return err.kind
    return None


def _paths(value: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """Every place in a decoded message: map keys and list indices, nodes and leaves."""
    if prefix:
        yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _paths(v, (*prefix, i))


def _replaced(data: Any, path: tuple[Any, ...], new: Any) -> Any:
    if not path:
        return new
    head, rest = path[0], path[1:]
    if isinstance(data, dict):
        out = dict(data)
        out[head] = _replaced(data[head], rest, new)
        return out
    out_list = list(data)
    out_list[head] = _replaced(data[head], rest, new)
    return out_list


def _deleted(data: Any, path: tuple[Any, ...]) -> Any:
    if len(path) == 1:
        if isinstance(data, dict):
            return {k: v for k, v in data.items() if k != path[0]}
        return [v for i, v in enumerate(data) if i != path[0]]
    head = path[0]
    if isinstance(data, dict):
        return {**data, head: _deleted(data[head], path[1:])}
    return [_deleted(v, path[1:]) if i == head else v for i, v in enumerate(data)]


def _pack(data: Any) -> bytes:
    """msgpack, with any `_HOLE` string replaced by the 1000-deep nesting."""
    packed: bytes = msgpack.packb(data, use_bin_type=True)
    hole: bytes = msgpack.packb(_HOLE, use_bin_type=True)
    return packed.replace(hole, DEEP)


def _base(msg: Message) -> Any:
    return msgpack.unpackb(encode(msg)[0], raw=False)


_INTS = st.integers(min_value=-(2**63), max_value=2**64 - 1)  # what msgpack can carry
_ODD_NUMBERS = [
    float("nan"),
    float("inf"),
    float("-inf"),
    1e308,
    -1e308,
    2**63 - 1,
    -(2**63),
    2**64 - 1,
    -1,
    -1.0e9,
    0,
]
#: A replacement for one field: odd numbers, huge strings, wrong types, wrong sizes, deep nesting.
_REPLACEMENT = st.one_of(
    st.sampled_from(_ODD_NUMBERS),
    st.floats(allow_nan=True, allow_infinity=True),
    _INTS,
    st.sampled_from(["", "x" * 100_000, "\u00ff\u0000\ufffd"]),
    st.just("x" * (1 << 20)),  # over zenoh.max_payload_bytes for any message without images
    st.text(max_size=40),
    st.binary(max_size=64),
    st.sampled_from([None, True, [], {}, [1.0], [0.0] * 2, [0.0] * 7, [float("nan")] * 3]),
    st.lists(st.floats(), max_size=12),
    st.dictionaries(st.text(max_size=8), _INTS, max_size=3),
    st.just(_HOLE),
)


def payloads(cls: type[Message]) -> st.SearchStrategy[Payload]:
    """Hostile (and now and then valid) payloads for a subscriber of `cls`."""
    bases = [_base(m) for m in golden(cls)]
    right = encoding_of(cls)
    encodings = st.sampled_from([right, right, "", "zenoh/bytes", "application/octet-stream"])

    @st.composite
    def mutated(draw: st.DrawFn) -> Payload:
        base = draw(st.sampled_from(bases))
        paths = list(_paths(base))
        path = draw(st.sampled_from(paths))
        how = draw(st.sampled_from(["replace", "replace", "replace", "delete", "extra", "blob"]))
        if how == "delete":
            data = _deleted(base, path)
        elif how == "extra":
            data = {**base, draw(st.text(min_size=1, max_size=12)): draw(_REPLACEMENT)}
        elif how == "blob" and blob_layout(cls):
            size = draw(st.sampled_from([0, 1, 7, 23, 25, 4096]))
            data = _replaced(base, path, bytes(size))
        else:
            data = _replaced(base, path, draw(_REPLACEMENT))
        return Payload(_pack(data), draw(encodings), f"{how} {'.'.join(map(str, path))}")

    @st.composite
    def garbage(draw: st.DrawFn) -> Payload:
        data = draw(st.one_of(st.binary(max_size=256), st.just(DEEP), st.just(b"\x91" * 5000)))
        return Payload(data, draw(encodings), "bytes")

    shapes = st.recursive(
        st.one_of(st.none(), st.booleans(), _INTS, st.floats(), st.text(max_size=16)),
        lambda inner: (
            st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
        ),
        max_leaves=12,
    )

    @st.composite
    def wrong_shape(draw: st.DrawFn) -> Payload:
        return Payload(_pack(draw(shapes)), draw(encodings), "shape")

    @st.composite
    def wrong_encoding(draw: st.DrawFn) -> Payload:
        base = draw(st.sampled_from(bases))
        enc = draw(
            st.sampled_from(
                [
                    "application/msgpack;deixis.NotThere/1",
                    "application/msgpack;deixis.Frame/1",
                    "application/msgpack;deixis.People2D/1",
                    f"application/msgpack;deixis.{cls.schema_name}/{cls.schema_version + 1}",
                    f"application/msgpack;deixis.{cls.schema_name}/x",
                    "application/json",
                    "text/plain;deixis.Workspace/1",
                ]
            )
        )
        return Payload(_pack(base), enc, "encoding")

    @st.composite
    def valid(draw: st.DrawFn) -> Payload:
        return Payload(_pack(draw(st.sampled_from(bases))), right, "golden")

    return st.one_of(
        mutated(), mutated(), mutated(), garbage(), wrong_shape(), wrong_encoding(), valid()
    )
