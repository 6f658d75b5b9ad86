"""The fingertip found in the depth image: the end of the finger beyond the wrist, not a bolt
ahead of it, nothing where no finger is; and on the simulated cell's rendered hands."""

from __future__ import annotations

import numpy as np
import pytest

from services.geometry import Intrinsics, Plane, project
from services.pointer.fingertip import FingertipSearch, find_fingertip
from services.workspace.model import WorkspaceModel
from tests.helpers.pointer_scene import CORNERS, INTR, paint_segment
from tests.helpers.sim_camera import geometry_intrinsics

PLANE = WorkspaceModel.from_corners("cam0", CORNERS).plane  # the table z = 1.2
WRIST = np.array([0.1, -0.02, 0.9])
FORE = np.array([0.1, 0.07, 0.14])  # elbow -> wrist
AXIS = FORE / np.linalg.norm(FORE)
HAND = 0.14  # wrist to fingertip
TIP = WRIST + HAND * AXIS


def table() -> np.ndarray:
    return np.full((480, 640), 1200, np.uint16)


def hand_and_finger(depth: np.ndarray) -> np.ndarray:
    """A palm patch around the wrist and a finger on to the tip."""
    paint_segment(depth, WRIST - 0.02 * AXIS, WRIST + 0.06 * AXIS, half_width_px=5)
    return paint_segment(depth, WRIST + 0.06 * AXIS, TIP)


def find(depth: np.ndarray, direction: np.ndarray = FORE, plane: Plane = PLANE):  # type: ignore[no-untyped-def]
    return find_fingertip(depth, 0.001, INTR, plane, WRIST, direction, HAND)


def test_the_tip_is_the_end_of_the_finger() -> None:
    tip = find(hand_and_finger(table()))
    assert tip is not None
    assert np.linalg.norm(tip.point - TIP) < 0.006
    assert tip.beyond_wrist_m == pytest.approx(HAND, abs=0.006)
    u, v = project(INTR, tip.point)[0]
    assert abs(u - tip.u) < 1.0 and abs(v - tip.v) < 1.0 and tip.z == tip.point[2]


def test_a_bolt_ahead_of_the_finger_is_not_the_tip_but_a_short_hole_is_bridged() -> None:
    depth = hand_and_finger(table())
    bolt = TIP + 0.05 * AXIS  # 5 cm on, 4 cm above the table: past the 2 cm gap
    paint_segment(depth, bolt, bolt + 0.02 * AXIS, half_width_px=4)
    tip = find(depth)
    assert tip is not None and np.linalg.norm(tip.point - TIP) < 0.006
    # A 1 cm hole in the finger (stereo drop-out) does not cut it short.
    holed = table()
    paint_segment(holed, WRIST - 0.02 * AXIS, WRIST + 0.06 * AXIS, half_width_px=5)
    paint_segment(holed, WRIST + 0.06 * AXIS, WRIST + 0.09 * AXIS)
    paint_segment(holed, WRIST + 0.10 * AXIS, TIP)
    tip = find(holed)
    assert tip is not None and np.linalg.norm(tip.point - TIP) < 0.006


def test_no_finger_no_tip() -> None:
    assert find(table()) is None  # only the table: nothing above it
    stub = table()
    paint_segment(stub, WRIST - 0.02 * AXIS, WRIST + 0.01 * AXIS, half_width_px=5)
    assert find(stub) is None  # a fist: nothing past `min_beyond_m`
    assert find(hand_and_finger(table()), direction=np.zeros(3)) is None
    holes = np.zeros((480, 640), np.uint16)  # no depth at all
    assert find(holes) is None
    # The search box off the image (the wrist behind the camera's field of view).
    far = Intrinsics(width=640, height=480, fx=500.0, fy=500.0, ppx=5000.0, ppy=240.0)
    assert find_fingertip(hand_and_finger(table()), 0.001, far, PLANE, WRIST, FORE, HAND) is None


def test_the_search_stays_on_the_axis_and_above_the_table() -> None:
    depth = hand_and_finger(table())
    # Something at the tip's distance along the axis but 8 cm off it (the other hand).
    side = np.cross(AXIS, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    paint_segment(depth, TIP + 0.08 * side, TIP + 0.08 * side + 0.04 * AXIS, half_width_px=4)
    tip = find(depth)
    assert tip is not None and np.linalg.norm(tip.point - TIP) < 0.006
    # With the table plane raised over the finger, nothing is above it.
    raised = Plane(PLANE.normal, PLANE.d - 0.5)
    assert find(depth, plane=raised) is None
    assert FingertipSearch().gap_m < 0.05  # the bolt test above relies on it


def test_the_rendered_fingertip_is_found_from_the_true_wrist_and_elbow() -> None:
    """The simulated cell draws a hand with the index extended while pointing: from the true
    wrist and elbow, the tip found in its noisy depth lies within 1.5 cm of the rendered one
    in nearly every holding frame."""
    from services.sim.cell import SimulatedCell
    from settings import load_settings

    s = load_settings()
    cam = s.camera
    cell = SimulatedCell(s.sim, cam.width, cam.height, cam.fps)
    normal, d = cell.plane
    plane = Plane(normal, d)
    intr = geometry_intrinsics(cell.intrinsics)
    errors = []
    for seq in range(0, 30 * 60, 13):
        if cell.pose_at(cell.time_of(seq)).phase != "holding":
            continue
        frame = cell.render(seq)
        truth = frame.truth
        assert truth.hand is not None
        joints = truth.joints_camera
        wrist, elbow = joints[f"{truth.hand}_wrist"], joints[f"{truth.hand}_elbow"]
        fore = wrist - elbow
        found = find_fingertip(
            frame.depth,
            cell.depth_scale,
            intr,
            plane,
            wrist,
            fore,
            0.108 / 0.146 * float(np.linalg.norm(fore)),
        )
        true_tip = joints[f"{truth.hand}_index_tip"]
        errors.append(np.inf if found is None else float(np.linalg.norm(found.point - true_tip)))
        if len(errors) == 20:
            break
    assert len(errors) == 20
    assert np.mean(np.array(errors) < 0.015) >= 0.9, errors
