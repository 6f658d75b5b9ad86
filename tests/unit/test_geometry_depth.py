"""Robust depth look-up and keypoint deprojection: missing keypoints are never deprojected."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.geometry import (
    DistortionModel,
    Intrinsics,
    deproject,
    deproject_keypoint,
    deproject_keypoints,
    pixel_index,
    robust_depth,
    robust_depths,
)

SCALE = 0.001  # 1 mm per unit, like a D4xx
W, H = 64, 48
INTR = Intrinsics(
    W, H, 50.0, 50.0, 31.5, 23.5, DistortionModel.BROWN_CONRADY, (0.1, -0.05, 0, 0, 0)
)


def flat(value: int = 1500) -> np.ndarray:
    return np.full((H, W), value, dtype=np.uint16)


def test_median_of_window_ignores_zeros() -> None:
    depth = np.zeros((H, W), dtype=np.uint16)
    depth[8:13, 18:23] = np.arange(25, dtype=np.uint16).reshape(5, 5) + 1000  # 1000..1024
    depth[10, 20] = 0  # a hole right at the keypoint
    depth[9, 19] = 0
    values = depth[8:13, 18:23][depth[8:13, 18:23] > 0]
    assert robust_depth(depth, SCALE, 20.0, 10.0) == pytest.approx(float(np.median(values)) * SCALE)
    assert robust_depth(depth, SCALE, 20.0, 10.0, window=1) is None  # the hole itself


def test_window_is_centred_on_the_rounded_pixel() -> None:
    depth = np.zeros((H, W), dtype=np.uint16)
    depth[10, 21] = 2000
    assert robust_depth(depth, SCALE, 20.5, 10.0, window=1) == pytest.approx(2.0)  # half-up
    assert robust_depth(depth, SCALE, 20.49, 10.0, window=1) is None
    assert robust_depth(depth, SCALE, 19.6, 9.6, window=3) == pytest.approx(2.0)
    assert robust_depth(depth, SCALE, 18.6, 9.6, window=3) is None


def test_all_zero_window_gives_none() -> None:
    depth = flat()
    depth[0:20, 0:20] = 0
    assert robust_depth(depth, SCALE, 10.0, 10.0, window=5) is None
    assert robust_depth(np.zeros((H, W), dtype=np.uint16), SCALE, 30.0, 20.0) is None


@pytest.mark.parametrize(
    ("u", "v"),
    [(-1.0, -1.0), (-0.51, 5.0), (W - 0.5, 5.0), (5.0, H), (np.nan, 3.0), (3.0, np.inf)],
)
def test_outside_image_gives_none(u: float, v: float) -> None:
    assert robust_depth(flat(), SCALE, u, v) is None


def test_window_is_clipped_at_the_border() -> None:
    depth = flat(0)
    depth[0, 0] = 700
    depth[H - 1, W - 1] = 900
    assert robust_depth(depth, SCALE, 0.0, 0.0) == pytest.approx(0.7)
    assert robust_depth(depth, SCALE, W - 1.0, H - 1.0) == pytest.approx(0.9)
    assert robust_depth(depth, SCALE, -0.4, -0.4) == pytest.approx(0.7)  # still pixel (0, 0)


@pytest.mark.parametrize(
    ("kwargs", "depth"),
    [
        ({"window": 4}, flat()),
        ({"window": 0}, flat()),
        ({"depth_scale": 0.0}, flat()),
        ({"depth_scale": float("nan")}, flat()),
        ({}, np.zeros((H, W, 1), dtype=np.uint16)),
        ({}, np.zeros((H, W), dtype=np.float32)),
    ],
)
def test_bad_arguments_raise(kwargs: dict[str, float], depth: np.ndarray) -> None:
    args: dict[str, float] = {"depth_scale": SCALE, "window": 5}
    args.update(kwargs)
    with pytest.raises(ValueError):
        robust_depth(depth, args["depth_scale"], 3.0, 3.0, window=int(args["window"]))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    window=st.sampled_from([1, 3, 5, 7]),
    holes=st.floats(0.0, 1.0),
)
def test_vectorised_matches_scalar(seed: int, window: int, holes: float) -> None:
    rng = np.random.default_rng(seed)
    depth = rng.integers(1, 5000, (H, W)).astype(np.uint16)
    depth[rng.random((H, W)) < holes] = 0
    uv = rng.uniform([-3, -3], [W + 3, H + 3], (40, 2))
    uv[::7] = np.nan
    vec = robust_depths(depth, SCALE, uv, window)
    for (u, v), z in zip(uv, vec, strict=True):
        scalar = robust_depth(depth, SCALE, float(u), float(v), window)
        if scalar is None:
            assert np.isnan(z)
        else:
            assert z == pytest.approx(scalar, abs=1e-12)


def test_pixel_index() -> None:
    assert pixel_index(2.5, 3.49, W, H) == (3, 3)
    assert pixel_index(-0.5, 0.0, W, H) == (0, 0)
    assert pixel_index(-0.51, 0.0, W, H) is None
    assert pixel_index(W - 0.51, H - 0.51, W, H) == (W - 1, H - 1)


def test_missing_keypoint_is_never_deprojected() -> None:
    # The reference read depth[-1, -1] for a (-1, -1) keypoint; make that pixel valid.
    depth = flat(1200)
    assert depth[-1, -1] != 0
    assert deproject_keypoint(INTR, depth, SCALE, -1.0, -1.0, 0.99, 0.5) is None
    assert deproject_keypoint(INTR, depth, SCALE, -0.2, 5.0, 0.99, 0.5) is None
    assert deproject_keypoint(INTR, depth, SCALE, np.nan, np.nan, 0.99, 0.5) is None
    assert deproject_keypoint(INTR, depth, SCALE, 5.0, 5.0, np.nan, 0.5) is None


def test_low_score_outside_and_no_depth_are_none() -> None:
    depth = flat(1200)
    assert deproject_keypoint(INTR, depth, SCALE, 10.0, 10.0, 0.79, 0.8) is None
    assert deproject_keypoint(INTR, depth, SCALE, W + 2.0, 10.0, 0.99, 0.8) is None
    assert deproject_keypoint(INTR, depth, SCALE, 10.0, H + 0.0, 0.99, 0.8) is None
    assert deproject_keypoint(INTR, flat(0), SCALE, 10.0, 10.0, 0.99, 0.8) is None


def test_valid_keypoint_uses_subpixel_position_and_median_depth() -> None:
    depth = flat(1200)
    depth[10, 12] = 4000  # an outlier the median rides over
    p = deproject_keypoint(INTR, depth, SCALE, 12.3, 9.8, 0.8, 0.8)  # score == threshold
    assert p is not None and p.shape == (3,)
    np.testing.assert_allclose(p, deproject(INTR, [12.3, 9.8], 1.2)[0])


def test_depth_must_match_intrinsics() -> None:
    with pytest.raises(ValueError, match="aligned"):
        deproject_keypoint(INTR, np.ones((H + 1, W), np.uint16), SCALE, 1.0, 1.0, 1.0, 0.5)
    with pytest.raises(ValueError, match="aligned"):
        deproject_keypoints(INTR, np.ones((H, W + 1), np.uint16), SCALE, [[1.0, 1.0]], [1.0], 0.5)


def test_vectorised_keypoints_match_scalar() -> None:
    rng = np.random.default_rng(3)
    depth = rng.integers(500, 3000, (H, W)).astype(np.uint16)
    depth[:, :8] = 0
    uv = np.array(
        [[-1, -1], [3.0, 4.0], [20.2, 30.7], [W + 1, 3], [np.nan, 2], [40.0, 10.0], [50.0, 40.0]]
    )
    scores = np.array([0.99, 0.99, 0.95, 0.99, 0.99, 0.1, 0.85])
    points, valid = deproject_keypoints(INTR, depth, SCALE, uv, scores, 0.8)
    assert valid.tolist() == [False, False, True, False, False, False, True]
    for (u, v), s, p, ok in zip(uv, scores, points, valid, strict=True):
        single = deproject_keypoint(INTR, depth, SCALE, float(u), float(v), float(s), 0.8)
        if ok:
            assert single is not None
            np.testing.assert_allclose(p, single, atol=1e-12)
        else:
            assert single is None and np.all(np.isnan(p))
    with pytest.raises(ValueError):
        deproject_keypoints(INTR, depth, SCALE, uv, scores[:3], 0.8)
