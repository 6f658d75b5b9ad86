"""Projection and deprojection against pyrealsense2 itself, for every distortion model."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.geometry import DistortionModel, Intrinsics, deproject, project

rs = pytest.importorskip("pyrealsense2")

W, H = 1280, 720
# librealsense computes in float32; its pixel outputs near x = 1280 have a 1.2e-4 px ulp.
PX_TOL = 5e-4
M_TOL_AT_1M = 1e-6

REALISTIC = {
    DistortionModel.NONE: (0.0, 0.0, 0.0, 0.0, 0.0),
    DistortionModel.MODIFIED_BROWN_CONRADY: (0.15, -0.08, 0.001, -0.002, 0.02),
    DistortionModel.INVERSE_BROWN_CONRADY: (-0.12, 0.05, -0.0015, 0.001, -0.01),
    DistortionModel.BROWN_CONRADY: (0.18, -0.1, 0.002, 0.001, 0.03),
    DistortionModel.FTHETA: (0.9, 0.0, 0.0, 0.0, 0.0),
    DistortionModel.KANNALA_BRANDT4: (-0.03, 0.01, -0.005, 0.001, 0.0),
}


INVERTING = (
    DistortionModel.INVERSE_BROWN_CONRADY,
    DistortionModel.BROWN_CONRADY,
    DistortionModel.KANNALA_BRANDT4,
)


def f32(x: float) -> float:
    return float(np.float32(x))


def make_pair(
    model: DistortionModel,
    coeffs: tuple[float, ...],
    fx: float = 910.3,
    fy: float = 911.7,
    ppx: float = 641.2,
    ppy: float = 362.9,
) -> tuple[Intrinsics, object]:
    """Our Intrinsics and an rs.intrinsics holding the same float32 values."""
    c = tuple(f32(v) for v in coeffs)
    ours = Intrinsics(
        W, H, f32(fx), f32(fy), f32(ppx), f32(ppy), model, (c[0], c[1], c[2], c[3], c[4])
    )
    theirs = rs.intrinsics()
    theirs.width, theirs.height = W, H
    theirs.fx, theirs.fy, theirs.ppx, theirs.ppy = ours.fx, ours.fy, ours.ppx, ours.ppy
    theirs.model = getattr(rs.distortion, model.value)
    theirs.coeffs = list(c)
    return ours, theirs


def assert_points_close(ours: np.ndarray, theirs: np.ndarray) -> None:
    """1e-6 m at 1 m depth on the axis, widened by 1 + r^2 off-axis.

    librealsense works in float32; off-axis the lateral coordinate is tan(angle), whose
    sensitivity to the float32 angle error grows as 1 + tan^2 (KB4, wide fields).
    """
    z = np.abs(theirs[:, 2:3])
    r2 = (theirs[:, 0:1] ** 2 + theirs[:, 1:2] ** 2) / np.maximum(z, 1e-12) ** 2
    tol = M_TOL_AT_1M * z * (1.0 + r2)
    assert np.all(np.abs(ours - theirs) <= tol), np.abs(ours - theirs).max()


def assert_pixels_close(ours: np.ndarray, theirs: np.ndarray) -> None:
    """PX_TOL, plus float32's relative precision for points projected far off the image."""
    tol = PX_TOL + 1e-6 * np.abs(theirs)
    assert np.all(np.abs(ours - theirs) <= tol), np.abs(ours - theirs).max()


def rs_deproject(theirs: object, pixels: np.ndarray, depth: np.ndarray) -> np.ndarray:
    return np.array(
        [
            rs.rs2_deproject_pixel_to_point(theirs, [float(u), float(v)], float(z))
            for (u, v), z in zip(pixels, depth, strict=True)
        ]
    )


def rs_project(theirs: object, points: np.ndarray) -> np.ndarray:
    return np.array([rs.rs2_project_point_to_pixel(theirs, [float(c) for c in p]) for p in points])


def random_pixels(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform([0.0, 0.0], [W, H], size=(n, 2)).astype(np.float32).astype(np.float64)


@pytest.mark.parametrize("model", list(DistortionModel))
def test_deproject_matches_librealsense_at_1m(model: DistortionModel) -> None:
    ours, theirs = make_pair(model, REALISTIC[model])
    rng = np.random.default_rng(1)
    px = random_pixels(rng, 400)
    depth = np.ones(len(px))
    assert_points_close(deproject(ours, px, depth), rs_deproject(theirs, px, depth))


@pytest.mark.parametrize("model", list(DistortionModel))
def test_deproject_matches_librealsense_at_random_depths(model: DistortionModel) -> None:
    ours, theirs = make_pair(model, REALISTIC[model])
    rng = np.random.default_rng(2)
    px = random_pixels(rng, 200)
    depth = rng.uniform(0.2, 4.0, len(px)).astype(np.float32).astype(np.float64)
    assert_points_close(deproject(ours, px, depth), rs_deproject(theirs, px, depth))


@pytest.mark.parametrize("model", list(DistortionModel))
def test_project_matches_librealsense(model: DistortionModel) -> None:
    ours, theirs = make_pair(model, REALISTIC[model])
    rng = np.random.default_rng(3)
    z = rng.uniform(0.3, 3.0, 400)
    xy = rng.uniform(-0.65, 0.65, (400, 2)) * z[:, None]
    pts = np.column_stack([xy, z]).astype(np.float32).astype(np.float64)
    np.testing.assert_allclose(project(ours, pts), rs_project(theirs, pts), rtol=0, atol=PX_TOL)


@settings(max_examples=40, deadline=None)
@given(
    model=st.sampled_from([m for m in DistortionModel if m is not DistortionModel.FTHETA]),
    k=st.tuples(*[st.floats(-1.0, 1.0)] * 5),
    fx=st.floats(600.0, 1500.0),  # D4xx colour/depth at 1280x720: ~640-1400
    aspect=st.floats(0.95, 1.05),
    seed=st.integers(0, 2**32 - 1),
)
def test_both_directions_match_librealsense_for_random_calibrations(
    model: DistortionModel, k: tuple[float, ...], fx: float, aspect: float, seed: int
) -> None:
    # Realistic ranges: |k1| < 0.2 etc. for Brown-Conrady, small k for KB4.
    if model is DistortionModel.KANNALA_BRANDT4:
        coeffs = (0.05 * k[0], 0.02 * k[1], 0.01 * k[2], 0.005 * k[3], 0.0)
    else:
        coeffs = (0.2 * k[0], 0.1 * k[1], 0.003 * k[2], 0.003 * k[3], 0.05 * k[4])
    ours, theirs = make_pair(model, coeffs, fx=fx, fy=fx * aspect, ppx=W / 2 + 7.3, ppy=H / 2 - 4.1)
    rng = np.random.default_rng(seed)
    px = random_pixels(rng, 25)
    if model is DistortionModel.KANNALA_BRANDT4:
        # Within ~55 degrees of the axis: further out, with these random k, the model can
        # stop being monotonic and float32 Newton in librealsense is ill-conditioned.
        rd = np.hypot((px[:, 0] - ours.ppx) / ours.fx, (px[:, 1] - ours.ppy) / ours.fy)
        px = px[rd <= 1.0]
    if model in INVERTING:
        # Compare where the undistortion converged. Where it has not (strong distortion at
        # the rim), the fixed-point iteration is chaotic and float32 vs float64 rounding
        # alone changes the answer; the fixed-seed test above covers exactness there.
        back = project(ours, deproject(ours, px, 1.0))
        px = px[np.abs(back - px).max(axis=1) < 0.01]
    depth = np.ones(len(px))
    ours_pts = deproject(ours, px, depth)
    assert_points_close(ours_pts, rs_deproject(theirs, px, depth))
    pts = ours_pts.astype(np.float32).astype(np.float64)
    assert_pixels_close(project(ours, pts), rs_project(theirs, pts))


@pytest.mark.parametrize(
    ("model", "coeffs"),
    [
        (DistortionModel.BROWN_CONRADY, (0.45, 0.3, 0.01, -0.01, 0.2)),
        (DistortionModel.INVERSE_BROWN_CONRADY, (0.45, 0.3, 0.01, -0.01, 0.2)),
        (DistortionModel.KANNALA_BRANDT4, (0.4, 0.3, 0.2, 0.1, 0.0)),
    ],
)
def test_iteration_counts_match_librealsense_where_they_matter(
    model: DistortionModel, coeffs: tuple[float, ...]
) -> None:
    # Strong distortion at the image corners: the iterations have not converged, so the
    # result depends on the exact count (10 fixed-point, 4 Newton); 9 or 11 would differ
    # from librealsense by centimetres here.
    ours, theirs = make_pair(model, coeffs, fx=500.0, fy=500.0, ppx=640.0, ppy=360.0)
    px = np.array([[0.0, 0.0], [1280.0, 720.0], [100.0, 600.0], [1200.0, 50.0]])
    depth = np.ones(4)
    np.testing.assert_allclose(
        deproject(ours, px, depth), rs_deproject(theirs, px, depth), rtol=0, atol=1e-5
    )


def test_modified_brown_conrady_deprojects_as_a_pinhole_like_librealsense() -> None:
    # librealsense asserts "cannot deproject from a forward-distorted image", but the
    # assert is compiled out: it silently ignores the coefficients.
    modified, rs_modified = make_pair(
        DistortionModel.MODIFIED_BROWN_CONRADY, REALISTIC[DistortionModel.MODIFIED_BROWN_CONRADY]
    )
    pinhole, rs_pinhole = make_pair(DistortionModel.NONE, REALISTIC[DistortionModel.NONE])
    px = random_pixels(np.random.default_rng(4), 50)
    depth = np.ones(len(px))
    np.testing.assert_array_equal(
        rs_deproject(rs_modified, px, depth), rs_deproject(rs_pinhole, px, depth)
    )
    np.testing.assert_allclose(
        deproject(modified, px, depth), deproject(pinhole, px, depth), rtol=0, atol=0
    )


def test_inverse_brown_conrady_projects_with_the_forward_modified_formula() -> None:
    coeffs = REALISTIC[DistortionModel.INVERSE_BROWN_CONRADY]
    inverse, rs_inverse = make_pair(DistortionModel.INVERSE_BROWN_CONRADY, coeffs)
    modified, rs_modified = make_pair(DistortionModel.MODIFIED_BROWN_CONRADY, coeffs)
    pts = np.array([[0.3, -0.2, 1.0], [-0.5, 0.3, 1.5], [0.01, 0.02, 0.7]])
    np.testing.assert_array_equal(rs_project(rs_inverse, pts), rs_project(rs_modified, pts))
    np.testing.assert_array_equal(project(inverse, pts), project(modified, pts))


def test_brown_conrady_and_modified_differ_in_the_tangential_terms() -> None:
    # Guards against collapsing the two forward formulas into one.
    coeffs = (0.18, -0.1, 0.01, 0.01, 0.03)
    bc, rs_bc = make_pair(DistortionModel.BROWN_CONRADY, coeffs)
    mod, _ = make_pair(DistortionModel.MODIFIED_BROWN_CONRADY, coeffs)
    pts = np.array([[0.4, -0.3, 1.0]])
    assert np.abs(project(bc, pts) - project(mod, pts)).max() > 0.05
    np.testing.assert_allclose(project(bc, pts), rs_project(rs_bc, pts), atol=PX_TOL)


@pytest.mark.parametrize(
    "model",
    [
        DistortionModel.NONE,
        DistortionModel.INVERSE_BROWN_CONRADY,
        DistortionModel.BROWN_CONRADY,
        DistortionModel.KANNALA_BRANDT4,
    ],
)
def test_round_trip_where_librealsense_inverts_the_model(model: DistortionModel) -> None:
    ours, _ = make_pair(model, REALISTIC[model])
    px = random_pixels(np.random.default_rng(5), 300)
    back = project(ours, deproject(ours, px, np.full(len(px), 1.3)))
    np.testing.assert_allclose(back, px, atol=1e-3)


@pytest.mark.parametrize("model", [DistortionModel.MODIFIED_BROWN_CONRADY, DistortionModel.FTHETA])
def test_round_trip_fails_where_librealsense_does_not_invert(model: DistortionModel) -> None:
    # Modified Brown-Conrady: deprojection ignores the coefficients. F-theta: librealsense's
    # inverse divides by atan(2 tan(w/2)) where the forward model multiplies by 2 tan(w/2).
    ours, theirs = make_pair(model, REALISTIC[model])
    px = np.array([[50.0, 40.0]])
    assert np.abs(project(ours, deproject(ours, px, 1.0)) - px).max() > 1.0
    rs_back = rs_project(theirs, rs_deproject(theirs, px, np.ones(1)))
    assert np.abs(rs_back - px).max() > 1.0


def test_shapes_single_point_and_scalar_depth() -> None:
    ours, _ = make_pair(DistortionModel.BROWN_CONRADY, REALISTIC[DistortionModel.BROWN_CONRADY])
    assert project(ours, [0.1, 0.2, 1.0]).shape == (1, 2)
    assert deproject(ours, [100.0, 200.0], 1.5).shape == (1, 3)
    assert deproject(ours, [[100.0, 200.0], [3.0, 4.0]], 1.5)[:, 2].tolist() == [1.5, 1.5]
    assert project(ours, np.empty((0, 3))).shape == (0, 2)


def test_depth_is_the_z_coordinate_and_principal_point_maps_to_axis() -> None:
    ours, _ = make_pair(DistortionModel.KANNALA_BRANDT4, REALISTIC[DistortionModel.KANNALA_BRANDT4])
    p = deproject(ours, [ours.ppx, ours.ppy], 2.0)[0]
    np.testing.assert_allclose(p, [0.0, 0.0, 2.0], atol=1e-6)


@pytest.mark.parametrize(
    ("pixels", "depth"),
    [
        (np.zeros((3, 3)), np.ones(3)),
        (np.zeros((3, 2)), np.ones(2)),
        (np.zeros((3, 2)), np.ones((3, 1))),
    ],
)
def test_bad_shapes_raise(pixels: np.ndarray, depth: np.ndarray) -> None:
    ours, _ = make_pair(DistortionModel.NONE, REALISTIC[DistortionModel.NONE])
    with pytest.raises(ValueError):
        deproject(ours, pixels, depth)


def test_project_rejects_bad_point_shape() -> None:
    ours, _ = make_pair(DistortionModel.NONE, REALISTIC[DistortionModel.NONE])
    with pytest.raises(ValueError):
        project(ours, np.zeros((4, 2)))


def test_point_at_zero_depth_projects_to_non_finite_like_librealsense() -> None:
    ours, _ = make_pair(DistortionModel.NONE, REALISTIC[DistortionModel.NONE])
    assert not np.all(np.isfinite(project(ours, [0.1, 0.1, 0.0])))
