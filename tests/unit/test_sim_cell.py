"""Rendered frames of the simulated cell: determinism, ArUco, depth, keypoints, timing."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from schemas.pose import COCO17
from services.geometry import DistortionModel
from services.sim import SimConfig, SimulatedCell
from services.sim.scene import (
    marker_centres_workplane,
    marker_corners_workplane,
    project,
    transform,
)
from settings.sim import BystanderConfig, CameraConfig
from tests.helpers.sim_camera import geometry_intrinsics

UPPER_BODY = ("nose", "left_shoulder", "right_shoulder", "left_wrist", "right_wrist")


@pytest.fixture(scope="module")
def cell() -> SimulatedCell:
    return SimulatedCell(SimConfig())


def _holding_seq(cell: SimulatedCell, step_index: int) -> int:
    op = cell.operator.op
    step = cell.operator.steps[step_index]
    t = step.start + op.pause_s + op.raise_s + op.settle_s + step.hold_s / 2
    return round(t * cell.fps)


def _camera_matrix(cell: SimulatedCell) -> NDArray[np.float64]:
    i = cell.intrinsics
    return np.array([[i.fx, 0.0, i.ppx], [0.0, i.fy, i.ppy], [0.0, 0.0, 1.0]])


def _detect(color: NDArray[np.uint8]) -> dict[int, NDArray[np.float64]]:
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_ARUCO_ORIGINAL)
    detector = cv2.aruco.ArucoDetector(dictionary)
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(color, cv2.COLOR_RGB2GRAY))
    if ids is None:
        return {}
    return {
        int(i): np.asarray(c, dtype=np.float64).reshape(4, 2)
        for c, i in zip(corners, ids.ravel(), strict=True)
    }


def test_frame_shapes_and_types(cell: SimulatedCell) -> None:
    f = cell.render(0)
    assert f.color.shape == (480, 640, 3) and f.color.dtype == np.uint8
    assert f.depth.shape == (480, 640) and f.depth.dtype == np.uint16
    assert cell.depth_scale == 0.001
    i = cell.intrinsics
    assert (i.width, i.height, i.model, len(i.coeffs)) == (640, 480, "none", 5)


def test_the_sims_intrinsics_as_the_geometrys_keep_every_field_and_the_distortion() -> None:
    camera = CameraConfig(
        distortion_model="modified_brown_conrady", distortion_coeffs=(0.1, -0.05, 0.001, 0.002, 0.0)
    )
    i = SimulatedCell(SimConfig(camera=camera), 848, 480).intrinsics
    g = geometry_intrinsics(i)
    assert (g.width, g.height, g.fx, g.fy, g.ppx, g.ppy) == (
        i.width,
        i.height,
        i.fx,
        i.fy,
        i.ppx,
        i.ppy,
    )
    assert g.model is DistortionModel.MODIFIED_BROWN_CONRADY and g.coeffs == i.coeffs


def test_same_seed_same_frames_other_seed_differs(cell: SimulatedCell) -> None:
    twin = SimulatedCell(SimConfig())
    other = SimulatedCell(SimConfig(seed=1))
    for seq in (_holding_seq(cell, 0), 3, _holding_seq(cell, 0)):
        a, b = cell.render(seq), twin.render(seq)
        assert np.array_equal(a.color, b.color) and np.array_equal(a.depth, b.depth)
        assert a.truth.keypoints == b.truth.keypoints
    seq = _holding_seq(cell, 0)
    a, c = cell.render(seq), other.render(seq)
    assert not np.array_equal(a.depth, c.depth) and not np.array_equal(a.color, c.color)
    assert (
        a.truth.joints_camera["right_wrist"].tolist()
        != c.truth.joints_camera["right_wrist"].tolist()
    )


def test_aruco_markers_found_and_placed(cell: SimulatedCell) -> None:
    k = _camera_matrix(cell)
    cfg = cell.config
    truth = {
        m: transform(cell.world_to_camera, c) for m, c in marker_centres_workplane(cfg).items()
    }
    s = cfg.board.marker_size_m / 2
    square = np.array([[-s, s, 0], [s, s, 0], [s, -s, 0], [-s, -s, 0]], dtype=np.float64)
    for seq in (0, _holding_seq(cell, 3)):
        f = cell.render(seq)
        found = _detect(f.color)
        assert set(found) >= {100, 101, 102, 103}
        gray = cv2.cvtColor(f.color, cv2.COLOR_RGB2GRAY)
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01)
        board_obj, board_img = [], []
        for mid in (100, 101, 102, 103):
            corners = found[mid]
            expected = project(
                cell.intrinsics, transform(cell.world_to_camera, marker_corners_workplane(cfg, mid))
            )
            assert np.max(np.linalg.norm(corners - expected, axis=1)) < 1.6  # pixels
            refined = cv2.cornerSubPix(
                gray, corners.astype(np.float32).reshape(4, 1, 2), (3, 3), (-1, -1), crit
            )
            ok, _, tvec = cv2.solvePnP(
                square, refined.reshape(4, 2), k, None, flags=cv2.SOLVEPNP_IPPE_SQUARE
            )
            err = float(np.linalg.norm(tvec.ravel() - truth[mid]))
            print(f"\nmarker {mid}: single-marker IPPE_SQUARE error {100 * err:.1f} cm")
            # One 8 cm marker spans ~25x16 px here: 0.3 px of corner noise is ~2-4 cm in depth.
            assert ok and err < 0.05
            board_obj.append(marker_corners_workplane(cfg, mid))
            board_img.append(corners)
        # All 16 corners as one planar board pin the workspace down to millimetres.
        ok, rvec, tvec = cv2.solvePnP(
            np.concatenate(board_obj), np.concatenate(board_img), k, None, flags=cv2.SOLVEPNP_IPPE
        )
        rot, _ = cv2.Rodrigues(rvec)
        for mid, p in marker_centres_workplane(cfg).items():
            assert np.linalg.norm(rot @ p + tvec.ravel() - truth[mid]) < 0.01


def test_depth_at_marker_centres_matches_truth(cell: SimulatedCell) -> None:
    corners = cell.corners_camera()
    uv = project(cell.intrinsics, corners)
    for seq in range(0, 60, 7):
        f = cell.render(seq)
        for p, (u, v) in zip(corners, uv, strict=True):
            raw = int(f.depth[round(v), round(u)])
            if raw == 0:
                continue  # a dropout is legitimate
            z = raw * cell.depth_scale
            sigma = 0.0005 + 0.0015 * p[2] ** 2
            # The pixel centre is up to half a pixel off the marker centre on a tilted plane.
            assert abs(z - p[2]) < 4 * sigma + 0.004


def test_depth_noise_grows_with_distance(cell: SimulatedCell) -> None:
    frames = np.stack([cell.render(s).depth for s in range(0, 24)]).astype(np.float64)
    clean = cell._renderer.static_z  # the clean buffer is the reference
    valid = np.all(frames > 0, axis=0) & np.isfinite(clean)
    std = frames.std(axis=0) * cell.depth_scale
    near = valid & (clean > 1.4) & (clean < 1.6)
    far = valid & (clean > 3.0) & (clean < 3.4)
    s_near, s_far = float(np.median(std[near])), float(np.median(std[far]))
    print(f"\ndepth noise std: {1000 * s_near:.1f} mm at ~1.5 m, {1000 * s_far:.1f} mm at ~3.2 m")
    assert near.sum() > 1000 and far.sum() > 1000
    assert s_far > 2.5 * s_near
    assert 0.001 < s_near < 0.008


def test_keypoints_visible_at_rest_and_pointing(cell: SimulatedCell) -> None:
    for seq, phase in (
        (0, "rest"),
        (_holding_seq(cell, 0), "holding"),
        (_holding_seq(cell, 13), "holding"),
    ):
        f = cell.render(seq)
        assert f.truth.phase == phase
        for name in UPPER_BODY:
            u, v = f.truth.keypoints[name]
            assert 0 <= u < 640 and 0 <= v < 480, name
            assert f.truth.visible[name], (seq, name)
        assert not f.truth.visible["left_ankle"]  # hidden by the table


def test_keypoints_are_projected_joints(cell: SimulatedCell) -> None:
    f = cell.render(_holding_seq(cell, 5))
    assert set(f.truth.keypoints) == set(COCO17)
    for name in COCO17:
        uv = project(cell.intrinsics, f.truth.joints_camera[name])
        assert np.allclose(uv, f.truth.keypoints[name])
    assert "right_index_tip" in f.truth.joints_camera and "left_index_tip" in f.truth.joints_camera


def test_truth_of_a_pointing_frame(cell: SimulatedCell) -> None:
    f = cell.render(_holding_seq(cell, 2))
    t = f.truth
    assert t.hand == "right" and t.aimed_target == "T3" and t.gesture_index == 2
    assert t.aimed_point_camera is not None and t.ray_hit_camera is not None
    assert np.allclose(t.aimed_point_camera, cell.targets_camera()["T3"])
    n, d = cell.plane
    assert abs(float(n @ t.ray_hit_camera) + d) < 1e-9
    assert np.linalg.norm(t.ray_hit_camera - t.aimed_point_camera) < 0.10
    # The wrist pixel carries the arm's depth: a few cm in front of the joint centre at most.
    u, v = t.keypoints["right_wrist"]
    z = f.depth[round(v), round(u)] * cell.depth_scale
    if z > 0:
        assert -0.06 < z - t.joints_camera["right_wrist"][2] < 0.02
    rest = cell.render(0).truth
    assert rest.hand is None and rest.ray_hit_camera is None and rest.aimed_target is None


def test_bystander_walks_behind(cell: SimulatedCell) -> None:
    busy = SimulatedCell(SimConfig(bystander=BystanderConfig(enabled=True)))
    xs = []
    for seq in (0, 45, 90):
        t = busy.render(seq).truth
        assert t.bystander_keypoints is not None and t.bystander_visible is not None
        xs.append(t.bystander_keypoints["nose"][0])
        msg = t.to_message("cam0", seq, 0.0)
        assert len(msg.bystanders) == 1
        assert set(msg.bystanders[0]) == {k for k, v in t.bystander_visible.items() if v}
    assert xs[0] != xs[1] != xs[2]
    assert cell.render(0).truth.bystander_keypoints is None


def test_render_timing(cell: SimulatedCell) -> None:
    seqs = list(range(0, 3000, 13))
    wall, cpu = [], []
    for s in seqs:
        t0, c0 = time.perf_counter(), time.process_time()
        cell.render(s)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    w = 1000 * np.array(wall)
    print(
        f"\nrender 640x480: median {np.median(w):.2f} ms, p99 {np.percentile(w, 99):.2f} ms "
        f"(cpu median {1000 * np.median(cpu):.2f} ms) over {len(seqs)} frames"
    )


def test_truth_converts_to_wire_message(cell: SimulatedCell) -> None:
    seq = _holding_seq(cell, 1)
    msg = cell.render(seq).truth.to_message("cam0", seq, 1.0e9)
    again = type(msg).model_validate(msg.model_dump())
    assert again == msg
    assert msg.phase == "holding" and msg.hand == "right" and msg.aimed_target == "T2"
    assert msg.ray_hit is not None and msg.ray_hit.frame == "camera:cam0"
    assert msg.aimed_point_workplane is not None and msg.aimed_point_workplane.frame == "workplane"
    assert set(msg.keypoints) == set(COCO17)
