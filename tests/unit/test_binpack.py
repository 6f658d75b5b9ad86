"""The frame codec paths: msgpack's bytes exactly, arrays spliced in and viewed out, bad input
refused as msgpack refuses it."""

from __future__ import annotations

import math
import time
from typing import Any

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from schemas import binpack
from schemas.camera import CameraInfo, Frame, Image
from schemas.codec import DecodeError, _default, blob_layout, decode, encode, encoding_of
from schemas.examples import example_messages
from schemas.registry import MESSAGE_TYPES
from services.runtime.images import color_array, depth_array, depth_image, rgb_image


def reference_bytes(msg: Frame) -> bytes:
    """What the codec wrote before binpack: plain msgpack of the dump."""
    data = msg.model_dump(mode="python")
    return msgpack.packb(data, use_bin_type=True, default=_default)  # type: ignore[no-any-return]


def reference_decode(payload: bytes) -> Frame:
    """What the codec read before binpack: msgpack copies each bin, then validation."""
    return Frame.model_validate(msgpack.unpackb(payload, raw=False, strict_map_key=True))


def info(width: int, height: int) -> CameraInfo:
    return CameraInfo(
        camera_id="cam0",
        width=width,
        height=height,
        fx=600.0,
        fy=600.0,
        ppx=width / 2,
        ppy=height / 2,
        depth_scale=0.001,
        fps=30.0,
        source="synthetic",
        stamp=1.0,
    )


def frame_of(rgb: np.ndarray, depth: np.ndarray | None) -> Frame:
    h, w = rgb.shape[:2]
    return Frame(
        camera_id="cam0",
        seq=3,
        stamp=time.time(),
        info=info(w, h),
        color=rgb_image(rgb),
        depth=None if depth is None else depth_image(depth),
    )


def random_frame(width: int, height: int, with_depth: bool = True) -> Frame:
    rng = np.random.default_rng(width * 7919 + height)
    rgb = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    depth = rng.integers(0, 65536, (height, width), dtype=np.uint16) if with_depth else None
    return frame_of(rgb, depth)


def plain(value: Any) -> Any:
    """memoryviews as bytes, for comparing with msgpack's own output."""
    if isinstance(value, memoryview):
        return value.tobytes()
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


def outcome(unpack: Any, payload: bytes) -> tuple[str, Any]:
    """('ok', the value re-packed) or ('error', type and text): NaN-safe to compare."""
    try:
        value = unpack(payload)
    except Exception as exc:
        return "error", (type(exc).__name__, str(exc))
    return "ok", msgpack.packb(plain(value), use_bin_type=True)


def msgpack_unpackb(payload: bytes) -> Any:
    return msgpack.unpackb(payload, raw=False, strict_map_key=True)


# --- encode: the same bytes as msgpack ----------------------------------------------------------


@pytest.mark.parametrize(
    ("width", "height", "with_depth"),
    [(640, 480, True), (640, 480, False), (4, 2, True), (1, 1, True), (320, 240, True)],
)
def test_frame_payload_is_msgpack_byte_for_byte(width: int, height: int, with_depth: bool) -> None:
    frame = random_frame(width, height, with_depth)
    payload, encoding = encode(frame)
    assert encoding == encoding_of(Frame)
    assert payload == reference_bytes(frame)


@pytest.mark.parametrize("size", [0, 1, 255, 256, 65535, 65536, 70000])
def test_bin_headers_at_every_width_are_msgpack_s(size: int) -> None:
    data = bytes(range(256)) * (size // 256) + bytes(size % 256)
    assert binpack.bin_header(size) + data == msgpack.packb(data, use_bin_type=True)
    layout: binpack.Layout = {"a": {"data": None}}
    value = {"x": 1, "a": {"k": "v", "data": memoryview(data)}, "z": [1.5, None]}
    assert binpack.packb(value, _default, layout) == msgpack.packb(plain(value), use_bin_type=True)


def test_the_golden_frame_and_every_example_encode_as_before() -> None:
    for msg in example_messages():
        data = msg.model_dump(mode="python")
        assert encode(msg)[0] == msgpack.packb(data, use_bin_type=True, default=_default)


def test_only_frames_have_blobs() -> None:
    assert blob_layout(Frame) == {"color": {"data": None}, "depth": {"data": None}}
    assert [cls for cls in MESSAGE_TYPES if blob_layout(cls)] == [Frame]


_scalars = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**64 - 1)
    | st.floats(allow_nan=True)
    | st.text(max_size=40)
    | st.binary(max_size=300)
)
_values = st.recursive(
    _scalars,
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=5)
    ),
    max_leaves=20,
)


@settings(max_examples=300, deadline=None)
@given(
    st.dictionaries(st.text(max_size=8), _values, max_size=6),
    st.binary(max_size=600) | st.none() | st.integers(min_value=0, max_value=2**32),
    st.sampled_from(["bytes", "bytearray", "memoryview"]),
)
def test_spliced_maps_are_msgpack_byte_for_byte(
    outer: dict[str, Any], blob: bytes | int | None, kind: str
) -> None:
    """Whatever sits at a blob's place (bytes-like of any size, or not bytes at all)."""
    value: Any = blob
    if isinstance(blob, bytes):
        value = {"bytes": blob, "bytearray": bytearray(blob), "memoryview": memoryview(blob)}[kind]
    data = dict(outer)
    data["img"] = {"w": 1, "data": value}
    layout: binpack.Layout = {"img": {"data": None}, "absent": None}
    assert binpack.packb(data, _default, layout) == msgpack.packb(data, use_bin_type=True)


# --- decode: msgpack's values, bins as views ----------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(_values)
def test_views_reader_reads_what_msgpack_reads(value: Any) -> None:
    payload = msgpack.packb(value, use_bin_type=True)
    assert outcome(binpack.unpack_views, payload) == outcome(msgpack_unpackb, payload)


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=200))
def test_views_reader_refuses_what_msgpack_refuses(payload: bytes) -> None:
    assert outcome(binpack.unpack_views, payload) == outcome(msgpack_unpackb, payload)


def test_a_damaged_frame_reads_as_msgpack_reads_it() -> None:
    """Every truncation and many single-byte changes of a real (small) Frame payload."""
    payload = encode(random_frame(8, 4))[0]
    rng = np.random.default_rng(1)
    damaged = [payload[:n] for n in range(len(payload))]
    damaged += [payload + b"\x00", payload + payload]
    for _ in range(3000):
        at = int(rng.integers(0, len(payload)))
        damaged.append(payload[:at] + bytes([int(rng.integers(0, 256))]) + payload[at + 1 :])
    for bad in damaged:
        assert outcome(binpack.unpack_views, bad) == outcome(msgpack_unpackb, bad), bad.hex()


def test_ext_types_and_bytes_keys_are_msgpack_s() -> None:
    for value in (
        msgpack.ExtType(5, b"abc"),
        {b"k": 1, "s": [msgpack.ExtType(1, b"")]},
        {b"bin-key": b"bin-value"},
    ):
        payload = msgpack.packb(value, use_bin_type=True)
        assert binpack.unpack_views(payload) == msgpack_unpackb(payload)
    with pytest.raises(ValueError):  # strict_map_key: an int key is refused, as msgpack does
        binpack.unpack_views(msgpack.packb({1: 2}))


def test_bins_are_read_only_views_into_the_payload() -> None:
    payload = msgpack.packb({"a": b"\x01\x02\x03", "b": [b"xyz"]}, use_bin_type=True)
    got = binpack.unpack_views(payload)
    for view in (got["a"], got["b"][0]):
        assert isinstance(view, memoryview) and view.readonly and view.obj is payload
    assert got == {"a": b"\x01\x02\x03", "b": [b"xyz"]}


# --- the codec: frames decode without copying, and bad ones keep their kinds --------------------


def test_decoded_frame_arrays_equal_the_originals_and_share_the_payload() -> None:
    rng = np.random.default_rng(5)
    rgb = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    depth = rng.integers(0, 65536, (480, 640), dtype=np.uint16)
    payload, encoding = encode(frame_of(rgb, depth))
    got = decode(payload, Frame, encoding)
    assert got.depth is not None
    color, z = color_array(got.color), depth_array(got.depth)
    np.testing.assert_array_equal(color, rgb)
    np.testing.assert_array_equal(z, depth)
    payload_array = np.frombuffer(payload, np.uint8)
    assert np.shares_memory(color, payload_array) and np.shares_memory(z, payload_array)
    assert not color.flags.writeable and not z.flags.writeable
    assert got == reference_decode(payload)


def test_images_share_the_arrays_they_are_made_from() -> None:
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    depth = np.arange(6, dtype=np.uint16).reshape(2, 3)
    color, z16 = rgb_image(rgb), depth_image(depth)
    assert np.shares_memory(np.frombuffer(color.data, np.uint8), rgb)
    assert np.shares_memory(np.frombuffer(z16.data, np.uint8), depth)
    assert color.data == rgb.tobytes() and z16.data == depth.astype("<u2").tobytes()
    strided = np.ascontiguousarray(np.dstack([rgb] * 2)[:, :, ::2])  # made contiguous again
    assert rgb_image(np.dstack([rgb] * 2)[:, :, ::2]).data == strided.tobytes()


def test_a_blob_is_bytes_or_a_contiguous_byte_view() -> None:
    words = np.arange(4, dtype="<u2")
    image = Image(encoding="z16", width=2, height=2, data=words.data)
    assert isinstance(image.data, memoryview) and len(image.data) == 8 and image.data.readonly
    assert Image(encoding="mono8", width=1, height=3, data="abc").data == b"abc"  # as pydantic did
    assert isinstance(Image(encoding="mono8", width=1, height=1, data=bytearray(1)).data, bytes)
    with pytest.raises(ValueError, match="C-contiguous"):
        Image(encoding="mono8", width=2, height=1, data=memoryview(bytes(4))[::2])
    with pytest.raises(ValueError, match="needs 8 bytes"):
        Image(encoding="z16", width=2, height=2, data=memoryview(bytes(7)))


def test_a_blob_dumps_as_bytes_in_json() -> None:
    image = Image(encoding="mono8", width=2, height=1, data=memoryview(b"hi"))
    assert (
        image.model_dump_json()
        == Image(encoding="mono8", width=2, height=1, data=b"hi").model_dump_json()
    )
    assert image.model_dump()["data"] is image.data  # python dumps keep the view


def _frame_payload_dict() -> dict[str, Any]:
    return msgpack_unpackb(encode(random_frame(4, 2))[0])  # type: ignore[no-any-return]


@pytest.mark.parametrize(
    ("damage", "kind"),
    [
        (lambda d: d["color"].update(width=5), "size_mismatch"),
        (lambda d: d["depth"].update(data=d["depth"]["data"][:-2]), "size_mismatch"),
        (lambda d: d["color"].update(data="not bin but str"), "size_mismatch"),
        (lambda d: d["info"].update(fx=math.nan), "non_finite"),
        (lambda d: d.update(surprise=1), "wrong_schema"),
        (lambda d: d.pop("color"), "wrong_schema"),
        (lambda d: d["color"].update(data=12), "invalid"),
        (lambda d: d["color"].update(data=[1, 2]), "invalid"),
        (lambda d: d.update(seq=-1), "invalid"),
    ],
)
def test_bad_frames_keep_their_kinds(damage: Any, kind: str) -> None:
    d = _frame_payload_dict()
    damage(d)
    payload = msgpack.packb(d, use_bin_type=True)
    with pytest.raises(DecodeError) as err:
        decode(payload, Frame, encoding_of(Frame))
    assert err.value.kind == kind
    with pytest.raises(Exception) as ref:  # the same verdict as plain msgpack + pydantic
        reference_decode(payload)
    assert type(ref.value).__name__ == "ValidationError"


def test_a_broken_frame_payload_is_not_msgpack_with_msgpack_s_words() -> None:
    payload = encode(random_frame(4, 2))[0]
    for bad in (payload[:-1], payload[:10], payload + b"\x01", b"\xc1"):
        with pytest.raises(DecodeError) as err:
            decode(bad, Frame)
        assert err.value.kind == "not_msgpack"
        with pytest.raises(Exception) as ref:
            msgpack_unpackb(bad)
        assert err.value.detail == f"{type(ref.value).__name__}: {ref.value}"
