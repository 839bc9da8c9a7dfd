"""Tests for gustcli.evaluate.metrics (generic r.m.s. / reduction metrics)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from gustcli.evaluate.metrics import peak, reduction_factor, rms, rms_reduction_pct


def test_rms_of_sine_is_amplitude_over_sqrt2():
    t = np.arange(10000) / 1000.0
    x = 0.01 * np.sin(2 * np.pi * 1.0 * t)  # whole periods
    assert_allclose(rms(x), 0.01 / np.sqrt(2), rtol=1e-12)  # analytic A/sqrt(2)


def test_rms_remove_mean_and_axis():
    t = np.arange(2000) / 1000.0
    x = 3.0 + np.sin(2 * np.pi * t)
    assert_allclose(rms(x, remove_mean=True), 1 / np.sqrt(2), rtol=1e-12)
    assert_allclose(rms(x), np.sqrt(9.0 + 0.5), rtol=1e-12)
    X = np.column_stack([x, 2 * x])
    assert_allclose(rms(X, remove_mean=True), [1 / np.sqrt(2), np.sqrt(2)], rtol=1e-12)


def test_reduction_measures():
    # saccon sec. 5.1, alpha = 10 deg: 0.0066 -> 0.0016 is "more than a 4 times reduction"
    assert reduction_factor(0.0066, 0.0016) > 4.0
    assert_allclose(rms_reduction_pct(0.0066, 0.0016), 100 * (1 - 0.0016 / 0.0066), rtol=1e-12)
    assert rms_reduction_pct(1.0, 2.0) < 0.0  # worse with control
    assert_allclose(reduction_factor([2.0, 3.0], [1.0, 1.5]), [2.0, 2.0])


def test_peak_and_empty():
    assert peak(np.array([0.1, -0.3, 0.2])) == pytest.approx(0.3)
    assert peak(np.array([1.0, 1.2, 0.8]), remove_mean=True) == pytest.approx(0.2)
    with pytest.raises(ValueError):
        rms(np.array([]))
    with pytest.raises(ValueError):
        peak(np.array([]))
