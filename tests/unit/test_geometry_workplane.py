"""Workplane frame: thesis two-quaternion construction vs direct axes; quaternion helpers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.geometry import (
    GeometryError,
    WorkplaneFrame,
    camera_to_workplane,
    first_quaternion,
    frame_from_axes,
    frame_from_quaternions,
    matrix_to_quat,
    quat_from_axis_angle,
    quat_multiply,
    quat_to_matrix,
    rotate,
    workplane_to_camera,
)

LOCAL = np.array([[0, 0, 0], [0, 0.6, 0], [0.8, 0.6, 0], [0.8, 0, 0.0]])  # 80x60 cm


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def board(seed: int, max_tilt_deg: float = 85.0) -> tuple[np.ndarray, np.ndarray]:
    """Corners and true rotation of a board facing the camera at a random tilt and heading."""
    rng = np.random.default_rng(seed)
    centre = np.array([0.0, 0.0, 1.5]) + rng.uniform(-0.4, 0.4, 3)
    toward_camera = -centre / np.linalg.norm(centre)
    # Tilt the normal away from the line of sight, then spin the board about it.
    tilt_axis = np.cross(toward_camera, rng.normal(size=3))
    tilt = np.deg2rad(rng.uniform(0, max_tilt_deg))
    z = quat_to_matrix(quat_from_axis_angle(tilt_axis, tilt)) @ toward_camera
    helper = random_rotation(rng)[:, 0]
    y = np.cross(z, helper)
    y /= np.linalg.norm(y)
    rot = np.column_stack([np.cross(y, z), y, z])
    origin = centre - rot @ np.array([0.4, 0.3, 0.0])
    return origin + LOCAL @ rot.T, rot


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_quaternion_and_axes_constructions_agree(seed: int) -> None:
    corners, rot = board(seed)
    a = frame_from_quaternions(corners)
    b = frame_from_axes(corners)
    np.testing.assert_allclose(a.rotation, b.rotation, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.origin, b.origin, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.rotation, rot, rtol=0, atol=1e-9)
    np.testing.assert_allclose(camera_to_workplane(a, corners), LOCAL, atol=1e-9)
    assert float(a.normal @ (np.zeros(3) - corners.mean(axis=0))) > 0  # z toward camera


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), noise=st.floats(1e-4, 5e-3))
def test_constructions_agree_on_noisy_non_planar_corners(seed: int, noise: float) -> None:
    corners, _ = board(seed, max_tilt_deg=70)
    corners = corners + np.random.default_rng(seed + 1).normal(0, noise, corners.shape)
    a, b = frame_from_quaternions(corners), frame_from_axes(corners)
    np.testing.assert_allclose(a.rotation, b.rotation, rtol=0, atol=1e-9)


def test_board_facing_the_camera_head_on() -> None:
    # n = -z exactly: z x n = 0, the thesis's first rotation axis is undefined.
    corners = np.array([[-0.4, 0.3, 1.2], [-0.4, -0.3, 1.2], [0.4, -0.3, 1.2], [0.4, 0.3, 1.2]])
    a, b = frame_from_quaternions(corners), frame_from_axes(corners)
    expected = np.column_stack([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    np.testing.assert_allclose(a.rotation, expected, atol=1e-12)
    np.testing.assert_allclose(b.rotation, expected, atol=1e-12)
    np.testing.assert_allclose(camera_to_workplane(a, corners[3]), [[0.8, 0, 0]], atol=1e-12)


@pytest.mark.parametrize("normal", [[0, 0, 1.0], [0, 0, -1.0], [0, 1e-14, -1.0], [0.6, 0, 0.8]])
def test_first_quaternion_maps_camera_z_onto_normal(normal: list[float]) -> None:
    n = np.array(normal) / np.linalg.norm(normal)
    np.testing.assert_allclose(quat_to_matrix(first_quaternion(n)) @ [0, 0, 1.0], n, atol=1e-12)


def test_first_quaternion_identity_for_plus_z() -> None:
    np.testing.assert_array_equal(first_quaternion([0, 0, 1.0]), [0, 0, 0, 1.0])


def test_thesis_eq_338_printed_order_would_be_wrong() -> None:
    # The composition must be q2 * q1 (apply q1 first). q1 * q2 breaks z -> n in general.
    corners, _ = board(7)
    frame = frame_from_quaternions(corners)
    n = frame.normal
    q1 = first_quaternion(n)
    y1 = quat_to_matrix(q1) @ [0, 1.0, 0]
    d = frame.rotation[:, 1]
    q2 = quat_from_axis_angle(n, float(np.arctan2(np.cross(y1, d) @ n, y1 @ d)))
    np.testing.assert_allclose(quat_to_matrix(quat_multiply(q2, q1)), frame.rotation, atol=1e-12)
    assert np.abs(quat_to_matrix(quat_multiply(q1, q2)) - frame.rotation).max() > 1e-3


def test_normal_given_with_either_sign_gives_the_same_frame() -> None:
    corners, rot = board(3)
    for sign in (1.0, -1.0):
        for build in (frame_from_quaternions, frame_from_axes):
            np.testing.assert_allclose(build(corners, sign * rot[:, 2]).rotation, rot, atol=1e-9)


def test_mirrored_corner_order_is_refused() -> None:
    corners, _ = board(5)
    mirrored = corners[[3, 2, 1, 0]]  # lower-right first, as seen from under the table
    for build in (frame_from_quaternions, frame_from_axes):
        with pytest.raises(GeometryError, match="corner 3"):
            build(mirrored)


@pytest.mark.parametrize(
    "corners",
    [
        np.array([[0, 0, 1.0], [0.1, 0, 1.0], [0.2, 0, 1.0], [0.3, 0, 1.0]]),  # collinear
        np.array([[0, 0, 1.0], [0, 0, 1.0], [0.2, 0.1, 1.0], [0.3, 0, 1.0]]),  # 0 == 1
        np.zeros((3, 3)),
        np.full((4, 3), np.nan),
    ],
)
def test_degenerate_corners_raise(corners: np.ndarray) -> None:
    for build in (frame_from_quaternions, frame_from_axes):
        with pytest.raises(GeometryError):
            build(corners)


def test_edge_along_the_normal_raises() -> None:
    corners = np.array([[0, 0, 1.0], [0, 0, 1.2], [0.2, 0.1, 1.0], [0.3, 0, 1.0]])
    with pytest.raises(GeometryError, match="no direction"):
        frame_from_axes(corners, normal=[0, 0, -1.0])


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_transforms_round_trip_and_quaternion_matches(seed: int) -> None:
    corners, _ = board(seed)
    frame = frame_from_quaternions(corners)
    pts = np.random.default_rng(seed).uniform(-2, 2, (30, 3))
    np.testing.assert_allclose(
        workplane_to_camera(frame, camera_to_workplane(frame, pts)), pts, atol=1e-12
    )
    q = frame.quaternion
    assert q[3] >= 0 and np.linalg.norm(q) == pytest.approx(1.0)
    np.testing.assert_allclose(quat_to_matrix(q), frame.rotation, atol=1e-12)
    assert camera_to_workplane(frame, corners[0]).shape == (1, 3)


def test_frame_validation() -> None:
    with pytest.raises(GeometryError):
        WorkplaneFrame(origin=np.zeros(3), rotation=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(GeometryError):
        WorkplaneFrame(origin=np.zeros(2), rotation=np.eye(3))
    frame = WorkplaneFrame(origin=np.zeros(3), rotation=np.eye(3))
    with pytest.raises(ValueError):
        frame.rotation[0, 0] = 2.0


# --- rotations -----------------------------------------------------------------------


def test_axis_angle_quarter_turn_about_z() -> None:
    q = quat_from_axis_angle([0, 0, 2.0], np.pi / 2)
    np.testing.assert_allclose(q, [0, 0, np.sqrt(0.5), np.sqrt(0.5)])
    np.testing.assert_allclose(rotate(q, [1.0, 0, 0]), [[0, 1.0, 0]], atol=1e-15)


def test_zero_axis_raises() -> None:
    with pytest.raises(ValueError):
        quat_from_axis_angle([0, 0, 0.0], 1.0)


quats = st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: np.linalg.norm(q) > 0.1)


@settings(max_examples=100, deadline=None)
@given(a=quats, b=quats)
def test_multiply_composes_like_matrices(a: tuple[float, ...], b: tuple[float, ...]) -> None:
    qa, qb = np.array(a) / np.linalg.norm(a), np.array(b) / np.linalg.norm(b)
    np.testing.assert_allclose(
        quat_to_matrix(quat_multiply(qa, qb)), quat_to_matrix(qa) @ quat_to_matrix(qb), atol=1e-12
    )


@settings(max_examples=100, deadline=None)
@given(q=quats)
def test_matrix_to_quat_round_trip(q: tuple[float, ...]) -> None:
    qn = np.array(q) / np.linalg.norm(q)
    back = matrix_to_quat(quat_to_matrix(qn))
    assert min(np.abs(back - qn).max(), np.abs(back + qn).max()) < 1e-12


@pytest.mark.parametrize(
    "axis", [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [1.0, 1.0, 0], [1, 2, 3.0]]
)
def test_matrix_to_quat_near_half_turn(axis: list[float]) -> None:
    for angle in (np.pi, np.pi - 1e-9):
        q = quat_from_axis_angle(axis, angle)
        back = matrix_to_quat(quat_to_matrix(q))
        assert min(np.abs(back - q).max(), np.abs(back + q).max()) < 1e-9
