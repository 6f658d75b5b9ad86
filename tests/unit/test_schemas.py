"""The wire contract: every message round-trips, bad payloads fail with a countable kind."""

from __future__ import annotations

import math

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from schemas import keys
from schemas.camera import CameraInfo, Frame, Image
from schemas.codec import DecodeError, decode, encode, encoding_of, parse_encoding
from schemas.examples import example_messages
from schemas.pointer import PointedPoint
from schemas.pose import BLAZEPOSE33, COCO17, LAYOUTS, People2D
from schemas.registry import BY_NAME, MESSAGE_TYPES


def test_every_message_type_has_an_example_and_round_trips() -> None:
    examples = example_messages()
    assert {type(m) for m in examples} == set(MESSAGE_TYPES)
    for msg in examples:
        payload, encoding = encode(msg)
        assert encoding == f"application/msgpack;deixis.{msg.schema_name}/{msg.schema_version}"
        assert decode(payload, type(msg), encoding) == msg


def test_payload_is_a_map_with_field_names() -> None:
    msg = next(m for m in example_messages() if isinstance(m, PointedPoint))
    data = msgpack.unpackb(encode(msg)[0])
    assert isinstance(data, dict)
    assert data["hand"] == msg.hand and data["point"]["frame"] == msg.point.frame  # type: ignore[union-attr]


def test_schema_names_are_unique() -> None:
    assert len(BY_NAME) == len(MESSAGE_TYPES)


def _frame_dict() -> dict:  # type: ignore[type-arg]
    msg = next(m for m in example_messages() if isinstance(m, Frame))
    return msgpack.unpackb(encode(msg)[0])  # type: ignore[no-any-return]


@pytest.mark.parametrize(
    ("payload", "kind"),
    [
        (b"\xc1 not msgpack", "not_msgpack"),
        (msgpack.packb([1, 2, 3]), "wrong_schema"),
        (msgpack.packb({"text": "hello"}), "wrong_schema"),
    ],
)
def test_bad_payloads_have_kinds(payload: bytes, kind: str) -> None:
    with pytest.raises(DecodeError) as err:
        decode(payload, Frame)
    assert err.value.kind == kind


def test_non_finite_numbers_are_rejected() -> None:
    for bad in (math.nan, math.inf, -math.inf):
        d = _frame_dict()
        d["info"]["fx"] = bad
        with pytest.raises(DecodeError) as err:
            decode(msgpack.packb(d), Frame)
        assert err.value.kind == "non_finite"


def test_image_size_must_match_header() -> None:
    d = _frame_dict()
    d["color"]["width"] += 1
    with pytest.raises(DecodeError) as err:
        decode(msgpack.packb(d), Frame)
    assert err.value.kind == "size_mismatch"
    d = _frame_dict()
    d["depth"]["data"] = d["depth"]["data"][:-2]
    with pytest.raises(DecodeError) as err:
        decode(msgpack.packb(d), Frame)
    assert err.value.kind == "size_mismatch"


def test_encoding_names_the_schema_and_a_mismatch_is_refused() -> None:
    msg = next(m for m in example_messages() if isinstance(m, Frame))
    payload, encoding = encode(msg)
    with pytest.raises(DecodeError) as err:
        decode(payload, People2D, encoding)
    assert err.value.kind == "wrong_schema"
    with pytest.raises(DecodeError) as err:
        decode(payload, Frame, "application/msgpack;deixis.Frame/99")
    assert err.value.kind == "wrong_version"
    with pytest.raises(DecodeError) as err:
        decode(payload, Frame, "application/json")
    assert err.value.kind == "wrong_encoding"
    assert parse_encoding(encoding_of(Frame)) == ("application/msgpack", "Frame", 1)


def test_unknown_fields_are_refused() -> None:
    d = _frame_dict()
    d["surprise"] = 1
    with pytest.raises(DecodeError):
        decode(msgpack.packb(d), Frame)


def test_encode_refuses_an_invalid_message() -> None:
    info = CameraInfo(
        camera_id="c", width=2, height=2, fx=1, fy=1, ppx=1, ppy=1, depth_scale=0.001, fps=30
    )
    frame = Frame(
        camera_id="c",
        seq=0,
        stamp=0.0,
        info=info,
        color=Image(encoding="rgb8", width=2, height=2, data=bytes(12)),
    )
    frame.seq = -1  # assignment is not validated; encode must catch it
    with pytest.raises(ValueError):
        encode(frame)


@given(st.binary(max_size=256))
def test_decode_never_raises_anything_but_decode_error(payload: bytes) -> None:
    try:
        decode(payload, PointedPoint)
    except DecodeError:
        pass


def test_keys_are_built_from_safe_chunks() -> None:
    assert keys.camera_frame("demo", "cam0") == "deixis/demo/camera/cam0/frame"
    assert keys.pointer_hand("demo", "cam0", "left") == "deixis/demo/pointer/cam0/left"
    assert keys.action_key(keys.snap_action("demo", "gesture-pick"), "send_goal") == (
        "deixis/demo/snap/gesture-pick/_action/send_goal"
    )
    assert keys.alive("demo", "pose", "host-1") == "deixis/demo/@alive/pose/host-1"
    for bad in ("a/b", "*", "x y", "", "$*", "a#"):
        with pytest.raises(ValueError):
            keys.camera_frame("demo", bad)
    with pytest.raises(ValueError):
        keys.pointer_hand("demo", "cam0", "middle")  # type: ignore[arg-type]


def test_checked_in_json_schema_is_current() -> None:
    from cli.schema_cmd import stale_files

    assert stale_files() == [], "run `deixis schema` and commit schemas/json"


def test_keypoints_must_belong_to_the_layout() -> None:
    people = next(m for m in example_messages() if isinstance(m, People2D))
    assert LAYOUTS["blazepose33"][:1] == ("nose",) and len(LAYOUTS["blazepose33"]) == 33
    # COCO-17's joints keep their names in BlazePose's layout: code asking for them works on both.
    assert set(COCO17) <= set(BLAZEPOSE33)
    data = people.model_dump()
    data["people"][0]["keypoints"]["right_index"] = {"u": 2.8, "v": 1.7, "score": 0.7}
    with pytest.raises(ValidationError, match=r"not in layout coco17: \['right_index'\]"):
        People2D.model_validate(data)
    blaze = People2D.model_validate({**data, "layout": "blazepose33"})
    assert "right_index" in blaze.people[0].keypoints
    data["people"][0]["keypoints"]["neck"] = {"u": 2.0, "v": 0.4, "score": 0.7}
    with pytest.raises(ValidationError, match=r"not in layout blazepose33: \['neck'\]"):
        People2D.model_validate({**data, "layout": "blazepose33"})
    with pytest.raises(ValidationError, match="layout"):
        People2D.model_validate({**data, "layout": "openpose18"})


def test_nesting_1000_deep_in_a_field_is_invalid_at_any_stack_depth() -> None:
    """Found by the fuzz test: a 1000-deep list in an enum field made pydantic's error report
    recurse past the stack limit when decoding ran deep in the event loop (a RecursionError, not
    counted). The nesting is now refused as too deep before any error report, however deep the
    caller is."""
    from schemas.action import GoalStatusArray

    good = next(m for m in example_messages() if isinstance(m, GoalStatusArray))
    data = msgpack.unpackb(encode(good)[0])
    hole = "\x00hole\x00"
    data["statuses"][0]["status"] = hole
    payload = msgpack.packb(data).replace(msgpack.packb(hole), b"\x91" * 1000 + b"\xc0")

    def at_depth(n: int) -> DecodeError:
        if n:
            return at_depth(n - 1)
        with pytest.raises(DecodeError) as err:
            decode(payload, GoalStatusArray)
        return err.value

    for depth in (0, 200, 600):
        err = at_depth(depth)
        assert err.kind == "invalid" and "nested deeper" in err.detail, err
    ok = msgpack.unpackb(encode(good)[0])
    assert decode(msgpack.packb(ok), GoalStatusArray) == good


def test_only_models_with_free_form_fields_need_the_depth_walk_after_validating() -> None:
    """A payload that validates against typed fields is as shallow as its types; one with a
    free-form field (an action envelope's `goal: dict[str, Any]`) is walked before it is
    accepted, so nesting too deep there is refused too."""
    from schemas.action import GoalRequest
    from schemas.codec import has_free_form_fields
    from schemas.pointer import PointedPoint

    assert not has_free_form_fields(PointedPoint)
    assert has_free_form_fields(GoalRequest)
    good = next(m for m in example_messages() if isinstance(m, GoalRequest))
    data = msgpack.unpackb(encode(good)[0])
    deep: object = 1
    for _ in range(40):
        deep = [deep]
    data["goal"]["deep"] = deep
    with pytest.raises(DecodeError) as err:
        decode(msgpack.packb(data), GoalRequest)
    assert err.value.kind == "invalid" and "nested deeper" in err.value.detail
