"""The view's pure parts: what a viewer is sent is built from the messages as they say."""

from __future__ import annotations

import argparse

import cv2
import numpy as np
import pytest

from cli.view_cmd import with_options
from schemas.action import GoalFeedback, GoalState, GoalStatus, GoalStatusArray
from schemas.base import Point3
from schemas.camera import CameraInfo, Image
from schemas.codec import DecodeError
from schemas.interaction import Detection, Detections, RobotCommand
from schemas.pointer import PointedPoint, TableCovariance
from services.geometry import RigidTransform, quat_from_axis_angle, quat_to_matrix
from services.view import scene
from services.view.images import check_jpeg, colorize_depth, depth_jpeg
from services.view.state import HAND_STALE_S, Tasks, ViewState, build_scene
from services.view.transforms import SOURCES, Transform, transforms
from services.workspace.model import WorkspaceModel
from services.workspace.robot_frame import RobotFrameModel
from settings import Settings, SettingsError, load_settings

#: An 80 x 60 cm table 1.2 m below a camera looking straight down (camera frame, reference order).
CORNERS = np.array([[-0.4, 0.3, 1.2], [-0.4, -0.3, 1.2], [0.4, -0.3, 1.2], [0.4, 0.3, 1.2]])
CAM = "camera:cam0"


def _settings() -> Settings:
    return load_settings(None, [], environ={})


def _ws() -> WorkspaceModel:
    return WorkspaceModel.from_corners("cam0", CORNERS, "test")


def _point(
    hand: str = "right", valid: bool = True, raw: tuple[float, ...] | None = None
) -> PointedPoint:
    p = (0.1, 0.05, 1.2) if raw is None else raw
    return PointedPoint(
        camera_id="cam0",
        hand=hand,  # type: ignore[arg-type]
        valid=valid,
        reason="ok" if valid else "no_wrist",
        point=Point3.of(CAM, (0.1, 0.05, 1.2)) if valid else None,
        point_workplane=Point3.of("workplane", (0.5, 0.25, 0.0)) if valid else None,
        raw_point=Point3.of(CAM, p),
        shoulder=Point3.of(CAM, (0.2, -0.3, 0.6)),
        elbow=Point3.of(CAM, (0.18, -0.2, 0.75)),
        wrist=Point3.of(CAM, (0.16, -0.1, 0.9)),
        covariance=TableCovariance(xx=0.02**2, xy=0.0, yy=0.01**2) if valid else None,
        frame_seq=1,
        frame_stamp=1.0,
        stamp=1.0,
    )


def test_the_table_is_the_workspace_polygon_in_the_workplane() -> None:
    e = scene.table(_ws())
    assert e.frame == "workplane"
    outline = np.array(e.lines[0].points)[:, :2]
    np.testing.assert_allclose(outline, [[0, 0], [0, 0.6], [0.8, 0.6], [0.8, 0]], atol=1e-9)
    assert e.lines[0].loop
    assert len(e.triangles[0].points) == 6  # two triangles fill four corners


def test_the_transform_puts_the_workplane_where_the_camera_sees_the_table() -> None:
    state = ViewState(_settings())
    assert transforms(state.snapshot(0.0)) == []  # nothing known yet: nothing claimed
    state.workspace = _ws()
    (t,) = transforms(state.snapshot(0.0))
    assert (t.parent, t.child) == (CAM, "workplane")
    local = np.array([[0, 0, 0], [0, 0.6, 0], [0.8, 0.6, 0], [0.8, 0, 0]], dtype=float)
    in_camera = local @ quat_to_matrix(t.rotation).T + np.array(t.translation)
    np.testing.assert_allclose(in_camera, CORNERS, atol=1e-9)


def test_the_robot_base_joins_the_tree_once_a_robot_frame_is_known() -> None:
    state = ViewState(_settings())
    state.workspace = _ws()
    assert [(t.parent, t.child) for t in transforms(state.snapshot(0.0))] == [(CAM, "workplane")]
    base = RigidTransform.from_quaternion(
        quat_from_axis_angle([0.0, 0.0, 1.0], np.pi), [1.05, 0.30, 0.0]
    )
    state.robot = RobotFrameModel(base, (0.001, 0.001, 0.001))
    found = transforms(state.snapshot(0.0))
    assert [(t.parent, t.child) for t in found] == [(CAM, "workplane"), ("workplane", "robot_base")]
    robot = found[1]
    assert robot.translation == pytest.approx((1.05, 0.30, 0.0))
    # The robot's own origin, through the transform, lands where the base stands.
    tip = quat_to_matrix(robot.rotation) @ np.array([0.25, 0.0, 0.0]) + np.array(robot.translation)
    np.testing.assert_allclose(tip, [0.80, 0.30, 0.0], atol=1e-9)


def test_a_new_transform_is_one_more_source() -> None:
    def extra(_: object) -> Transform:
        return Transform("camera:cam0", "camera_mount", (0.0, 0.0, -0.05), (0.0, 0.0, 0.0, 1.0))

    state = ViewState(_settings())
    state.workspace = _ws()
    found = transforms(state.snapshot(0.0), (*SOURCES, extra))
    assert [(t.parent, t.child) for t in found] == [(CAM, "workplane"), (CAM, "camera_mount")]


def test_a_hand_has_its_arm_its_ray_to_the_hit_its_point_window_and_ellipse() -> None:
    window = [(0.1, 0.05, 1.2), (0.11, 0.05, 1.2), (0.12, 0.06, 1.2)]
    main, ellipse = scene.hand(_point(), window)
    assert main.id == "hand/right" and main.frame == CAM
    arm, ray = main.lines
    assert len(arm.points) == 3  # shoulder, elbow, wrist
    assert ray.points == ((0.2, -0.3, 0.6), (0.1, 0.05, 1.2))  # shoulder -> this frame's hit
    assert len(main.spheres) == len(window) + 1  # the window and the smoothed point
    assert main.spheres[-1].center == (0.1, 0.05, 1.2)
    assert ellipse.frame == "workplane"
    pts = np.array(ellipse.lines[0].points)
    # Two sigma: 4 cm along x, 2 cm along y, around the workplane point.
    assert np.max(np.abs(pts[:, 0] - 0.5)) == pytest.approx(0.04, rel=1e-6)
    assert np.max(np.abs(pts[:, 1] - 0.25)) == pytest.approx(0.02, rel=1e-6)


def test_an_invalid_point_shows_its_reason_and_no_point() -> None:
    (main,) = scene.hand(_point(valid=False), [])
    assert main.spheres == ()
    assert "no_wrist" in main.texts[0].text
    assert main.metadata["valid"] == "false"


def test_the_frustum_reaches_the_image_corners_at_its_depth() -> None:
    info = CameraInfo(
        camera_id="cam0", width=640, height=480, fx=600, fy=600, ppx=320, ppy=240,
        depth_scale=0.001, fps=30,
    )  # fmt: skip
    e = scene.frustum(info, 0.6)
    far = e.lines[-1].points
    assert far[0] == pytest.approx((-0.32, -0.24, 0.6))
    assert far[2] == pytest.approx((0.32, 0.24, 0.6))
    assert e.frame == CAM


def _status(gid: str, state: GoalState) -> GoalStatusArray:
    return GoalStatusArray(
        server="o", statuses=[GoalStatus(goal_id=gid, status=state, stamp=0.0)], stamp=0.0
    )


def _command(action: str, target: str) -> RobotCommand:
    return RobotCommand(
        task_id="g1", action=action, target_id=target, target_name=target,  # type: ignore[arg-type]
        position=Point3.of("workplane", (0.1, 0.1, 0.0)), stamp=0.0,
    )  # fmt: skip


def test_candidates_light_up_while_their_task_runs_and_the_winner_after_the_command() -> None:
    tasks = Tasks(hold_s=3.0)
    objects, areas = tasks.highlight(0.0)
    assert objects.of("bolt") == "idle" and areas.of("left") == "idle"
    tasks.feedback(
        GoalFeedback(
            goal_id="g1", feedback={"stage": "started", "text": "", "task": "pick"}, stamp=0.0
        )
    )
    tasks.status(_status("g1", GoalState.EXECUTING))
    objects, areas = tasks.highlight(1.0)
    assert objects.of("bolt") == "candidate" and areas.of("left") == "idle"
    tasks.command(_command("pick", "bolt"), now=2.0)
    tasks.status(_status("g1", GoalState.SUCCEEDED))
    objects, _ = tasks.highlight(2.5)
    assert objects.of("bolt") == "winner" and objects.of("screwdriver") == "idle"
    assert tasks.highlight(5.5)[0].of("bolt") == "idle"  # held winner_hold_s, then gone
    tasks.command(_command("place", "left"), now=6.0)
    objects, areas = tasks.highlight(6.1)
    assert areas.of("left") == "winner" and objects.of("left") == "idle"


def test_feedback_that_is_not_a_task_feedback_is_a_decode_error() -> None:
    with pytest.raises(DecodeError):
        Tasks(1.0).feedback(GoalFeedback(goal_id="g", feedback={"stage": 3}, stamp=0.0))


def test_the_window_is_the_last_pointer_window_hits_and_restarts_on_a_miss() -> None:
    s = _settings()
    state = ViewState(s)
    for k in range(s.pointer.window + 3):
        state.point(_point(raw=(0.01 * k, 0.0, 1.2)), received=10.0)
    _, window = state.snapshot(10.0).hands["right"]
    assert len(window) == s.pointer.window
    assert window[-1] == (0.01 * (s.pointer.window + 2), 0.0, 1.2)
    missed = _point().model_copy(update={"raw_point": None, "valid": False, "point": None})
    state.point(missed, received=10.1)
    assert state.snapshot(10.1).hands["right"][1] == ()
    assert state.snapshot(10.1 + HAND_STALE_S + 0.1).hands == {}  # a hand not seen is gone


def test_the_scene_holds_table_board_areas_objects_and_hands() -> None:
    s = _settings()
    state = ViewState(s)
    state.workspace = _ws()
    state.point(_point(), received=1.0)
    bolt = Detection(id="b1", class_name="bolt", position=Point3.of("workplane", (0.3, 0.3, 0.0)))
    state.detected(Detections(stamp=1.0, objects=[bolt]), received=1.0)
    ids = [e.id for e in build_scene(state.snapshot(1.2), s)]
    assert ids[0] == "table"
    assert {"board/marker/100", "board/target/T1", "area/left", "object/b1", "hand/right"} <= set(
        ids
    )
    assert len(ids) == len(set(ids))  # one entity per id: a viewer's toggles stay stable


def test_depth_is_colourised_near_warm_far_cold_and_missing_black() -> None:
    depth = np.array([[0, 300, 2500]], dtype=np.uint16)  # mm: none, near end, far end
    bgr = colorize_depth(depth, 0.001, 0.3, 2.5)
    assert bgr[0, 0].tolist() == [0, 0, 0]
    assert bgr[0, 1, 2] > bgr[0, 1, 0]  # near: more red than blue
    assert bgr[0, 2, 0] > bgr[0, 2, 2]  # far: more blue than red
    img = Image(encoding="z16", width=4, height=2, data=np.full((2, 4), 800, np.uint16).tobytes())
    decoded = cv2.imdecode(np.frombuffer(depth_jpeg(img, 0.001, 0.3, 2.5, 80), np.uint8), 1)
    assert decoded.shape == (2, 4, 3)


def test_a_projection_must_be_a_jpeg() -> None:
    assert check_jpeg(b"\xff\xd8\xff\xe0rest", "image/jpeg") is None
    assert "FF D8" in str(check_jpeg(b"garbage", "image/jpeg"))
    assert "image/jpeg" in str(check_jpeg(b"\xff\xd8", "application/msgpack"))


def test_port_and_host_options_are_checked_like_the_cell_file() -> None:
    s = _settings()
    changed = with_options(s, argparse.Namespace(port=9000, host="0.0.0.0"))
    assert (changed.view.port, changed.view.host) == (9000, "0.0.0.0")
    with pytest.raises(SettingsError, match="--port"):
        with_options(s, argparse.Namespace(port=70000, host=None))
