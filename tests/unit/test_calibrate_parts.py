"""Calibration building blocks: robust averaging, the board checks, the reference CSV."""

from __future__ import annotations

import csv
import io

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from services.calibrate.averaging import MarkerEstimate, robust_mean, robust_rotation
from services.calibrate.checks import check_board, check_marker_size
from services.calibrate.reference_csv import HEADER, reference_csv
from services.calibrate.truth import rotation_angle_deg
from services.geometry import quat_from_axis_angle, quat_to_matrix

RECT = np.array([[0.0, 0.0, 1.5], [0.0, 0.6, 1.5], [0.8, 0.6, 1.5], [0.8, 0.0, 1.5]])


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 10_000), outliers=st.integers(0, 6))
def test_robust_mean_ignores_gross_outliers(seed: int, outliers: int) -> None:
    rng = np.random.default_rng(seed)
    truth = np.array([0.1, -0.2, 1.7])
    pts = truth + rng.normal(0, 0.0005, (20, 3))
    pts[:outliers] += rng.choice([-1, 1], (outliers, 3)) * rng.uniform(0.02, 0.2, (outliers, 3))
    mean, keep = robust_mean(pts)
    assert np.linalg.norm(mean - truth) < 0.0008
    assert not keep[:outliers].any()
    assert keep[outliers:].sum() >= 20 - outliers - 2


def test_robust_rotation_drops_a_flipped_pose() -> None:
    rng = np.random.default_rng(1)
    base = quat_to_matrix(quat_from_axis_angle([1, 0, 0], 2.4))
    rots = [
        base @ quat_to_matrix(quat_from_axis_angle(rng.normal(size=3), np.radians(0.2)))
        for _ in range(15)
    ]
    flipped = base @ quat_to_matrix(quat_from_axis_angle([1, 0, 0], np.radians(70)))
    mean, keep = robust_rotation([*rots, flipped, flipped])
    assert rotation_angle_deg(mean, base) < 0.2
    assert keep.tolist() == [True] * 15 + [False, False]


def test_a_square_flat_board_raises_no_warning() -> None:
    report = check_board(RECT, expected_size_m=(0.8, 0.6))
    assert report.warnings == []
    assert np.allclose(report.angles_deg, 90.0)
    assert abs(report.width_m - 0.8) < 1e-9 and abs(report.height_m - 0.6) < 1e-9


def test_skewed_lifted_and_wrong_size_boards_are_reported() -> None:
    skew = RECT.copy()
    skew[2, 0] += 0.06  # upper-right pushed out: ~5.7 degrees off square
    (warning,) = check_board(skew).warnings
    assert warning.startswith("not rectangular") and "upper-right" in warning
    lifted = RECT.copy()
    lifted[3, 2] -= 0.05  # lower-right 5 cm toward the camera: ~1.25 cm off the fitted plane
    warnings = check_board(lifted).warnings
    assert any(w.startswith("not coplanar") for w in warnings), warnings
    small = RECT * [0.9, 0.9, 1.0]
    (size,) = check_board(small, expected_size_m=(0.8, 0.6)).warnings
    assert "differs from the board's 80 x 60 cm" in size
    assert check_marker_size(0.079, 0.08, "100") is None
    assert "size setting is 10 cm" in (check_marker_size(0.08, 0.10, "100") or "")


def test_the_reference_csv_has_its_header_and_one_row_per_marker() -> None:
    estimates = [
        MarkerEstimate(100 + i, RECT[i], np.eye(3), "depth", 20, 19, 0.0003, RECT[i], 0.08)
        for i in range(4)
    ]
    rows = list(csv.reader(io.StringIO(reference_csv(estimates, "cam0"))))
    assert tuple(rows[0]) == HEADER
    assert [r[0] for r in rows[1:]] == ["100", "101", "102", "103"]
    assert rows[1][1] == "cam0_color_optical_frame"
    # The reference's reader takes columns 2-4 as x, y, z.
    assert [float(v) for v in rows[3][2:5]] == RECT[2].tolist()
    assert [float(v) for v in rows[1][5:9]] == [0.0, 0.0, 0.0, 1.0]
