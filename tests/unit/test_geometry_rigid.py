"""The rigid fit (Kabsch, no scale): transforms recovered through noise, never a reflection,
degenerate sets and pairs over the threshold refused with what to fix."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from services.calibrate.truth import rotation_angle_deg
from services.geometry import RigidFitError, RigidTransform, fit_checked, fit_rigid
from services.geometry.rigid import spread
from services.sim.robot import base_pose as base_matrix
from settings.sim import RobotConfig, SimConfig

CORNERS = np.array([[0, 0, 0], [0, 0.6, 0], [0.8, 0.6, 0], [0.8, 0, 0.0]])


def base_pose(robot: RobotConfig) -> RigidTransform:
    """The simulated robot base's true pose in the workplane, as a RigidTransform."""
    m = base_matrix(robot)
    return RigidTransform(m[:3, :3], m[:3, 3])


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(3, 12),
    noise=st.sampled_from([0.0, 1e-4, 1e-3]),
)
def test_a_random_rigid_transform_is_recovered_through_noise(
    seed: int, n: int, noise: float
) -> None:
    rng = np.random.default_rng(seed)
    truth = RigidTransform(random_rotation(rng), rng.uniform(-2, 2, 3))
    a = rng.uniform(-0.5, 0.5, (n, 3))
    off_line = spread(a)[1]
    assume(off_line >= 0.1)  # what check_spread guarantees a calibration, and more
    b = truth.apply(a) + rng.normal(0, noise, (n, 3))
    fit = fit_rigid(a, b)
    r = fit.transform.rotation
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-9)
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-9)
    # A bound many sigma wide: the angle error scales as noise / spread, / sqrt(n).
    assert rotation_angle_deg(r, truth.rotation) <= max(1e-4, np.degrees(10 * noise / off_line))
    centre = a.mean(0)
    assert np.linalg.norm(fit.transform.apply(centre) - truth.apply(centre)) <= 1e-9 + 6 * noise
    assert fit.residuals_m.shape == (n,)
    assert np.all(fit.residuals_m >= 0) and fit.rms_m <= fit.max_m + 1e-15
    if noise == 0.0:
        assert fit.max_m < 1e-9


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 10))
def test_a_mirrored_set_gets_a_proper_rotation_never_a_reflection(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.uniform(-0.5, 0.5, (n, 3))
    mirror = np.diag([1.0, 1.0, -1.0]) @ random_rotation(rng)
    fit = fit_rigid(a, a @ mirror.T)
    assert np.linalg.det(fit.transform.rotation) == pytest.approx(1.0, abs=1e-9)


def test_a_mirrored_set_is_refused_by_its_residuals() -> None:
    """Points off the table (a mirror of coplanar points is a rotation, so one is raised) given
    in a left-handed robot frame: no rotation fits them."""
    points = np.vstack([CORNERS, [0.4, 0.3, 0.3]])
    mirrored = points * [1.0, -1.0, 1.0]
    with pytest.raises(RigidFitError, match="off \\(max allowed 5 mm\\)") as err:
        fit_checked(points, mirrored, 0.005, 0.05)
    assert err.value.fit is not None and err.value.fit.max_m > 0.05


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 8), off=st.floats(0.0, 0.004))
def test_near_collinear_sets_are_refused_in_either_frame(seed: int, n: int, off: float) -> None:
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    line = np.outer(rng.uniform(-0.5, 0.5, n), direction) + rng.normal(0, off / 3, (n, 3))
    line[0] -= direction * 0.5  # spread along the line, whatever the draw
    line[1] += direction * 0.5
    with pytest.raises(RigidFitError, match=r"workplane points lie on one line.*add a point away"):
        fit_checked(line, line + 1.0, 0.005, 0.05, ("workplane", "robot base"))
    board = np.vstack([CORNERS, CORNERS[:1]])[: max(n, 3)] if n <= 5 else CORNERS
    with pytest.raises(RigidFitError, match="robot base points lie on one line"):
        fit_checked(board, line[: len(board)], 0.005, 0.05, ("workplane", "robot base"))


def test_coincident_points_are_refused_with_what_to_touch() -> None:
    spot = np.full((4, 3), 0.3) + np.random.default_rng(1).normal(0, 0.001, (4, 3))
    with pytest.raises(RigidFitError, match=r"within .* mm \(RMS\) of one spot: touch points"):
        fit_checked(spot, spot, 0.005, 0.05)


def test_too_few_or_bad_pairs_are_refused() -> None:
    with pytest.raises(RigidFitError, match="at least 3 point pairs, got 2"):
        fit_rigid(CORNERS[:2], CORNERS[:2])
    with pytest.raises(RigidFitError, match="same shape"):
        fit_rigid(CORNERS, CORNERS[:3])
    bad = CORNERS.copy()
    bad[1, 1] = np.nan
    with pytest.raises(RigidFitError, match="NaN or infinity"):
        fit_rigid(bad, CORNERS)


def test_the_pair_over_the_threshold_is_named_with_its_residual() -> None:
    truth = base_pose(SimConfig().robot).inverse()
    robot = truth.apply(CORNERS)
    robot[2] += [0.0, 0.03, 0.0]  # a touch on the wrong marker
    with pytest.raises(RigidFitError, match=r"leaves 102 \d+\.\d mm.*check (that pair|those)"):
        fit_checked(CORNERS, robot, 0.005, 0.05, labels=["100", "101", "102", "103"])
    fit = fit_checked(CORNERS, truth.apply(CORNERS), 0.005, 0.05)
    assert fit.max_m < 1e-9


def test_the_transform_inverts_and_its_quaternion_round_trips() -> None:
    t = base_pose(SimConfig().robot)
    p = np.array([[0.4, 0.3, 0.0], [0.1, 0.5, 0.2]])
    assert np.allclose(t.inverse().apply(t.apply(p)), p)
    again = RigidTransform.from_quaternion(t.quaternion, t.translation)
    assert np.allclose(again.rotation, t.rotation) and np.allclose(again.translation, t.translation)
    with pytest.raises(ValueError, match="proper rotation"):
        RigidTransform(np.diag([1.0, 1.0, -1.0]), np.zeros(3))


def test_four_corner_touches_with_1_mm_noise_meet_the_issue_target_in_most_draws() -> None:
    """The sim's default base, its four corner markers, 1 mm per axis: how close to the truth
    the fit lands (the issue's target: 2 mm and 0.2 degrees)."""
    base = base_pose(SimConfig().robot)
    rng = np.random.default_rng(2026)
    t_err, r_err = [], []
    for _ in range(2000):
        robot = base.inverse().apply(CORNERS) + rng.normal(0, 0.001, (4, 3))
        fitted = fit_rigid(CORNERS, robot).transform.inverse()
        t_err.append(np.linalg.norm(fitted.translation - base.translation))
        r_err.append(rotation_angle_deg(fitted.rotation, base.rotation))
    t, r = np.array(t_err), np.array(r_err)
    print(
        f"\n base error median {np.median(t) * 1000:.2f} mm (p90 {np.percentile(t, 90) * 1000:.2f}),"
        f" {np.median(r):.3f} deg (p90 {np.percentile(r, 90):.3f}); within 2 mm and 0.2 deg: "
        f"{np.mean((t <= 0.002) & (r <= 0.2)):.0%}"
    )
    assert np.median(t) <= 0.002 and np.median(r) <= 0.2
    assert np.mean((t <= 0.002) & (r <= 0.2)) >= 0.8
