"""The recorder's pure parts: restamping, the latest-value keys, the rosbag2 conversion."""

from __future__ import annotations

import typing
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from pydantic import BaseModel
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from schemas.base import Point3
from schemas.camera import Frame, Image
from schemas.codec import decode, encode
from schemas.examples import example_messages
from schemas.pointer import PointedPoint
from schemas.registry import BY_NAME, MESSAGE_TYPES
from services.mcaplog.writer import McapLogWriter
from services.recorder.export import export_rosbag2, ros_topic
from services.recorder.record import is_latest_value_key
from services.recorder.restamp import TIME_FIELDS, restamp

OFFSET = 1234.5


def _time_fields(cls: type[BaseModel], seen: set[type[BaseModel]]) -> set[str]:
    """Names of the Unix-time fields of a model and of the models inside it."""
    if cls in seen:
        return set()
    seen.add(cls)
    found: set[str] = set()
    for name, field in cls.model_fields.items():
        if "stamp" in name or name == "since":
            found.add(name)
        stack = [field.annotation]
        while stack:
            ann = stack.pop()
            if isinstance(ann, type) and issubclass(ann, BaseModel):
                found |= _time_fields(ann, seen)
            stack.extend(typing.get_args(ann))
    return found


def test_time_fields_are_every_stamp_field_of_the_schemas() -> None:
    seen: set[type[BaseModel]] = set()
    names = set().union(*(_time_fields(cls, seen) for cls in MESSAGE_TYPES))
    assert names == TIME_FIELDS


def _stamps(value: Any) -> list[float]:
    if isinstance(value, BaseModel):
        out: list[float] = []
        for name in type(value).model_fields:
            item = getattr(value, name)
            if name in TIME_FIELDS and isinstance(item, float) and item > 0:
                out.append(item)
            else:
                out += _stamps(item)
        return out
    if isinstance(value, list | tuple):
        return [s for v in value for s in _stamps(v)]
    return []


@pytest.mark.parametrize("msg", example_messages(), ids=lambda m: type(m).__name__)
def test_restamp_shifts_every_stamp_and_nothing_else(msg: Any) -> None:
    payload, enc = encode(msg)
    shifted = decode(restamp(payload, enc, OFFSET), BY_NAME[msg.schema_name], enc)
    before, after = _stamps(msg), _stamps(shifted)
    assert after == pytest.approx([s + OFFSET for s in before], abs=1e-6)
    dumped = shifted.model_dump()
    original = msg.model_dump()

    def unshift(a: Any, b: Any, key: str = "") -> None:
        if isinstance(a, dict):
            for k in a:
                unshift(a[k], b[k], k)
        elif isinstance(a, list | tuple):
            for x, y in zip(a, b, strict=True):
                unshift(x, y, key)
        elif key in TIME_FIELDS and isinstance(a, float) and a > 0:
            assert b == pytest.approx(a + OFFSET, abs=1e-6)
        else:
            assert a == b, key

    unshift(original, dumped)


def test_restamp_leaves_other_payloads_and_unset_stamps() -> None:
    assert restamp(b"\xff\xd8 jpeg", "image/jpeg", OFFSET) == b"\xff\xd8 jpeg"
    assert restamp(b"not msgpack \xc1", "application/msgpack;deixis.Say/1", OFFSET) == (
        b"not msgpack \xc1"
    )
    info = next(m for m in example_messages() if m.schema_name == "CameraInfo")
    info = info.model_copy(update={"stamp": 0.0})
    payload, enc = encode(info)
    assert decode(restamp(payload, enc, OFFSET), type(info), enc).stamp == 0.0


def test_latest_value_keys() -> None:
    assert is_latest_value_key("deixis/demo/camera/cam0/info")
    assert is_latest_value_key("deixis/demo/workspace")
    assert not is_latest_value_key("deixis/demo/camera/cam0/frame")
    assert not is_latest_value_key("deixis/demo/workspace/extra")


def test_ros_topic_names() -> None:
    assert ros_topic("deixis/demo/pointer/cam0/right") == "/deixis/demo/pointer/cam0/right"
    assert ros_topic("deixis/cell-1/camera/2nd.cam/frame") == "/deixis/cell_1/camera/_2nd_cam/frame"


def _frame(encoding: str) -> Frame:
    base = next(m for m in example_messages() if isinstance(m, Frame))
    rng = np.random.default_rng(3)
    h, w = base.info.height, base.info.width
    rgb = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    depth = rng.integers(0, 4000, (h, w), dtype=np.uint16)
    if encoding == "jpeg":
        ok, buf = cv2.imencode(".jpg", rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
        assert ok
        color = Image(encoding="jpeg", width=w, height=h, data=buf.tobytes())
    else:
        color = Image(encoding="rgb8", width=w, height=h, data=rgb.tobytes())
    return base.model_copy(
        update={
            "color": color,
            "depth": Image(encoding="z16", width=w, height=h, data=depth.astype("<u2").tobytes()),
        }
    )


def test_export_writes_points_and_images_that_read_back_equal(tmp_path: Path) -> None:
    point = next(m for m in example_messages() if isinstance(m, PointedPoint))
    assert point.valid and point.point is not None and point.point_workplane is not None
    invalid = point.model_copy(
        update={
            "valid": False,
            "point": None,
            "point_workplane": None,
            "point_robot": None,
            "reason": "no hit",
        }
    )
    frames = [_frame("rgb8"), _frame("jpeg")]
    rec = tmp_path / "r.mcap"
    with McapLogWriter(rec) as writer:
        for i, msg in enumerate([point, invalid, *frames]):
            key = (
                "deixis/demo/pointer/cam0/right"
                if isinstance(msg, PointedPoint)
                else "deixis/demo/camera/cam0/frame"
            )
            writer.write(key, *reversed(encode(msg)), log_time_ns=1_000 + i)  # type: ignore[misc]
    report = export_rosbag2(rec, tmp_path / "bag")
    assert report.error is None and report.skipped == {"point not valid": 1}
    store = get_typestore(Stores.ROS2_JAZZY)
    assert "storage_identifier: mcap" in (tmp_path / "bag" / "metadata.yaml").read_text()
    got: dict[str, list[Any]] = {}
    with Reader(tmp_path / "bag") as bag:
        assert bag.message_count == 7
        for conn, stamp, raw in bag.messages():
            got.setdefault(conn.topic, []).append(
                (conn.msgtype, stamp, store.deserialize_cdr(raw, conn.msgtype))
            )
    ((ptype, pstamp, cam),) = got["/deixis/demo/pointer/cam0/right"]
    ((_, _, wp),) = got["/deixis/demo/pointer/cam0/right/workplane"]
    ((_, _, rb),) = got["/deixis/demo/pointer/cam0/right/robot"]
    assert ptype == "geometry_msgs/msg/PointStamped" and pstamp == 1_000
    for ros, mine in ((cam, point.point), (wp, point.point_workplane), (rb, point.point_robot)):
        assert isinstance(mine, Point3)
        assert ros.header.frame_id == mine.frame
        assert (ros.point.x, ros.point.y, ros.point.z) == (mine.x, mine.y, mine.z)
        assert ros.header.stamp.sec + ros.header.stamp.nanosec * 1e-9 == pytest.approx(
            point.stamp, abs=1e-6
        )
    colors = got["/deixis/demo/camera/cam0/frame/color"]
    depths = got["/deixis/demo/camera/cam0/frame/depth"]
    assert len(colors) == len(depths) == 2
    for (itype, _, ros_c), (_, _, ros_d), frame in zip(colors, depths, frames, strict=True):
        assert itype == "sensor_msgs/msg/Image" and ros_c.header.frame_id == "camera:cam0"
        assert (ros_c.width, ros_c.height, ros_c.encoding) == (
            frame.info.width,
            frame.info.height,
            "rgb8",
        )
        rgb = ros_c.data.reshape(ros_c.height, ros_c.width, 3)
        if frame.color.encoding == "rgb8":
            assert rgb.tobytes() == bytes(frame.color.data)
        else:  # decoded by OpenCV: the same pixels OpenCV decodes
            decoded = cv2.imdecode(np.frombuffer(frame.color.data, np.uint8), cv2.IMREAD_COLOR)
            assert np.array_equal(rgb, decoded[:, :, ::-1])
        assert ros_d.encoding == "16UC1" and ros_d.is_bigendian == 0
        assert ros_d.step == ros_d.width * 2
        assert frame.depth is not None and ros_d.data.tobytes() == bytes(frame.depth.data)
