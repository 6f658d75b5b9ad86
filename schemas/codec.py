"""msgpack codec: named-field maps, validated both ways, schema id in the Zenoh encoding.

Decoding never raises anything but `DecodeError`, whose `kind` is what services count.
Messages with `Blob` fields (frames) take `schemas.binpack`: the same bytes on the wire, their
arrays copied once on encode and not at all on decode.
"""

from __future__ import annotations

import functools
import math
import types
import typing
from typing import Any, TypeVar

import msgpack
from pydantic import ValidationError

from schemas import binpack
from schemas.base import Message, Model, is_blob

MSGPACK_MIME = "application/msgpack"
#: Encodings that say nothing about the payload (a plain put from any client): decode and see.
UNSPECIFIED_MIMES = frozenset({"", "zenoh/bytes", "application/octet-stream"})

M = TypeVar("M", bound=Message)
#: Deepest nesting of maps and lists a payload may have (the deepest message, a goal's feedback
#: envelope, has 5): deeper ones are refused as `invalid` before pydantic reports why they fail
#: (its error reports would recurse through them and overflow the stack, at a depth that varies
#: with the caller), and before a message with free-form fields (`Any`) is accepted.
MAX_DEPTH = 32


class DecodeError(ValueError):
    """A payload that cannot become the expected message. `kind` is a short, countable reason."""

    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(f"{kind}: {detail}")
        self.kind = kind
        self.detail = detail


class EncodeError(ValueError):
    """A message that does not satisfy its own schema (a bug in the producer)."""


def encoding_of(cls: type[Message]) -> str:
    """The Zenoh encoding string, e.g. `application/msgpack;deixis.Frame/1`."""
    return f"{MSGPACK_MIME};{cls.schema_id()}"


def parse_encoding(encoding: str) -> tuple[str, str | None, int | None]:
    """Split an encoding into (mime, schema name, version); name/version None when absent."""
    mime, _, schema = encoding.partition(";")
    if not schema.startswith("deixis."):
        return mime, None, None
    name, _, version = schema[len("deixis.") :].partition("/")
    try:
        return mime, name, int(version)
    except ValueError:
        return mime, name, None


def encode(msg: Message) -> tuple[bytes, str]:
    """Validate and pack a message; returns (payload, encoding)."""
    data = msg.model_dump(mode="python")
    try:
        type(msg).model_validate(data)
    except ValidationError as exc:
        raise EncodeError(f"{type(msg).__name__} does not validate: {exc}") from exc
    return _pack(type(msg), data), encoding_of(type(msg))


def encode_unchecked(msg: Message) -> tuple[bytes, str]:
    """Pack without validating: what a faulty producer would send. Only for fault injection
    (camera.faults), so that subscribers meet a bad message on the wire."""
    return _pack(type(msg), msg.model_dump(mode="python")), encoding_of(type(msg))


def _pack(cls: type[Message], data: dict[str, Any]) -> bytes:
    layout = blob_layout(cls)
    return binpack.packb(data, _default, layout) if layout else packb(data)


@functools.cache
def blob_layout(cls: type[Model]) -> binpack.Layout:
    """Where a model's `Blob` fields sit in its dump ({} when it has none), from its fields.

    Fields and nested models (optional or in unions) are followed; blobs inside lists are not,
    msgpack packs those.
    """
    layout: dict[str, binpack.Layout | None] = {}
    for name, field in cls.model_fields.items():
        if is_blob(field):
            layout[name] = None
            continue
        annotation = field.annotation
        union = typing.get_origin(annotation) in (typing.Union, types.UnionType)
        for arg in typing.get_args(annotation) if union else (annotation,):
            if isinstance(arg, type) and issubclass(arg, Model):
                inner = blob_layout(arg)
                if inner:  # a union of models: the places of all their blobs
                    known = layout.get(name)
                    layout[name] = {**known, **inner} if known else inner
    return layout


def packb(data: Any) -> bytes:
    """msgpack with bin types, enums as their values."""
    return msgpack.packb(data, use_bin_type=True, default=_default)  # type: ignore[no-any-return]


def _default(obj: Any) -> Any:
    value = getattr(obj, "value", None)
    if value is not None:
        return value
    raise TypeError(f"cannot pack {type(obj).__name__}")


def unpackb(payload: bytes, views: bool = False) -> Any:
    """msgpack to Python, as a `DecodeError('not_msgpack')` when it is not msgpack.

    `views`: bin values become read-only memoryviews into `payload` instead of copies.
    """
    try:
        if views:
            return binpack.unpack_views(payload)
        return msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types
        raise DecodeError("not_msgpack", f"{type(exc).__name__}: {exc}") from exc


def decode(payload: bytes, cls: type[M], encoding: str | None = None) -> M:
    """Unpack and validate `payload` as `cls`, checking the schema named by the encoding if any."""
    if encoding:
        mime, name, version = parse_encoding(encoding)
        if mime not in UNSPECIFIED_MIMES and mime != MSGPACK_MIME:
            raise DecodeError("wrong_encoding", f"expected {MSGPACK_MIME}, got {mime!r}")
        if name is not None and name != cls.schema_name:
            raise DecodeError("wrong_schema", f"expected {cls.schema_id()}, got deixis.{name}")
        if version is not None and version != cls.schema_version:
            raise DecodeError(
                "wrong_version", f"expected {cls.schema_id()}, got deixis.{name}/{version}"
            )
    data = unpackb(payload, views=bool(blob_layout(cls)))
    if not isinstance(data, dict):
        raise DecodeError("wrong_schema", f"expected a map, got {type(data).__name__}")
    # The depth walk costs as much as the validation: a message that validates against typed
    # fields only is as shallow as its types, so only a failure or a free-form field needs it.
    try:
        msg = cls.model_validate(data)
    except ValidationError as exc:
        if too_deep(data, MAX_DEPTH):
            raise _too_deep_error() from None
        raise DecodeError(_kind_of(exc), _summary(exc)) from exc
    except RecursionError as exc:  # validating a deep payload deep in a caller's stack
        if too_deep(data, MAX_DEPTH):
            raise _too_deep_error() from None
        raise DecodeError("invalid", "too deep to validate") from exc
    if has_free_form_fields(cls) and too_deep(data, MAX_DEPTH):
        raise _too_deep_error()
    return msg


def _too_deep_error() -> DecodeError:
    return DecodeError("invalid", f"nested deeper than {MAX_DEPTH} maps and lists")


@functools.cache
def has_free_form_fields(cls: type[Model]) -> bool:
    """Whether a model (with the models in its fields) takes `Any` or extra fields anywhere: a
    payload that validates may then nest as deep as it likes."""
    if cls.model_config.get("extra") != "forbid":
        return True
    return any(_free_form(field.annotation, {cls}) for field in cls.model_fields.values())


def _free_form(annotation: Any, seen: set[type]) -> bool:
    if annotation is Any or annotation is object:
        return True
    if isinstance(annotation, type) and issubclass(annotation, Model):
        if annotation in seen:
            return False
        return annotation.model_config.get("extra") != "forbid" or any(
            _free_form(f.annotation, seen | {annotation}) for f in annotation.model_fields.values()
        )
    return any(_free_form(arg, seen) for arg in typing.get_args(annotation))


def too_deep(data: Any, limit: int) -> bool:
    """Whether maps and lists nest more than `limit` deep (iterative: no recursion to overflow)."""
    stack: list[tuple[Any, int]] = [(data, 1)]
    while stack:
        value, depth = stack.pop()
        if depth > limit:
            return True
        if isinstance(value, dict):
            stack.extend((v, depth + 1) for v in value.values() if isinstance(v, dict | list))
        elif isinstance(value, list):
            stack.extend((v, depth + 1) for v in value if isinstance(v, dict | list))
    return False


def _kind_of(exc: ValidationError) -> str:
    """Name the most telling problem: non-finite numbers and size mismatches are their own kinds."""
    kinds = {str(err.get("type", "")) for err in exc.errors()}
    messages = " ".join(str(err.get("msg", "")) for err in exc.errors())
    if "finite_number" in kinds or any(
        isinstance(err.get("input"), float) and not math.isfinite(err["input"])
        for err in exc.errors()
    ):
        return "non_finite"
    if ("needs" in messages and "bytes" in messages) or "does not match" in messages:
        return "size_mismatch"
    if kinds & {"missing", "extra_forbidden"}:
        return "wrong_schema"
    return "invalid"


def _summary(exc: ValidationError) -> str:
    parts = []
    for err in exc.errors()[:3]:
        loc = ".".join(str(p) for p in err.get("loc", ())) or "<root>"
        parts.append(f"{loc}: {err.get('msg', '')}")
    more = exc.error_count() - 3
    return "; ".join(parts) + (f" (+{more} more)" if more > 0 else "")
