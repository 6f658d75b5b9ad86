"""Ray-plane intersection, including refusals and the reference's missing t > 0 check."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.geometry import (
    GeometryError,
    RayStatus,
    intersect_ray_plane,
    plane_from_three_points,
    reference_intersect,
    reference_plane,
)

# A table 1.5 m in front of the camera, facing it: n = (0, 0, -1), d = 1.5.
TABLE = plane_from_three_points([0, 0, 1.5], [1.0, 0, 1.5], [0, 1.0, 1.5])


def test_simple_hit() -> None:
    hits = intersect_ray_plane([0.1, 0.2, 0.5], [0.1, 0.3, 1.0], TABLE)
    assert hits.valid.tolist() == [True]
    assert hits.reasons == (RayStatus.OK,)
    np.testing.assert_allclose(hits.points[0], [0.1, 0.4, 1.5])
    assert hits.t[0] == pytest.approx(2.0)


def test_parallel_ray_is_refused() -> None:
    hits = intersect_ray_plane([0, 0, 1.0], [0.5, 0.2, 1.0], TABLE)
    assert hits.reasons == (RayStatus.PARALLEL,)
    assert not hits.valid[0]
    assert np.all(np.isnan(hits.points[0])) and np.isnan(hits.t[0])


def test_nearly_parallel_ray_follows_tolerance() -> None:
    origin, through = [0, 0, 1.0], [1.0, 0, 1.0 + 1e-8]
    assert intersect_ray_plane(origin, through, TABLE).reasons == (RayStatus.PARALLEL,)
    loose = intersect_ray_plane(origin, through, TABLE, parallel_tol=1e-9)
    assert loose.reasons == (RayStatus.OK,)


def test_ray_pointing_away_is_refused_but_reference_hits() -> None:
    origin, through = [0, 0, 1.0], [0.1, 0, 0.9]  # walking away from the table
    hits = intersect_ray_plane(origin, through, TABLE)
    assert hits.reasons == (RayStatus.POINTING_AWAY,)
    assert not hits.valid[0] and hits.t[0] < 0
    ref = reference_intersect(origin, through, TABLE)
    assert ref.valid[0] and ref.t[0] < 0  # the reference's defect: a hit behind the person
    np.testing.assert_allclose(ref.points[0], [-0.5, 0, 1.5])


def test_origin_on_plane_is_not_a_forward_hit() -> None:
    hits = intersect_ray_plane([0, 0, 1.5], [0, 0.1, 1.4], TABLE)
    assert hits.reasons == (RayStatus.POINTING_AWAY,)


def test_degenerate_and_non_finite_rays() -> None:
    hits = intersect_ray_plane(
        [[0.2, 0.1, 1.0], [np.nan, 0, 1.0], [0, 0, 1.0]],
        [[0.2, 0.1, 1.0], [0, 0, 1.2], [0, 0, np.inf]],
        TABLE,
    )
    assert hits.reasons == (RayStatus.DEGENERATE, RayStatus.NON_FINITE, RayStatus.NON_FINITE)
    assert not hits.valid.any()


def test_vectorised_mixed_batch_and_broadcast_origin() -> None:
    through = np.array([[0, 0, 1.2], [0.3, 0, 1.0], [0, 0, 0.8], [0.2, 0.2, 1.25]])
    hits = intersect_ray_plane([0.0, 0.0, 1.0], through, TABLE)
    assert len(hits) == 4
    assert hits.reasons == (
        RayStatus.OK,
        RayStatus.PARALLEL,
        RayStatus.POINTING_AWAY,
        RayStatus.OK,
    )
    np.testing.assert_allclose(hits.points[[0, 3]], [[0, 0, 1.5], [0.4, 0.4, 1.5]])
    assert hits.valid.tolist() == [True, False, False, True]


def test_mismatched_batches_raise() -> None:
    with pytest.raises(GeometryError):
        intersect_ray_plane(np.zeros((2, 3)), np.ones((3, 3)), TABLE)
    with pytest.raises(GeometryError):
        intersect_ray_plane(np.zeros(2), np.ones(2), TABLE)


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_forward_hits_lie_on_plane_and_on_the_ray(seed: int) -> None:
    rng = np.random.default_rng(seed)
    p = rng.uniform(-1, 1, (3, 3)) + np.array([0, 0, 2.0])
    plane = plane_from_three_points(p[0], p[1], p[2])
    origin = rng.uniform(-1, 1, 3)
    through = origin + rng.normal(size=3) * rng.uniform(0.05, 0.6)
    hits = intersect_ray_plane(origin, through, plane)
    reason = hits.reasons[0]
    u = through - origin
    denom = float(plane.normal @ u)
    if reason is RayStatus.OK:
        assert hits.t[0] > 0
        assert abs(plane.signed_distance(hits.points)[0]) < 1e-9 * max(1.0, hits.t[0])
        np.testing.assert_allclose(hits.points[0], origin + hits.t[0] * u, rtol=1e-12)
    elif reason is RayStatus.POINTING_AWAY:
        assert hits.t[0] <= 0
        assert reference_intersect(origin, through, plane).valid[0] == (abs(denom) > 1e-8)
    else:
        assert reason is RayStatus.PARALLEL
        assert abs(denom) <= 1e-6 * np.linalg.norm(u)


def test_reference_threshold_is_absolute() -> None:
    # 1e-8 in whatever unit the corners are in; the reference's ROS 2 node used 1e-6.
    origin, through = np.array([0, 0, 1.0]), np.array([1.0, 0, 1.0 + 5e-9])
    assert not reference_intersect(origin, through, TABLE).valid[0]
    assert reference_intersect(origin, through, TABLE, eps=1e-9).valid[0]


def test_reference_plane_with_zero_normal_reports_parallel() -> None:
    line = np.array([[0, 0, 1.0], [1, 0, 1.0], [2, 0, 1.0], [3, 0, 1.0]])
    plane = reference_plane(line)
    assert reference_intersect([0, 0, 0.0], [0, 0, 1.0], plane).reasons == (RayStatus.PARALLEL,)
    assert intersect_ray_plane([0, 0, 0.0], [0, 0, 1.0], plane).reasons == (RayStatus.PARALLEL,)
