"""Plane construction, least-squares fit and the reference plane."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from services.geometry import (
    GeometryError,
    Plane,
    fit_plane,
    plane_from_three_points,
    reference_plane,
)

unit_floats = st.floats(-1.0, 1.0)


def random_unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def test_three_points_facing_camera() -> None:
    plane = plane_from_three_points([0, 0, 1.0], [1.0, 0, 1.0], [0, 1.0, 1.0])
    np.testing.assert_allclose(plane.normal, [0, 0, -1.0])
    assert plane.d == pytest.approx(1.0)
    assert plane.residual_m == 0.0


def test_three_points_orientation_does_not_depend_on_order() -> None:
    a = plane_from_three_points([0, 0, 2.0], [1.0, 0, 2.5], [0, 1.0, 2.0])
    b = plane_from_three_points([0, 1.0, 2.0], [1.0, 0, 2.5], [0, 0, 2.0])
    np.testing.assert_allclose(a.normal, b.normal)
    assert a.d > 0 and b.d == pytest.approx(a.d)


@pytest.mark.parametrize(
    "points",
    [
        ([0, 0, 1.0], [1.0, 0, 1.0], [2.0, 0, 1.0]),
        ([0, 0, 1.0], [0, 0, 1.0], [0, 1.0, 1.0]),
        ([0.1, 0.2, 1.0], [0.1, 0.2, 1.0], [0.1, 0.2, 1.0]),
    ],
)
def test_three_points_collinear_or_coincident_raise(points: tuple[list[float], ...]) -> None:
    with pytest.raises(GeometryError, match="collinear"):
        plane_from_three_points(*points)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 40), noise=st.floats(0.0, 0.005))
def test_fit_recovers_plane_and_faces_camera(seed: int, n: int, noise: float) -> None:
    rng = np.random.default_rng(seed)
    normal = random_unit(rng)
    centre = np.array([0.0, 0.0, 1.5]) + rng.uniform(-0.5, 0.5, 3)
    # A plane through (or within noise of) the camera has no side facing it: not a table.
    assume(abs(float(normal @ centre)) > 0.05)
    u = np.cross(normal, [1.0, 0, 0] if abs(normal[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    coords = rng.uniform(-0.4, 0.4, (n, 2))
    # Nearly collinear draws (three points on a line, give or take) pin down no plane: with noise
    # their fit may tilt through the true centre. A table's corners are never like that.
    assume(float(np.linalg.svd(coords - coords.mean(axis=0), compute_uv=False)[-1]) > 0.05)
    offsets = rng.normal(0.0, 1.0, n) * noise
    pts = centre + coords[:, :1] * u + coords[:, 1:] * v + offsets[:, None] * normal
    plane = fit_plane(pts)
    assert plane.d > 0.0
    assert np.linalg.norm(plane.normal) == pytest.approx(1.0)
    assert float(plane.normal @ centre) < 0.0  # camera (origin) on the normal's side
    dist = plane.signed_distance(pts)
    assert plane.residual_m == pytest.approx(float(np.sqrt(np.mean(dist**2))), abs=1e-12)
    if noise == 0.0:
        assert plane.residual_m < 1e-9
        assert abs(abs(float(plane.normal @ normal)) - 1.0) < 1e-9


def test_fit_residual_is_rms_distance() -> None:
    pts = np.array([[0, 0, 1.0], [1, 0, 1.0], [0, 1, 1.0], [1, 1, 1.0]])
    pts[:, 2] += [0.01, -0.01, -0.01, 0.01]
    plane = fit_plane(pts)
    np.testing.assert_allclose(plane.normal, [0, 0, -1.0], atol=1e-12)
    assert plane.residual_m == pytest.approx(0.01)
    assert plane.d == pytest.approx(1.0)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 20))
def test_fit_collinear_points_raise(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    start, direction = rng.uniform(-1, 1, 3), random_unit(rng)
    pts = start + rng.uniform(-1, 1, (n, 1)) * direction
    with pytest.raises(GeometryError, match="collinear"):
        fit_plane(pts)


@pytest.mark.parametrize(
    "points",
    [np.zeros((2, 3)), np.zeros((5, 2)), np.full((3, 3), np.nan), np.ones((4, 3))],
)
def test_fit_bad_input_raises(points: np.ndarray) -> None:
    with pytest.raises(GeometryError):
        fit_plane(points)


def test_plane_through_camera_faces_minus_z() -> None:
    plane = fit_plane([[0, 0, 0.0], [1, 0, 1.0], [0, 1, 0.0], [1, 1, 1.0]])
    assert plane.d == pytest.approx(0.0, abs=1e-12)
    assert plane.normal[2] < 0.0


def test_plane_is_immutable_and_validated() -> None:
    plane = fit_plane([[0, 0, 1.0], [1, 0, 1.0], [0, 1, 1.0]])
    with pytest.raises(ValueError):
        plane.normal[0] = 5.0
    with pytest.raises(GeometryError):
        Plane(normal=np.array([0.0, 0.0]), d=1.0)


def test_project_points_lands_on_plane() -> None:
    plane = plane_from_three_points([0, 0, 1.0], [1.0, 0, 1.2], [0, 1.0, 1.1])
    pts = np.random.default_rng(0).uniform(-1, 1, (20, 3))
    np.testing.assert_allclose(plane.signed_distance(plane.project_points(pts)), 0.0, atol=1e-12)


# Corners in the reference order: 0 lower-left, 1 upper-left, 2 upper-right, 3 lower-right.
BOARD = np.array([[-0.4, 0.3, 1.2], [-0.4, -0.3, 1.5], [0.4, -0.3, 1.5], [0.4, 0.3, 1.2]])


def test_reference_plane_formula() -> None:
    c = BOARD
    v = np.cross(c[1] - c[2], c[3] - c[2])
    n = v / (np.linalg.norm(v) + 1e-6)
    plane = reference_plane(c)
    np.testing.assert_array_equal(plane.normal, n)
    assert plane.d == -float(np.dot(n, c[3]))
    assert plane.d > 0  # this corner order (as seen in the image) faces the camera
    assert np.linalg.norm(plane.normal) < 1.0  # the 1e-6 makes it only nearly unit


def test_reference_plane_ignores_corner_zero_but_reports_it_in_residual() -> None:
    moved = BOARD.copy()
    moved[0] += [0.0, 0.0, 0.05]
    a, b = reference_plane(BOARD), reference_plane(moved)
    np.testing.assert_array_equal(a.normal, b.normal)
    assert a.d == b.d
    assert a.residual_m < 1e-6 < b.residual_m


def test_reference_plane_collinear_gives_zero_normal_not_an_error() -> None:
    line = np.array([[0, 0, 1.0], [1, 0, 1.0], [2, 0, 1.0], [3, 0, 1.0]])
    plane = reference_plane(line)
    np.testing.assert_array_equal(plane.normal, 0.0)


def test_reference_plane_bad_shape_raises() -> None:
    with pytest.raises(GeometryError):
        reference_plane(np.zeros((3, 3)))
