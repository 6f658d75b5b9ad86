"""The ROS 2 node's wire format against rmw_zenoh's `docs/design.md`: hashes, keys, tokens, QoS
strings, the attachment, CDR round trips; and the conversions, robot frame included."""

from __future__ import annotations

import struct
import sys

import numpy as np
import pytest

from schemas.base import Point3
from schemas.interaction import RobotCommand
from schemas.pointer import PointedPoint
from services.geometry import RigidTransform, quat_from_axis_angle
from services.pointer.service import ros_points_class
from services.rmw import rostype
from services.rmw.attachment import Attachment, AttachmentError, gid_of
from services.rmw.names import (
    DEFAULT_QOS,
    TF_STATIC_QOS,
    Durability,
    NodeName,
    Qos,
    Reliability,
    mangle,
    resolve,
    topic_key,
)
from services.rmw.point_cdr import point_stamped_cdr
from services.rmw.pointed import Frames, pointed_cdr_frames
from services.ros2 import convert
from services.ros2 import types as t
from services.workspace.model import WorkspaceModel
from services.workspace.robot_frame import RobotFrameModel
from settings import Settings, SettingsError

# From rmw_zenoh docs/design.md.
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
CHATTER = f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
CHATTER_NS = f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
LISTENER = "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
LISTENER_SUB = (
    "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/"
    f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,"
)
TALKER_PUB = (
    "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
    f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
)


def test_the_string_hash_is_the_design_docs() -> None:
    assert t.ros_type(t.STRING).hash == STRING_HASH
    assert t.ros_type(t.STRING).dds_name == "std_msgs::msg::dds_::String_"


def test_point_stamped_hashes_as_the_issue_checked() -> None:
    assert t.ros_type(t.POINT_STAMPED).hash.startswith("RIHS01_4c0296af")


def test_the_pointers_point_stamped_type_without_rosbags_is_rosbags_own() -> None:
    """The pointer keys its ROS 2 points with a constant (it has no rosbags): the same type."""
    assert rostype.POINT_STAMPED == t.ros_type(t.POINT_STAMPED)


def test_deixis_msgs_hashes_come_from_the_shipped_definitions() -> None:
    defs = t.deixis_definitions()
    assert set(defs) == {t.ROBOT_COMMAND, t.TASK_STATUS}
    for name in defs:
        h = t.ros_type(name).hash
        assert h.startswith("RIHS01_") and len(h) == 7 + 64
    assert t.ros_type(t.ROBOT_COMMAND).hash != t.ros_type(t.TASK_STATUS).hash


def test_data_keys_are_the_design_docs_examples() -> None:
    string = t.ros_type(t.STRING)
    assert topic_key(0, resolve("chatter", "/"), string) == CHATTER
    assert topic_key(0, resolve("chatter", "/robot1"), string) == CHATTER_NS
    assert topic_key(0, "/robot1/chatter", string) == CHATTER_NS


def test_tokens_are_the_design_docs_examples() -> None:
    string = t.ros_type(t.STRING)
    listener = NodeName(2, "aac3178e146ba6f1fc6e6a4085e77f21", "/", "listener")
    assert listener.node_token() == LISTENER
    assert listener.entity_token(10, "MS", "/chatter", string, Qos(depth=10)) == LISTENER_SUB
    talker = NodeName(2, "8b20917502ee955ac4476e0266340d5c", "/", "talker")
    assert talker.entity_token(10, "MP", "/chatter", string, Qos(depth=7)) == TALKER_PUB


def test_qos_strings_leave_rmw_zenohs_defaults_out() -> None:
    assert Qos(depth=42).to_keyexpr() == "::,:,:,:,,"
    assert DEFAULT_QOS.to_keyexpr() == "::,10:,:,:,,"
    assert TF_STATIC_QOS.to_keyexpr() == ":1:,1:,:,:,,"
    best_effort = Qos(reliability=Reliability.BEST_EFFORT, durability=Durability.TRANSIENT_LOCAL)
    assert best_effort.to_keyexpr() == "2:1:,10:,:,:,,"


def test_names_resolve_and_mangle_as_ros_does() -> None:
    assert resolve("pointed/right/camera", "/deixis") == "/deixis/pointed/right/camera"
    assert resolve("/tf_static", "/deixis") == "/tf_static"
    assert mangle("/deixis/markers") == "%deixis%markers"


def test_the_attachment_layout() -> None:
    gid = bytes(range(16))
    raw = Attachment(3, 1_700_000_000_123_456_789, gid).encode()
    assert len(raw) == 33
    assert raw[:8] == struct.pack("<q", 3)
    assert raw[8:16] == struct.pack("<q", 1_700_000_000_123_456_789)
    assert raw[16] == 16 and raw[17:] == gid
    assert Attachment.decode(raw) == Attachment(3, 1_700_000_000_123_456_789, gid)
    with pytest.raises(AttachmentError, match="33 bytes"):
        Attachment.decode(raw[:-1])
    with pytest.raises(AttachmentError, match="length byte is 8"):
        Attachment.decode(raw[:16] + b"\x08" + gid)


def test_gids_are_16_bytes_per_token() -> None:
    assert len(gid_of(LISTENER)) == 16
    assert gid_of(LISTENER) == gid_of(LISTENER) != gid_of(TALKER_PUB)
    # XXH3-128 of "" is 99aa06d3014798d8 (high) 6001c324468d497f (low); rmw_zenoh copies the
    # low half first, each in little-endian order.
    assert gid_of("") == bytes.fromhex("7f498d4624c30160" + "d8984701d306aa99")


def test_cdr_round_trips_and_the_string_payload_bytes() -> None:
    raw = t.serialize(t.new(t.STRING, data="hi"), t.STRING)
    assert raw == b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00"  # encapsulation header, CDR LE
    assert t.deserialize(raw, t.STRING).data == "hi"
    ps = convert.point_stamped(Point3(frame="workplane", x=0.1, y=-0.2, z=0.0), 12.5, "w")
    back = t.deserialize(t.serialize(ps, t.POINT_STAMPED), t.POINT_STAMPED)
    assert (back.point.x, back.point.y, back.point.z) == (0.1, -0.2, 0.0)
    assert (back.header.stamp.sec, back.header.stamp.nanosec, back.header.frame_id) == (
        12,
        500_000_000,
        "w",
    )


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"\x00\x01",
        b"\x00\x01\x00\x00\xff\xff\xff\x7f",
        b"\x00\x01\x00\x00\x03\x00\x00\x00\xff\xfe\x00",
    ],
)
def test_malformed_cdr_is_a_cdr_error(payload: bytes) -> None:
    with pytest.raises(t.CdrError, match="not a CDR std_msgs/msg/String"):
        t.deserialize(payload, t.STRING)


FRAMES = Frames("cam0", "deixis_camera", "deixis_workplane", "base_link")
WORKSPACE = WorkspaceModel.from_corners(
    "cam0", [[-0.4, 0.3, 1.2], [-0.4, -0.3, 1.0], [0.4, -0.3, 1.0], [0.4, 0.3, 1.2]]
)


def _point(valid: bool = True) -> PointedPoint:
    cam = WORKSPACE.corners.mean(axis=0)
    wp = WORKSPACE.to_workplane(cam)[0]
    return PointedPoint(
        camera_id="cam0",
        hand="right",
        valid=valid,
        point=Point3.of("camera:cam0", cam) if valid else None,
        point_workplane=Point3.of("workplane", wp) if valid else None,
        shoulder=Point3.of("camera:cam0", (0.2, -0.5, 0.6)),
        frame_seq=4,
        frame_stamp=100.25,
        stamp=100.3,
    )


@pytest.mark.parametrize("frame_id", ["", "a", "base", "base_lin", "deixis_camera", "x" * 13])
@pytest.mark.parametrize("at", [0.0, 100.25, 1766500000.123456789, -1.5])
def test_the_direct_point_stamped_cdr_is_rosbags_byte_for_byte(frame_id: str, at: float) -> None:
    """Every padding the frame_id's length can need (the point aligns to 8), and stamps with and
    without nanoseconds, before 1970 too."""
    msg = convert.point_stamped(Point3.of("workplane", (0.1, -2.5, 1e-9)), at, frame_id)
    expected = t.serialize(msg, t.POINT_STAMPED)
    assert point_stamped_cdr(at, frame_id, 0.1, -2.5, 1e-9) == expected
    assert t.deserialize(expected, t.POINT_STAMPED).header.frame_id == frame_id


def test_pointed_cdr_is_pointed_serialized_in_every_frame() -> None:
    q = quat_from_axis_angle([0.0, 0.0, 1.0], 0.3)
    for robot in (None, convert.RobotFrame.of(q, [1.0, 2.0, 0.5])):
        for pp in (_point(), _point(valid=False)):
            messages = convert.pointed(pp, FRAMES, robot)
            direct = convert.pointed_cdr(pp, FRAMES, robot)
            assert set(direct) == set(messages)
            for frame, msg in messages.items():
                assert direct[frame] == t.serialize(msg, t.POINT_STAMPED), frame


def test_the_pointers_frames_take_its_own_robot_point() -> None:
    """The pointer publishes `point_robot` as it is (no transform of its own): the robot frame
    exactly when the point has one, after the camera and workplane frames; none when invalid."""
    pp = _point()
    assert [f for f, _ in pointed_cdr_frames(pp, FRAMES, lambda wp: None)] == [
        "camera",
        "workplane",
    ]
    robot = Point3(frame="robot_base", x=0.85, y=0.2, z=0.0)
    frames = dict(pointed_cdr_frames(pp, FRAMES, lambda wp: robot))
    assert list(frames) == ["camera", "workplane", "robot"]
    msg = t.deserialize(frames["robot"], t.POINT_STAMPED)
    assert msg.header.frame_id == "base_link" and (msg.point.x, msg.point.y) == (0.85, 0.2)
    assert convert.seconds(msg.header.stamp) == pytest.approx(pp.frame_stamp)
    assert list(pointed_cdr_frames(_point(valid=False), FRAMES, lambda wp: robot)) == []


@pytest.mark.parametrize(
    ("services", "points_from", "pointer_publishes"),
    [
        (["camera", "pose", "pointer", "ros2"], "pointer", True),
        (["camera", "pose", "pointer", "ros2"], "node", False),
        (["camera", "pose", "pointer"], "pointer", False),  # ros2 outside the cell: it relays
    ],
)
def test_who_puts_the_pointed_points_on_ros(
    services: list[str], points_from: str, pointer_publishes: bool
) -> None:
    s = Settings.model_validate({"services": services, "ros2": {"points_from": points_from}})
    assert s.pointer_publishes_ros2 is pointer_publishes


def test_without_the_ros2_extra_the_pointer_says_what_to_install(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The pointer imports its ROS 2 publisher only when the cell runs ros2; without xxhash
    that is a settings error (exit 2) naming the fix, not a crash."""
    monkeypatch.setitem(sys.modules, "xxhash", None)  # an import of it now fails
    for name in ("services.pointer.ros_points", "services.rmw.graph", "services.rmw.attachment"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    with pytest.raises(SettingsError, match=r"pip install 'deixis\[ros2\]'.*points_from = 'node'"):
        ros_points_class()


def test_a_constructed_robot_frame_moves_the_workplane_point_and_joins_the_tree() -> None:
    q = quat_from_axis_angle([0.0, 0.0, 1.0], np.pi / 2)
    robot = convert.RobotFrame.of(q, [1.0, 2.0, 0.5])
    pp = _point()
    out = convert.pointed(pp, FRAMES, robot)
    assert set(out) == {"camera", "workplane", "robot"}
    wp = pp.point_workplane
    assert wp is not None
    r = out["robot"]
    assert r.header.frame_id == "base_link"
    # A quarter turn about z: (x, y) -> (-y, x), then the offset.
    assert (r.point.x, r.point.y, r.point.z) == pytest.approx((1.0 - wp.y, 2.0 + wp.x, 0.5 + wp.z))
    assert set(convert.pointed(pp, FRAMES, None)) == {"camera", "workplane"}
    assert convert.pointed(_point(valid=False), FRAMES, robot) == {}

    tree = convert.tf_static(WORKSPACE, FRAMES, robot, 5.0)
    pairs = [(x.header.frame_id, x.child_frame_id) for x in tree.transforms]
    assert pairs == [("deixis_workplane", "deixis_camera"), ("base_link", "deixis_workplane")]
    robot_tf = tree.transforms[1].transform
    assert (robot_tf.translation.x, robot_tf.translation.y, robot_tf.translation.z) == (
        1.0,
        2.0,
        0.5,
    )
    assert (robot_tf.rotation.z, robot_tf.rotation.w) == pytest.approx((q[2], q[3]))


def test_the_camera_transform_maps_the_workplane_origin_to_the_camera() -> None:
    """TF: parent workplane, child camera, so the camera's origin in the workplane is -R^T o."""
    tf = convert.tf_static(WORKSPACE, FRAMES, None, 0.0).transforms[0].transform
    tr = np.array([tf.translation.x, tf.translation.y, tf.translation.z])
    camera_origin_in_workplane = WORKSPACE.to_workplane(np.zeros(3))[0]
    assert tr == pytest.approx(camera_origin_in_workplane)


def test_markers_delete_a_hand_that_points_nowhere_and_refuse_another_camera() -> None:
    shown = convert.hand_markers(_point(), FRAMES, 1.0)
    assert [(m.ns, m.type, m.action) for m in shown] == [("ray", 0, 0), ("point", 2, 0)]
    gone = convert.hand_markers(_point(valid=False), FRAMES, 1.0)
    assert [m.action for m in gone] == [2, 2]
    table = convert.table_marker(WORKSPACE, FRAMES, 1.0)
    assert len(table.points) == 5 and table.header.frame_id == "deixis_workplane"
    other = _point().model_copy(update={"point": Point3(frame="camera:cam1", x=0, y=0, z=1)})
    with pytest.raises(ValueError, match="camera:cam0"):
        convert.hand_markers(other, FRAMES, 1.0)
    raw = t.serialize(convert.marker_array([table, *shown]), t.MARKER_ARRAY)
    assert len(t.deserialize(raw, t.MARKER_ARRAY).markers) == 3


def test_robot_commands_and_task_words() -> None:
    cmd = RobotCommand(
        task_id="g1",
        action="give",
        target_id="screwdriver",
        target_name="the screwdriver",
        position=Point3(frame="workplane", x=0.3, y=0.2, z=0.0),
        handover=Point3(frame="workplane", x=0.1, y=0.5, z=0.2),
        stamp=3.0,
    )
    msg = t.deserialize(
        t.serialize(convert.robot_command(cmd, FRAMES), t.ROBOT_COMMAND), t.ROBOT_COMMAND
    )
    assert (msg.action, msg.target_id, msg.has_handover, msg.handover.z) == (
        "give",
        "screwdriver",
        True,
        0.2,
    )
    assert convert.selection(cmd, FRAMES).header.frame_id == "deixis_workplane"
    assert convert.task_request("  Pick the red bolt ") == convert.TaskRequest(
        "pick", "Pick the red bolt"
    )
    with pytest.raises(ValueError, match="starts with pick, place, give"):
        convert.task_request("hello")
    with pytest.raises(ValueError):
        convert.task_request("")


def test_the_services_robot_frame_gives_the_same_robot_point_as_the_pointer() -> None:
    """The node's transform comes from the frame `deixis calibrate robot` stores (the robot base
    in the workplane), inverted: its robot-frame point is the pointer's `point_robot`."""
    base = RigidTransform.from_quaternion(
        quat_from_axis_angle([0.0, 0.0, 1.0], np.pi), [1.05, 0.30, 0.0]
    )
    model = RobotFrameModel(base, (0.001, 0.001, 0.001))
    robot = convert.RobotFrame.from_model(model)
    wp = Point3(frame="workplane", x=0.2, y=0.1, z=0.0)
    moved = robot.apply(wp, "robot_base")
    assert moved.as_tuple() == pytest.approx(tuple(model.to_robot(wp.as_tuple())[0]))
    assert moved.as_tuple() == pytest.approx((0.85, 0.2, 0.0))


@pytest.mark.parametrize("at", [2.0**31, -(2.0**31) - 1.0, 1e12, 1e300, -1e300])
def test_a_stamp_int32_seconds_cannot_hold_is_a_value_error_not_a_struct_crash(at: float) -> None:
    """Found by the deep fuzz run: a RobotCommand stamped past 2038 made rosbags' serializer
    raise struct.error and the ros2 service crashed; now conversion says what is wrong. The
    second deep run found 1e300 s: finite, but infinite in nanoseconds (OverflowError)."""
    with pytest.raises(ValueError, match="int32"):
        point_stamped_cdr(at, "base", 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="int32"):
        convert.stamp(at)
    assert point_stamped_cdr(2.0**31 - 1.0, "base", 0.0, 0.0, 0.0)  # the last second that fits
