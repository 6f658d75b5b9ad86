"""The reference mode reproduces the published localisation, defects included, beside deixis's."""

from __future__ import annotations

import numpy as np
import pyrealsense2 as rs
import pytest

from schemas import keys
from schemas.pose import People2D
from services.geometry import GeometryError
from services.pointer.locate import locate_hands
from services.pointer.reference import (
    ReferenceWorkspace,
    locate_hands_reference,
    raw_pixel_point,
)
from services.pointer.service import Pointer
from services.workspace.model import WorkspaceModel
from settings import SettingsError
from tests.helpers.pointer_scene import (
    CORNERS,
    INTR,
    decoded_frame,
    depth_with,
    person_at,
    scene_settings,
)


def _tilt(points: np.ndarray) -> np.ndarray:
    """The table tipped 0.2 m per m in y: a level board gives the strict box no z extent."""
    out = np.array(points, dtype=np.float64)
    out[..., 2] += 0.2 * out[..., 1]
    return out


TILTED = _tilt(CORNERS)


def _rs_intrinsics() -> rs.intrinsics:
    i = rs.intrinsics()
    i.width, i.height, i.fx, i.fy, i.ppx, i.ppy = 640, 480, 500.0, 500.0, 320.0, 240.0
    i.model = rs.distortion.none
    i.coeffs = [0.0] * 5
    return i


def test_raw_pixel_is_the_truncated_pixel_and_its_one_depth_value() -> None:
    depth = np.full((480, 640), 1500, np.uint16)
    depth[200, 300] = 900  # a single odd pixel: the reference reads exactly it
    point = raw_pixel_point(INTR, depth, 0.001, 300.9, 200.7)
    expected = rs.rs2_deproject_pixel_to_point(_rs_intrinsics(), [300.0, 200.0], 0.9)
    assert point is not None and np.allclose(point, expected, atol=1e-9)
    depth[210, 310] = 0  # no reading: the reference does not check, it is the camera origin
    assert np.allclose(raw_pixel_point(INTR, depth, 0.001, 310.2, 210.2), 0.0)  # type: ignore[arg-type]
    assert raw_pixel_point(INTR, depth, 0.001, 640.0, 10.0) is None  # off the image
    assert raw_pixel_point(INTR, depth, 0.001, -1.0, -1.0) is None  # OpenPose's "missing"


def test_reference_hits_the_table_like_deixis_on_a_clean_ray() -> None:
    shoulder = np.array([0.0, -0.2, 0.6])
    target = _tilt(np.array([0.1, 0.1, 1.2]))
    wrist = shoulder + 0.5 * (target - shoulder)
    pts = {"right_shoulder": shoulder, "right_wrist": wrist}
    ref = ReferenceWorkspace.from_corners(TILTED)
    hits = locate_hands_reference(
        person_at(pts), ["right", "left"], depth_with(pts), 0.001, INTR, ref, 0.8
    )
    assert hits["right"].reason == "ok"
    # The integer pixel shifts the joints by under a pixel: a few mm on the table.
    assert np.linalg.norm(hits["right"].point - target) < 0.02
    assert hits["left"].reason.startswith("no_keypoint")


def test_reference_keeps_its_defects_where_deixis_refuses() -> None:
    ws = WorkspaceModel.from_corners("cam0", TILTED)
    ref = ReferenceWorkspace.from_corners(TILTED)
    # Pointing up, away from the table: no t > 0 check, so the line "hits" it behind.
    shoulder = np.array([0.05, 0.0, 0.9])
    away = {"right_shoulder": shoulder, "right_wrist": shoulder + np.array([0.02, 0.02, -0.3])}
    depth = depth_with(away)
    mine = locate_hands(person_at(away), ["right"], depth, 0.001, INTR, ws, 0.3, 5)["right"]
    theirs = locate_hands_reference(person_at(away), ["right"], depth, 0.001, INTR, ref, 0.8)
    assert mine.reason == "ray pointing_away"
    assert theirs["right"].reason == "ok"
    # Below its 0.8 confidence the reference ignores a keypoint deixis (0.3) would use.
    pts = {"right_shoulder": np.array([0.0, -0.2, 0.6]), "right_wrist": np.array([0.05, 0, 0.9])}
    low = locate_hands_reference(
        person_at(pts, 0.7), ["right"], depth_with(pts), 0.001, INTR, ref, 0.8
    )
    assert low["right"].reason.startswith("no_keypoint")


def test_reference_box_is_wider_than_a_turned_board() -> None:
    # The board turned 30 degrees in its plane: the box of its corners holds table points
    # off the board, which the reference accepts and deixis's polygon refuses.
    r = 0.3
    turned = _tilt(
        np.array([[r * np.cos(a), r * np.sin(a), 1.2] for a in np.radians([165, 255, 345, 75])])
    )
    ws = WorkspaceModel.from_corners("cam0", turned)
    ref = ReferenceWorkspace.from_corners(turned)
    shoulder = np.array([0.0, 0.0, 0.6])
    target = _tilt(np.array([0.22, 0.22, 1.2]))  # in the box's corner, off the turned board
    pts = {"right_shoulder": shoulder, "right_wrist": shoulder + 0.5 * (target - shoulder)}
    depth = depth_with(pts)
    mine = locate_hands(person_at(pts), ["right"], depth, 0.001, INTR, ws, 0.3, 5)["right"]
    theirs = locate_hands_reference(person_at(pts), ["right"], depth, 0.001, INTR, ref, 0.8)
    assert mine.reason == "outside workspace"
    assert theirs["right"].reason == "ok"
    # A level board: the strict box has no z extent and holds nothing, as in the reference.
    level = ReferenceWorkspace.from_corners(CORNERS)
    flat = {"right_shoulder": shoulder, "right_wrist": np.array([0.05, 0.05, 0.9])}
    hit = locate_hands_reference(
        person_at(flat), ["right"], depth_with(flat), 0.001, INTR, level, 0.8
    )
    assert hit["right"].reason == "outside workspace box"


def test_reference_needs_four_corners() -> None:
    with pytest.raises(GeometryError, match="4 workspace corners"):
        ReferenceWorkspace.from_corners(CORNERS[:3])


def test_pointer_runs_every_mode_on_the_same_frame() -> None:
    settings = scene_settings(['pointer.modes=["deixis", "reference"]'])
    pointer = Pointer(settings, WorkspaceModel.from_corners("cam0", TILTED))
    shoulder = np.array([0.0, -0.2, 0.6])
    target = _tilt(np.array([0.1, 0.1, 1.2]))
    pts = {"right_shoulder": shoulder, "right_wrist": shoulder + 0.5 * (target - shoulder)}
    depth = depth_with(pts)
    person = person_at(pts)
    out = []
    for seq in range(6):
        people = People2D(
            camera_id="cam0",
            frame_seq=seq,
            frame_stamp=100.0,
            stamp=100.0,
            width=640,
            height=480,
            people=[person],
            backend="simulated",
            inference_ms=1.0,
        )
        out = pointer.process(people, decoded_frame(depth, seq))
    assert [(m.mode, m.hand) for m in out] == [
        ("deixis", "left"),
        ("deixis", "right"),
        ("reference", "left"),
        ("reference", "right"),
    ]
    by = {(m.mode, m.hand): m for m in out}
    for mode in ("deixis", "reference"):
        msg = by[(mode, "right")]
        assert msg.valid and msg.frame_seq == 5 and msg.filter == "moving_average"
        assert msg.point is not None
        assert np.linalg.norm(np.array(msg.point.as_tuple()) - target) < 0.03
    assert not by[("reference", "left")].valid
    assert keys.pointer_hand_mode("demo", "cam0", "right", "reference") == (
        "deixis/demo/pointer/cam0/right/reference"
    )


def test_pointer_modes_are_checked() -> None:
    with pytest.raises(SettingsError, match=r"pointer\.modes"):
        scene_settings(['pointer.modes=["deixis", "deixis"]'])
    with pytest.raises(SettingsError):
        scene_settings(['pointer.modes=["magic"]'])
    with pytest.raises(SettingsError):
        scene_settings(["pointer.modes=[]"])


def test_pointer_takes_the_blazepose_layout_and_publishes_index_and_eye() -> None:
    """Both modes run on a blazepose33 person as on a coco17 one (shoulder->wrist); deixis mode
    carries the hand's index knuckle and eye in its PointedPoint, reference mode does not."""
    settings = scene_settings(['pointer.modes=["deixis", "reference"]'])
    pointer = Pointer(settings, WorkspaceModel.from_corners("cam0", TILTED))
    shoulder = np.array([0.0, -0.2, 0.6])
    target = _tilt(np.array([0.1, 0.1, 1.2]))
    wrist = shoulder + 0.5 * (target - shoulder)
    knuckle, eye = wrist + np.array([0.04, 0.02, 0.06]), np.array([0.05, -0.15, 0.5])
    pts = {"right_shoulder": shoulder, "right_wrist": wrist}
    depth = depth_with({**pts, "right_index": knuckle, "right_eye": eye})
    person = person_at({**pts, "right_index": knuckle, "right_eye": eye})
    out = []
    for seq in range(6):
        people = People2D(
            camera_id="cam0",
            frame_seq=seq,
            frame_stamp=100.0,
            stamp=100.0,
            width=640,
            height=480,
            layout="blazepose33",
            people=[person],
            backend="blazepose",
            inference_ms=1.0,
        )
        out = pointer.process(people, decoded_frame(depth, seq))
    by = {(m.mode, m.hand): m for m in out}
    deixis, reference = by[("deixis", "right")], by[("reference", "right")]
    for msg in (deixis, reference):
        assert msg.valid and msg.point is not None
        assert np.linalg.norm(np.array(msg.point.as_tuple()) - target) < 0.03
    assert deixis.index_knuckle is not None and deixis.eye is not None
    assert np.linalg.norm(np.array(deixis.index_knuckle.as_tuple()) - knuckle) < 0.003
    assert np.linalg.norm(np.array(deixis.eye.as_tuple()) - eye) < 0.003
    assert deixis.index_knuckle.frame == "camera:cam0"
    assert reference.index_knuckle is None and reference.eye is None
    assert by[("deixis", "left")].index_knuckle is None
