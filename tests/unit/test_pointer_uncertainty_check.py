"""lab/uncertainty_check.py's measure: errors drawn from the covariance they are scored with
fall 95 % inside its 95 % ellipse, and the bias it would need is found again."""

from __future__ import annotations

import numpy as np
import pytest

from lab.uncertainty_check import bias_for, share_inside


def test_calibrated_errors_are_95_percent_inside_and_the_bias_is_found_again() -> None:
    rng = np.random.default_rng(5)
    noise = np.array([[4e-4, 1e-4], [1e-4, 2e-4]])
    bias = 0.02
    cov = noise + bias**2 * np.eye(2)
    errors = rng.multivariate_normal(np.zeros(2), cov, 4000)
    covs = np.repeat(cov[None], len(errors), axis=0)
    bias2 = np.full(len(errors), bias**2)
    assert share_inside(errors, covs, bias2, bias) == pytest.approx(0.95, abs=0.01)
    assert share_inside(errors, covs, bias2, 0.0) < 0.9  # the noise part alone is too narrow
    assert bias_for(errors, covs, bias2, 0.95) == pytest.approx(bias, abs=0.002)
