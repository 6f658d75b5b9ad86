"""Error summaries of the evaluation protocols: known values, empty and degenerate samples."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.evaluate.stats import ErrorStats, distances, ratio, summarize


def test_summary_of_known_errors() -> None:
    st = summarize([0.01, 0.02, 0.03, 0.04])
    assert st.samples == 4
    assert st.mean_m == pytest.approx(0.025)
    assert st.median_m == pytest.approx(0.025)
    # sample standard deviation: sqrt(sum((x - 0.025)^2) / 3)
    assert st.std_m == pytest.approx(math.sqrt((2 * 0.015**2 + 2 * 0.005**2) / 3))
    # linear interpolation between order statistics: 0.03 + 0.85 * 0.01
    assert st.p95_m == pytest.approx(0.0385)


def test_median_and_p95_resist_and_show_an_outlier() -> None:
    errors = [0.03] * 99 + [1.0]
    st = summarize(errors)
    assert st.median_m == pytest.approx(0.03)
    assert st.p95_m == pytest.approx(0.03)
    assert st.mean_m == pytest.approx(0.03 + 0.97 / 100)
    assert st.std_m is not None and st.std_m > 0.09


def test_empty_sample_has_no_statistics_not_zeros() -> None:
    st = summarize([])
    assert st == ErrorStats(0, None, None, None, None)
    assert st.as_json() == {
        "mean_error_m": None,
        "median_error_m": None,
        "std_error_m": None,
        "p95_error_m": None,
    }


def test_one_sample_has_no_standard_deviation() -> None:
    st = summarize([0.05])
    assert (st.samples, st.mean_m, st.median_m, st.p95_m) == (1, 0.05, 0.05, 0.05)
    assert st.std_m is None


@pytest.mark.parametrize("bad", [[0.01, float("nan")], [0.01, -0.002], [float("inf")]])
def test_impossible_errors_are_rejected(bad: list[float]) -> None:
    with pytest.raises(ValueError):
        summarize(bad)


def test_json_keys_carry_the_frame_prefix() -> None:
    keys = set(summarize([0.01, 0.02]).as_json("workplane_"))
    assert keys == {
        "workplane_mean_error_m",
        "workplane_median_error_m",
        "workplane_std_error_m",
        "workplane_p95_error_m",
    }


def test_distances_row_by_row() -> None:
    p = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    t = np.array([[0.03, 0.04, 0.0], [1.0, 1.0, 1.0]])
    assert distances(p, t) == pytest.approx([0.05, 0.0])
    with pytest.raises(ValueError):
        distances(p, t[:1])


def test_ratio_is_undefined_without_a_positive_denominator() -> None:
    assert ratio(0.02, 0.04) == pytest.approx(0.5)
    assert ratio(None, 0.04) is None
    assert ratio(0.02, None) is None
    assert ratio(0.02, 0.0) is None
