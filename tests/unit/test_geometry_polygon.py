"""Workspace polygon containment, and the reference's camera-frame box."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.geometry import (
    GeometryError,
    camera_to_workplane,
    contains,
    frame_from_axes,
    reference_box_contains,
)

SQUARE = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]])
# An L shape: the square minus its upper-right quarter (non-convex).
ELL = np.array([[0, 0], [0, 1.0], [0.5, 1.0], [0.5, 0.5], [1.0, 0.5], [1.0, 0]])


def test_square_inside_outside() -> None:
    pts = np.array([[0.5, 0.5], [1.5, 0.5], [-0.1, 0.2], [0.5, 1.01], [0.99, 0.01]])
    assert contains(SQUARE, pts).tolist() == [True, False, False, False, True]


def test_edges_and_vertices_count_inside() -> None:
    pts = np.array([[0.0, 0.5], [1.0, 0.3], [0.5, 0.0], [0.5, 1.0], [0, 0], [1, 1], [1.0, 0.0]])
    assert contains(SQUARE, pts).all()
    assert not contains(SQUARE, [[1.0 + 1e-6, 0.5]])[0]


def test_non_convex_notch_is_outside() -> None:
    pts = np.array([[0.75, 0.75], [0.25, 0.75], [0.75, 0.25], [0.5, 0.75], [0.75, 0.5]])
    assert contains(ELL, pts).tolist() == [False, True, True, True, True]


def test_order_and_nan() -> None:
    pts = np.array([[0.25, 0.25], [0.75, 0.75], [np.nan, 0.5]])
    assert contains(ELL[::-1], pts).tolist() == contains(ELL, pts).tolist() == [True, False, False]


def test_bad_polygons_raise() -> None:
    with pytest.raises(GeometryError):
        contains(SQUARE[:2], [[0.5, 0.5]])
    with pytest.raises(GeometryError):
        contains(np.zeros((4, 3)), [[0.5, 0.5]])


def test_horizontal_edges_and_vertex_rays_do_not_double_count() -> None:
    # Points level with vertices and horizontal edges are the classic even-odd pitfall.
    diamond = np.array([[0.0, 1.0], [1.0, 2.0], [2.0, 1.0], [1.0, 0.0]])
    pts = np.array([[0.5, 1.0], [1.5, 1.0], [-0.5, 1.0], [2.5, 1.0], [1.0, 2.5], [1.0, -0.5]])
    assert contains(diamond, pts).tolist() == [True, True, False, False, False, False]
    step = np.array([[0, 0], [0, 2.0], [1.0, 2.0], [1.0, 1.0], [2.0, 1.0], [2.0, 0]])
    assert contains(step, [[0.5, 1.0], [1.5, 1.0], [2.5, 1.0], [-0.5, 1.0]]).tolist() == [
        True,
        True,
        False,
        False,
    ]


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(3, 12))
def test_convex_polygon_matches_half_planes(seed: int, m: int) -> None:
    rng = np.random.default_rng(seed)
    angles = np.sort(rng.uniform(0, 2 * np.pi, m))
    if np.min(np.diff(np.r_[angles, angles[0] + 2 * np.pi])) < 1e-3:
        return
    radius = rng.uniform(0.2, 2.0)
    poly = np.column_stack([np.cos(angles), np.sin(angles)]) * radius + rng.uniform(-1, 1, 2)
    pts = rng.uniform(-3, 3, (200, 2))
    a, b = poly, np.roll(poly, -1, axis=0)
    cross = (b[None, :, 0] - a[None, :, 0]) * (pts[:, None, 1] - a[None, :, 1]) - (
        b[None, :, 1] - a[None, :, 1]
    ) * (pts[:, None, 0] - a[None, :, 0])
    expected = np.all(cross >= 0, axis=1)  # counter-clockwise: inside is on the left
    margin = np.min(np.abs(cross), axis=1) > 1e-9
    assert np.array_equal(contains(poly, pts)[margin], expected[margin])


def tilted_board(yaw_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """80x60 cm board tilted 40 degrees away from the camera and turned by ``yaw_deg``."""
    a, b = np.deg2rad(40), np.deg2rad(yaw_deg)
    ex = np.array([1.0, 0, 0])
    ey = np.array([0, -np.cos(a), np.sin(a)])  # board "up" recedes from the camera
    x = np.cos(b) * ex + np.sin(b) * ey
    y = -np.sin(b) * ex + np.cos(b) * ey
    origin = np.array([-0.4, 0.25, 1.0])
    local = np.array([[0, 0], [0, 0.6], [0.8, 0.6], [0.8, 0]])
    return origin + local[:, :1] * x + local[:, 1:] * y, origin, x, y


def test_reference_box_accepts_table_points_off_a_turned_board() -> None:
    corners, origin, x, y = tilted_board(yaw_deg=30)
    frame = frame_from_axes(corners)
    polygon = camera_to_workplane(frame, corners)[:, :2]
    rng = np.random.default_rng(0)
    uv = rng.uniform([-0.5, -0.5], [1.3, 1.1], (4000, 2))
    on_table = origin + uv[:, :1] * x + uv[:, 1:] * y  # all on the table plane
    on_board = (uv[:, 0] >= 0) & (uv[:, 0] <= 0.8) & (uv[:, 1] >= 0) & (uv[:, 1] <= 0.6)
    ours = contains(polygon, camera_to_workplane(frame, on_table)[:, :2])
    ref = reference_box_contains(corners, on_table)
    assert np.array_equal(ours, on_board)
    assert np.count_nonzero(ref & ~on_board) > 100  # the box is bigger than the board


def test_reference_box_is_strict_so_a_fronto_parallel_board_contains_nothing() -> None:
    corners = np.array([[-0.4, 0.3, 1.2], [-0.4, -0.3, 1.2], [0.4, -0.3, 1.2], [0.4, 0.3, 1.2]])
    assert not reference_box_contains(corners, [[0.0, 0.0, 1.2]])[0]
    skewed = corners + np.array([[0, 0, 0], [0, 0, 0.01], [0, 0, 0.02], [0, 0, 0.01]])
    assert reference_box_contains(skewed, [[0.0, 0.0, 1.21]])[0]
    assert not reference_box_contains(skewed, [[0.5, 0.0, 1.21]])[0]


def test_reference_box_bad_shapes_raise() -> None:
    with pytest.raises(GeometryError):
        reference_box_contains(np.zeros((3, 3)), [[0, 0, 0.0]])
    with pytest.raises(GeometryError):
        reference_box_contains(np.zeros((4, 3)), [[0, 0.0]])
