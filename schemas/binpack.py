"""msgpack for messages that carry large bin fields (frames), without copying those fields.

The wire bytes are exactly msgpack's. `packb` splices each bin value at a known place (a
message's `Blob` fields) into the payload with one copy; msgpack copies it into a growing buffer,
then again into the result. `unpack_views` reads a payload with every bin value a read-only
memoryview into it; msgpack copies each into new bytes. Anything the small reader does not know
(ext types) or that is not well-formed goes to msgpack itself, so values and errors are msgpack's
in every case.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from typing import Any

import msgpack

_BYTES_LIKE = (bytes, bytearray, memoryview)  # a tuple: isinstance on a union is much slower
_BIN8, _BIN16, _BIN32 = 0xC4, 0xC5, 0xC6
_U16 = struct.Struct(">H")
_U32 = struct.Struct(">I")


def bin_header(size: int) -> bytes:
    """The header msgpack (use_bin_type) writes before `size` bytes of bin data."""
    if size < 0x100:
        return bytes((_BIN8, size))
    if size < 0x10000:
        return bytes((_BIN16,)) + _U16.pack(size)
    if size < 0x100000000:
        return bytes((_BIN32,)) + _U32.pack(size)
    raise ValueError(f"bin of {size} bytes does not fit msgpack")


#: Where bin values sit in a map: key -> None (the value is bin data) or a nested layout.
Layout = Mapping[str, "Layout | None"]


def packb(data: Any, default: Callable[[Any], Any], layout: Layout) -> bytes:
    """Byte for byte `msgpack.packb(data, use_bin_type=True, default=default)`.

    The maps on `layout`'s paths are walked, all else goes through one msgpack Packer; each
    bytes-like value at a leaf (None) gets its header written here and its buffer joined in, so its
    bytes are copied once, into the result.
    """
    packer = msgpack.Packer(use_bin_type=True, default=default, autoreset=False, buf_size=4096)
    parts: list[bytes | memoryview] = []

    def walk(value: Any, where: Layout | None) -> None:
        if where is None:
            if isinstance(value, _BYTES_LIKE):
                view = memoryview(value)
                if view.c_contiguous:  # msgpack refuses the others: let it say so
                    parts.append(packer.bytes())
                    packer.reset()
                    parts.append(bin_header(view.nbytes))
                    parts.append(view)
                    return
        elif isinstance(value, dict):
            packer.pack_map_header(len(value))
            for key, item in value.items():
                packer.pack(key)
                if key in where:
                    walk(item, where[key])
                else:
                    packer.pack(item)
            return
        packer.pack(value)

    walk(data, layout)
    parts.append(packer.bytes())
    return b"".join(parts)


class _NotMine(Exception):
    """Input the small reader leaves to msgpack: an ext type, or not well-formed."""


def unpack_views(payload: bytes) -> Any:
    """`msgpack.unpackb(payload, raw=False, strict_map_key=True)`, bin values as memoryviews.

    Each bin value is a read-only memoryview slice of `payload` (which it keeps alive); map keys
    stay str or bytes. Ext types and malformed input are handed to msgpack, which returns its
    value or raises its error, so nothing is accepted here that msgpack would refuse.
    """
    buf = payload if type(payload) is bytes else bytes(payload)
    try:
        value, end = _read(buf, memoryview(buf), 0)
        if end != len(buf):
            raise _NotMine("extra data")
    except (_NotMine, IndexError, struct.error, UnicodeDecodeError, RecursionError):
        return msgpack.unpackb(buf, raw=False, strict_map_key=True)
    return value


_CONSTANTS: dict[int, Any] = {0xC0: None, 0xC2: False, 0xC3: True}
#: Fixed-size scalars: type byte -> (struct, size).
_SCALARS = {
    0xCA: (struct.Struct(">f"), 4),
    0xCB: (struct.Struct(">d"), 8),
    0xCC: (struct.Struct(">B"), 1),
    0xCD: (struct.Struct(">H"), 2),
    0xCE: (struct.Struct(">I"), 4),
    0xCF: (struct.Struct(">Q"), 8),
    0xD0: (struct.Struct(">b"), 1),
    0xD1: (struct.Struct(">h"), 2),
    0xD2: (struct.Struct(">i"), 4),
    0xD3: (struct.Struct(">q"), 8),
}
#: Lengths of bin, str, array and map: type byte -> (struct, size).
_LENGTHS = {
    0xC4: (struct.Struct(">B"), 1),
    0xC5: _SCALARS[0xCD],
    0xC6: _SCALARS[0xCE],
    0xD9: (struct.Struct(">B"), 1),
    0xDA: _SCALARS[0xCD],
    0xDB: _SCALARS[0xCE],
    0xDC: _SCALARS[0xCD],
    0xDD: _SCALARS[0xCE],
    0xDE: _SCALARS[0xCD],
    0xDF: _SCALARS[0xCE],
}
_FLOAT64 = _SCALARS[0xCB][0]


def _read(buf: bytes, view: memoryview, pos: int) -> tuple[Any, int]:
    """One msgpack value at `pos`: (value, position after it). Common types first."""
    b = buf[pos]
    if b < 0x80:  # positive fixint
        return b, pos + 1
    if 0xA0 <= b <= 0xBF:  # fixstr
        end = pos + 1 + (b & 0x1F)
        if end > len(buf):
            raise _NotMine("truncated")
        return buf[pos + 1 : end].decode(), end
    if b == 0xCB:
        return _FLOAT64.unpack_from(buf, pos + 1)[0], pos + 9
    if b <= 0x8F:
        return _read_map(buf, view, pos + 1, b & 0x0F)
    if b <= 0x9F:
        return _read_array(buf, view, pos + 1, b & 0x0F)
    if b >= 0xE0:  # negative fixint
        return b - 0x100, pos + 1
    if b in _CONSTANTS:
        return _CONSTANTS[b], pos + 1
    scalar = _SCALARS.get(b)
    if scalar is not None:
        return scalar[0].unpack_from(buf, pos + 1)[0], pos + 1 + scalar[1]
    length = _LENGTHS.get(b)
    if length is None:
        raise _NotMine(f"type byte 0x{b:02x}")  # 0xc1 (never used) and the ext types
    (size,) = length[0].unpack_from(buf, pos + 1)
    pos += 1 + length[1]
    if b >= 0xDE:
        return _read_map(buf, view, pos, size)
    if b >= 0xDC:
        return _read_array(buf, view, pos, size)
    end = pos + size
    if end > len(buf):
        raise _NotMine("truncated")
    if b <= _BIN32:
        return view[pos:end], end
    return buf[pos:end].decode(), end


def _read_array(buf: bytes, view: memoryview, pos: int, count: int) -> tuple[list[Any], int]:
    items = []
    for _ in range(count):
        item, pos = _read(buf, view, pos)
        items.append(item)
    return items, pos


def _read_map(buf: bytes, view: memoryview, pos: int, count: int) -> tuple[dict[Any, Any], int]:
    out: dict[Any, Any] = {}
    key: Any
    for _ in range(count):
        b = buf[pos]
        if 0xA0 <= b <= 0xBF:  # a fixstr key, the usual case
            end = pos + 1 + (b & 0x1F)
            if end > len(buf):
                raise _NotMine("truncated")
            key, pos = buf[pos + 1 : end].decode(), end
        else:
            key, pos = _read(buf, view, pos)
            if isinstance(key, memoryview):
                key = key.tobytes()  # strict_map_key allows bytes keys; views are not
            elif not isinstance(key, str):
                raise _NotMine("map key is neither str nor bytes")
        out[key], pos = _read(buf, view, pos)
    return out, pos
