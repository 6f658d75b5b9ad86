"""The robot frame's parts: typed and CSV pairs (bad input named), the board's touch points,
the still-tip rule, the simulated robot against its truth, the file and the messages."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from schemas.base import Point3
from schemas.interaction import RobotCommand
from schemas.pointer import PointedPoint
from schemas.robot import RobotFrame, TcpPose
from services.calibrate.robot_pairs import (
    CSV_HEADER,
    PairError,
    csv_pairs,
    parse_csv,
    touch_points,
    typed_pairs,
)
from services.calibrate.robot_touch import LEAVE_M, StillTip
from services.geometry import RigidTransform, fit_rigid
from services.orchestrator.tasks import in_robot_frame
from services.pointer.service import Pointer
from services.sim.robot import SimTcp, rpy_matrix
from services.sim.robot import base_pose as base_matrix
from services.workspace.model import WorkspaceModel
from services.workspace.robot_frame import (
    RobotFrameFileError,
    RobotFrameModel,
    load_robot_frame,
    save_robot_frame,
)
from settings.board import BoardConfig
from settings.sim import RobotConfig, SimConfig
from tests.helpers.pointer_scene import (
    CORNERS,
    decoded_frame,
    depth_with,
    people_of,
    person_at,
    scene_settings,
)

HEADER = ",".join(CSV_HEADER)
#: A right arm pointing down at the table (camera frame), as the pointer tests use.
ARM = {
    "shoulder": np.array([0.05, -0.25, 0.6]),
    "elbow": np.array([0.07, -0.12, 0.78]),
    "wrist": np.array([0.1, -0.02, 0.9]),
}


def base_pose(robot: RobotConfig) -> RigidTransform:
    """The simulated robot base's true pose in the workplane, as a RigidTransform."""
    m = base_matrix(robot)
    return RigidTransform(m[:3, :3], m[:3, 3])


def test_typed_pairs_are_read_and_bad_ones_say_what_to_type() -> None:
    pairs = typed_pairs(["0,0,0=1,2,3", "0.8, 0, 0 = 1, 2.8, 3", "0,0.6,0=1.6,2,3"])
    assert pairs.labels == ["pair 1", "pair 2", "pair 3"]
    assert pairs.robot[1].tolist() == [1.0, 2.8, 3.0]
    with pytest.raises(PairError, match=r"--pair '0,0,0': expected \"wx,wy,wz=rx,ry,rz\""):
        typed_pairs(["0,0,0"])
    with pytest.raises(PairError, match=r"\(robot\): '1,2' needs three numbers x,y,z, got 2"):
        typed_pairs(["0,0,0=1,2"])
    with pytest.raises(PairError, match="is not three numbers"):
        typed_pairs(["0,0,zero=1,2,3"])
    with pytest.raises(PairError, match="not finite"):
        typed_pairs(["0,0,nan=1,2,3"])
    with pytest.raises(PairError, match="at least 3 point pairs, got 2"):
        typed_pairs(["0,0,0=1,2,3", "1,0,0=2,2,3"])


def test_a_csv_is_read_with_comments_and_blank_lines(tmp_path: Path) -> None:
    path = tmp_path / "pairs.csv"
    path.write_text(
        f"# touched 2026-12-17\n{HEADER}\n100,0,0,0,1.05,0.3,0\n\n"
        "101,0,0.6,0,1.05,-0.3,0\n,0.8,0.6,0,0.25,-0.3,0\n",
        encoding="utf-8",
    )
    pairs = csv_pairs(path)
    assert pairs.labels == ["100", "101", "line 6"]
    assert pairs.workplane.shape == (3, 3) and pairs.robot[2].tolist() == [0.25, -0.3, 0.0]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "is empty: expected the header label,workplane_x"),
        ("x,y,z\n", "line 1: the header must be label,workplane_x,"),
        (f"{HEADER}\na,0,0,0,1,2\n", "line 2: expected 7 columns, got 6"),
        (f"{HEADER}\na,0,0,0,1,2,3\nb,0,0,0,1,two,3\n", r"line 3 \(b, robot\): .* not three"),
        (
            f"{HEADER}\na,0,0,0,1,2,3\n\na,1,0,0,1,2,3\n",
            "line 4: label 'a' is already used on line 2",
        ),
        (f"{HEADER}\na,0,0,0,1,2,3\n", "at least 3 point pairs, got 1"),
    ],
)
def test_a_bad_csv_line_is_named(text: str, message: str) -> None:
    with pytest.raises(PairError, match=message):
        parse_csv(text, "pairs.csv")


def test_a_missing_csv_is_named(tmp_path: Path) -> None:
    with pytest.raises(PairError, match=r"nope\.csv cannot be read"):
        csv_pairs(tmp_path / "nope.csv")


def test_touch_points_come_from_the_board_and_unknown_names_are_refused() -> None:
    board = BoardConfig()
    points = touch_points(board, ["100", "102", "T6"])
    assert points["102"].tolist() == [0.8, 0.6, 0.0] and points["T6"].tolist() == [0.4, 0.3, 0.0]
    with pytest.raises(PairError, match=r"names \['104'\], which workspace.board does not have"):
        touch_points(board, ["100", "101", "104"])
    with pytest.raises(PairError, match="names a marker twice"):
        touch_points(board, ["100", "101", "100"])
    with pytest.raises(PairError, match="at least 3 markers"):
        touch_points(board, ["100", "101"])


def test_the_tip_counts_once_it_left_the_last_marker_and_held_still() -> None:
    last = np.zeros(3)
    tip = StillTip(0.001, 1.0, previous=last)
    for k in range(60):  # resting on the last marker: never a touch
        assert tip.add(k * 0.02, last + 0.0002) is None
    assert not tip.left
    target = np.array([0.3, 0.0, 0.0])
    assert tip.add(1.3, np.array([LEAVE_M * 1.5, 0, 0])) is None and tip.left
    found = None
    t = 1.4
    rng = np.random.default_rng(0)
    while found is None and t < 5.0:
        found = tip.add(t, target + rng.normal(0, 0.0001, 3))
        t += 0.02
    assert found is not None and t == pytest.approx(2.42, abs=0.03)  # 1 s after arriving
    assert np.linalg.norm(found - target) < 0.0001


def test_a_moving_tip_restarts_its_window() -> None:
    tip = StillTip(0.001, 0.5)
    for k in range(100):  # 1 cm/s: 0.2 mm per sample, 5 mm per window
        assert tip.add(k * 0.02, np.array([k * 0.0002, 0.0, 0.0])) is None


def test_the_sim_robot_touches_where_its_base_says_with_its_noise() -> None:
    config = SimConfig()
    base = base_pose(config.robot)
    assert np.allclose(base.rotation, rpy_matrix((0, 0, 180)))
    assert np.allclose(base.apply([0.0, 0.0, 0.0])[0], config.robot.base_position)
    tcp = SimTcp(config, seed=4)
    wp = np.array([0.8, 0.6, 0.0])
    landed = tcp.touch(wp, 10.0)
    assert tcp.moving(10.2) and not tcp.moving(10.5)
    assert np.linalg.norm(landed - tcp.to_base(wp)) < 0.005  # within 5 sigma of 1 mm per axis
    mid = tcp.position(10.2)
    assert np.linalg.norm(mid - landed) > 0.02  # on its way, lifted
    assert np.linalg.norm(tcp.position(11.0) - landed) < 0.001


def test_the_fit_of_sim_touches_maps_workplane_points_to_the_true_robot_frame() -> None:
    config = SimConfig()
    tcp = SimTcp(config, seed=1)
    corners = np.array([[0, 0, 0], [0, 0.6, 0], [0.8, 0.6, 0], [0.8, 0, 0.0]])
    robot = np.array([tcp.touch(c, 0.0) for c in corners])
    model = RobotFrameModel.from_fit(fit_rigid(corners, robot), list("abcd"), 0.005, "sim")
    truth = base_pose(config.robot).inverse()
    on_table = np.array([[0.4, 0.3, 0.0], [0.26, 0.40, 0.0]])
    assert np.linalg.norm(model.to_robot(on_table) - truth.apply(on_table), axis=1).max() < 0.003
    p = model.point_robot(Point3(frame="workplane", x=0.4, y=0.3, z=0.0))
    assert p.frame == "robot_base"
    assert in_robot_frame(model, Point3(frame="camera:cam0", x=0, y=0, z=1)) is None
    assert in_robot_frame(None, p) is None


def test_the_file_round_trips_and_bad_files_say_why(tmp_path: Path) -> None:
    base = base_pose(SimConfig().robot)
    model = RobotFrameModel(base, (0.001, 0.002, 0.001), ("a", "b", "c"), 0.005, "csv")
    path = save_robot_frame(tmp_path / "cell.robot.json", model, {"pairs": []})
    again = load_robot_frame(path)
    assert again.same_as(model) and again.labels == ("a", "b", "c") and again.source == "csv"
    with pytest.raises(RobotFrameFileError, match="does not exist"):
        load_robot_frame(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    for text, why in [
        ("{", "not JSON"),
        ('{"format": "deixis.workspace/1"}', "unknown format 'deixis.workspace/1'"),
        ('{"format": "deixis.robot/1", "robot": {"translation": [0, 0]}}', "invalid robot frame"),
    ]:
        bad.write_text(text, encoding="utf-8")
        with pytest.raises(RobotFrameFileError, match=why):
            load_robot_frame(bad)


def test_messages_refuse_wrong_frames_and_non_unit_quaternions() -> None:
    good = dict(
        translation=(1.0, 0.3, 0.0),
        quaternion=(0.0, 0.0, 1.0, 0.0),
        residuals_m=[0.001] * 3,
        rms_m=0.001,
        max_residual_m=0.005,
        source="typed",
        stamp=1.0,
    )
    RobotFrame.model_validate(good)
    with pytest.raises(ValidationError, match="unit quaternion"):
        RobotFrame.model_validate({**good, "quaternion": (0.0, 0.0, 2.0, 0.0)})
    with pytest.raises(ValidationError, match="one entry per pair"):
        RobotFrame.model_validate({**good, "labels": ["a"]})
    wp = Point3(frame="workplane", x=0, y=0, z=0)
    with pytest.raises(ValidationError, match="'robot_base' frame"):
        TcpPose(position=wp, stamp=1.0)
    with pytest.raises(ValidationError, match="position_robot must be in the 'robot_base'"):
        RobotCommand(
            task_id="t", action="pick", target_id="b", target_name="b", position=wp,
            position_robot=wp, stamp=1.0,
        )  # fmt: skip


def test_the_robot_settings_have_their_defaults() -> None:
    s = scene_settings()
    assert s.robot.file is None and s.calibrate.robot.max_residual_m == 0.005
    assert s.calibrate.robot.markers == ["100", "101", "102", "103"]


def test_the_pointer_adds_robot_frame_points_once_it_has_a_frame() -> None:
    settings = scene_settings(
        [*(f"pointer.joint_depth_m.{j}=0" for j in ("shoulder", "elbow", "wrist"))]
    )
    pointer = Pointer(settings, WorkspaceModel.from_corners("cam0", CORNERS))
    joints = {f"right_{j}": p for j, p in ARM.items()}
    depth, person = depth_with(joints), person_at(joints)

    def right() -> PointedPoint:
        out: list[PointedPoint] = []
        for seq in range(6):
            out = pointer.process(people_of(person, seq), decoded_frame(depth, seq))
        return next(m for m in out if m.hand == "right")

    before = right()
    assert before.valid and before.point_robot is None
    model = RobotFrameModel(base_pose(SimConfig().robot), (0.0, 0.0, 0.0))
    pointer.set_robot_frame(model)
    after = right()
    assert after.point_workplane is not None and after.point_robot is not None
    expected = model.to_robot(after.point_workplane.as_tuple())[0]
    assert after.point_robot.frame == "robot_base"
    assert np.allclose(after.point_robot.as_tuple(), expected, atol=1e-12)
