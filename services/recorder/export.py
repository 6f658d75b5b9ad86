"""A deixis recording as a rosbag2 bag (MCAP storage) for ROS 2 users, CDR by `rosbags`.

What is exported, one ROS topic per deixis key (the key with a leading slash, characters ROS
names do not allow as `_`):

- PointedPoint keys (`pointer/{cam}/{hand}`, and each mode's `.../{mode}`): the valid points as
  `geometry_msgs/msg/PointStamped`, `point` (camera frame, frame_id `camera:{cam}`) on the key's
  topic, `point_workplane` (frame_id `workplane`) on `{topic}/workplane` and, once a robot frame
  is known, `point_robot` (frame_id `robot_base`) on `{topic}/robot`; header stamp = the
  point's `stamp`. Invalid points (no hit) have no point and are skipped (counted).
- Frame keys (`camera/{cam}/frame`): colour on `{topic}/color` as `sensor_msgs/msg/Image`
  (rgb8, bgr8, mono8 as they are; JPEG decoded to rgb8 with OpenCV), aligned depth on
  `{topic}/depth` (16UC1, little-endian, device units: multiply by the frame's `depth_scale`
  for metres); frame_id `camera:{cam}`, header stamp = the frame's capture `stamp`.

Bag time = the recording's log time (when the recorder received the sample).
"""

from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from schemas.base import Point3, camera_frame
from schemas.camera import Frame, Image
from schemas.codec import DecodeError, decode, parse_encoding
from schemas.pointer import PointedPoint
from services.mcaplog.reader import RecordingError, read_samples
from services.runtime.images import ImageError, color_array, depth_array

POINT_TYPE = "geometry_msgs/msg/PointStamped"
IMAGE_TYPE = "sensor_msgs/msg/Image"
#: ROS 2 encodings of deixis's raw colour encodings (JPEG is decoded to rgb8 first).
ROS_COLOR = {"rgb8": "rgb8", "bgr8": "bgr8", "mono8": "mono8"}
_NOT_ROS = re.compile(r"[^A-Za-z0-9_/]")


def ros_topic(key: str) -> str:
    """A Zenoh key as a ROS 2 topic name: `/` + key, other characters `_`, no token starting
    with a digit."""
    tokens = [_NOT_ROS.sub("_", t) for t in key.split("/")]
    return "/" + "/".join(f"_{t}" if t[:1].isdigit() else t for t in tokens)


def ros_time(store: Any, stamp: float) -> Any:
    """builtin_interfaces/Time of Unix seconds."""
    sec = math.floor(stamp)
    nanosec = round((stamp - sec) * 1e9)
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return store.types["builtin_interfaces/msg/Time"](sec=int(sec), nanosec=int(nanosec))


def header(store: Any, stamp: float, frame_id: str) -> Any:
    return store.types["std_msgs/msg/Header"](stamp=ros_time(store, stamp), frame_id=frame_id)


def point_stamped(store: Any, point: Point3, stamp: float) -> Any:
    """A deixis point (it names its frame) as geometry_msgs/PointStamped."""
    ros_point = store.types["geometry_msgs/msg/Point"](x=point.x, y=point.y, z=point.z)
    return store.types[POINT_TYPE](header=header(store, stamp, point.frame), point=ros_point)


def points_of(store: Any, msg: PointedPoint) -> list[tuple[str, Any]]:
    """(topic suffix, PointStamped) for a valid point: camera frame, workplane, robot base."""
    if not msg.valid or msg.point is None:
        return []
    out = [("", point_stamped(store, msg.point, msg.stamp))]
    if msg.point_workplane is not None:
        out.append(("/workplane", point_stamped(store, msg.point_workplane, msg.stamp)))
    if msg.point_robot is not None:
        out.append(("/robot", point_stamped(store, msg.point_robot, msg.stamp)))
    return out


def ros_image(store: Any, image: Image, stamp: float, frame_id: str, depth: bool) -> Any:
    """A deixis image as sensor_msgs/Image (JPEG decoded to rgb8, z16 as 16UC1)."""
    if depth:
        array: np.ndarray[Any, Any] = depth_array(image).astype("<u2", copy=False)
        encoding, step = "16UC1", image.width * 2
    elif image.encoding in ROS_COLOR:
        array = np.frombuffer(image.data, np.uint8)
        encoding = ROS_COLOR[image.encoding]
        step = image.width * (1 if image.encoding == "mono8" else 3)
    else:
        array = color_array(image)  # decodes JPEG; raises ImageError when it does not
        encoding, step = "rgb8", image.width * 3
    data = np.frombuffer(np.ascontiguousarray(array).tobytes(), np.uint8)
    return store.types[IMAGE_TYPE](
        header=header(store, stamp, frame_id),
        height=image.height,
        width=image.width,
        encoding=encoding,
        is_bigendian=0,
        step=step,
        data=data,
    )


def images_of(store: Any, frame: Frame) -> list[tuple[str, Any]]:
    """(topic suffix, Image) for a frame's colour and, when it has one, its depth."""
    frame_id = camera_frame(frame.camera_id)
    out = [("/color", ros_image(store, frame.color, frame.stamp, frame_id, depth=False))]
    if frame.depth is not None:
        out.append(("/depth", ros_image(store, frame.depth, frame.stamp, frame_id, depth=True)))
    return out


@dataclass
class ExportReport:
    messages: Counter[str] = field(default_factory=Counter)  # per ROS topic
    skipped: Counter[str] = field(default_factory=Counter)  # per reason
    error: RecordingError | None = None


def export_rosbag2(recording: str | Path, out: str | Path) -> ExportReport:
    """Write the bag at `out` (a new directory); a damaged recording ends the export at the
    bad record, with what came before it written and `error` set."""
    store = get_typestore(Stores.ROS2_JAZZY)
    report = ExportReport()
    with Writer(Path(out), version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP) as bag:
        connections: dict[str, Any] = {}

        def write(topic: str, msgtype: str, msg: Any, log_ns: int) -> None:
            conn = connections.get(topic)
            if conn is None:
                conn = bag.add_connection(topic, msgtype, typestore=store)
                connections[topic] = conn
            bag.write(conn, log_ns, store.serialize_cdr(msg, msgtype))
            report.messages[topic] += 1

        try:
            for sample in read_samples(recording):
                _, name, _ = parse_encoding(sample.encoding)
                if name not in ("PointedPoint", "Frame"):
                    continue
                topic = ros_topic(sample.key)
                try:
                    if name == "PointedPoint":
                        point = decode(sample.payload, PointedPoint, sample.encoding)
                        found = points_of(store, point)
                        if not found:
                            report.skipped["point not valid"] += 1
                        for suffix, msg in found:
                            write(topic + suffix, POINT_TYPE, msg, sample.log_time_ns)
                    else:
                        frame = decode(sample.payload, Frame, sample.encoding)
                        for suffix, msg in images_of(store, frame):
                            write(topic + suffix, IMAGE_TYPE, msg, sample.log_time_ns)
                except (DecodeError, ImageError) as exc:
                    report.skipped[f"{name} {exc.kind}"] += 1
        except RecordingError as exc:
            report.error = exc
    return report
