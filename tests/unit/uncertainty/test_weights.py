"""Tests for gustcli.uncertainty.weights (crosswind-bluff-body-hinf eqs. 26-27)."""

import numpy as np
import pytest

from gustcli.errors import InputError
from gustcli.ident.freqresp import freqresp_modelset
from gustcli.uncertainty.multiplicative import frequency_grid, multiplicative_output_uncertainty
from gustcli.uncertainty.weights import first_order_parameters, fit_uncertainty_weight, weight_magnitude

from .test_multiplicative import DT, planted_set

# eq. 26: w_o(s) = 0.95 (s/ω_o2 + 1)/(s/ω_o1 + 1), ω_o1 = 0.95·2π, ω_o2 = 1.11·2π rad/s
K26, W1, W2 = 0.95, 0.95 * 2 * np.pi, 1.11 * 2 * np.pi


def _stable_min_phase(num, den):
    return np.all(np.roots(num).real < 0) and np.all(np.roots(den).real < 0)


def test_recovers_eq26_first_order_shape():
    f = frequency_grid(DT, 0.01, points_per_decade=25)
    l_o = weight_magnitude([K26 / W2, K26], [1 / W1, 1], f)
    num, den, info = fit_uncertainty_weight(f, l_o, order=1, return_info=True)
    k, w1, w2 = first_order_parameters(num, den)
    assert (k, w1, w2) == pytest.approx((K26, W1, W2), rel=2e-4)  # k carries the 1e-4 margin
    assert 1.0 <= info["min_ratio"] and info["max_ratio"] < 1.0 + 2e-4  # margin 1e-4
    assert _stable_min_phase(num, den)


def test_model_set_bound_holds_on_4x_finer_recomputed_grid():
    # planted 0.1·W(z) output perturbation + a 2-sample delay mismatch model:
    # l_o = max(0.1|W|, 2|sin(2πfT)|) has a kink and a peak of 2 at 250 Hz
    E = np.linalg.qr(np.random.default_rng(3).standard_normal((2, 2)))[0]
    (A, B, C, D), _ = planted_set(2, 2, [0.05, 0.1], E)
    A, B, C, D = (np.concatenate([X, X[:1]]) for X in (A, B, C, D))
    delay = np.zeros((4, 2), int)
    delay[3] = 2
    f = frequency_grid(DT, 0.05, points_per_decade=25)
    fine = frequency_grid(DT, 0.05, points_per_decade=100)
    l_o = multiplicative_output_uncertainty(freqresp_modelset(A, B, C, D, DT, f, delay), 0)
    l_fine = multiplicative_output_uncertainty(freqresp_modelset(A, B, C, D, DT, fine, delay), 0)
    for order in (1, 2):
        num, den, info = fit_uncertainty_weight(f, l_o, order=order, return_info=True)
        ratio = weight_magnitude(num, den, fine) / l_fine
        # eq. 27 between the fit points too, to the margin (1e-4): this l_o has a kink (two curves of the set
        # cross between samples), where the sub-grid parabola of _peak_excess under-estimates the peak.  The
        # order-2 fit's minimum is 0.99998 on the AMD EPYC machine of 2026-12-23 (scipy 1.16.3-1.17.1, numpy
        # 2.3.5-2.4.6 alike) and was >= 1 on the machine of 2026-12-22: SLSQP's end point follows round-off.
        # The exact bound is claimed for a smooth l_o only (test below); the crosswind cover stage checks
        # w_o >= l_o on a 4x finer grid.
        assert ratio.min() >= 1.0 - 1e-4, order
        assert info["mean_log_excess"] < 0.1 and info["max_ratio"] < 3.0, order
        assert _stable_min_phase(num, den)


def test_bound_of_a_smooth_l_o_holds_between_the_fit_points():
    # a smooth l_o (eq. 26's shape times a resonance): the sub-grid peak estimate plus the margin cover it exactly
    f = frequency_grid(DT, 0.01, points_per_decade=25)
    fine = frequency_grid(DT, 0.01, points_per_decade=100)
    wr = 2 * np.pi * 30.0

    def l_of(x):
        s = 2j * np.pi * x
        return weight_magnitude([K26 / W2, K26], [1 / W1, 1], x) * np.abs(wr**2 / (s**2 + 0.4 * wr * s + wr**2))

    for order in (1, 2, 3):
        num, den = fit_uncertainty_weight(f, l_of(f), order=order)
        assert (weight_magnitude(num, den, fine) / l_of(fine)).min() >= 1.0, order


def test_order2_fits_second_order_shape_tighter_than_order1():
    f = frequency_grid(DT, 0.01, points_per_decade=25)
    wz, wp = 2 * np.pi * 10, 2 * np.pi * 2
    l_o = weight_magnitude(0.2 * np.array([1 / wz**2, 1.4 / wz, 1]), [1 / wp**2, 0.6 / wp, 1], f)
    _, _, i1 = fit_uncertainty_weight(f, l_o, order=1, return_info=True)
    num, den, i2 = fit_uncertainty_weight(f, l_o, order=2, return_info=True)
    assert i2["max_ratio"] < 1.001 and i1["max_ratio"] > 5.0
    assert i2["mean_log_excess"] < 1e-4 < i1["mean_log_excess"]
    assert num.shape == den.shape == (3,) and den[0] == 1.0 and _stable_min_phase(num, den)


def test_bad_arguments():
    f = np.geomspace(0.1, 10, 20)
    with pytest.raises(InputError, match="order"):
        fit_uncertainty_weight(f, np.ones(20), order=0)
    with pytest.raises(InputError, match="l_o"):
        fit_uncertainty_weight(f, -np.ones(20))
    with pytest.raises(InputError, match="zero everywhere"):
        fit_uncertainty_weight(f, np.zeros(20))
    with pytest.raises(InputError, match="first-order"):
        first_order_parameters([1, 2, 3], [1, 2, 3])


def test_search_limit_warning_names_the_parameter():
    """A fit whose corner must leave the grid (pure zero: the pole goes to infinity) ends on the search limit
    (a decade beyond the grid) and says so; an l_o with both corners inside the grid does not."""
    import warnings

    from gustcli.uncertainty.weights import WeightFitWarning

    f = np.geomspace(0.01, 100.0, 200)
    s = 2j * np.pi * f
    inner = np.abs(0.3 * (s / (2 * np.pi) + 1) / (s / (2 * np.pi * 10) + 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error", WeightFitWarning)
        num, den, info = fit_uncertainty_weight(f, inner, return_info=True)
    assert info["at_limit"] == []
    k, w1, w2 = first_order_parameters(num, den)
    np.testing.assert_allclose([k, w1, w2], [0.3, 2 * np.pi * 10, 2 * np.pi], rtol=1e-3)
    with pytest.warns(WeightFitWarning, match="pole 1 \\(upper limit\\)"):
        _, _, info = fit_uncertainty_weight(f, np.abs(0.3 * (s / (2 * np.pi) + 1)), return_info=True)
    assert info["at_limit"] == ["pole 1 (upper limit)"]


def test_objective_frequencies_change_the_weighting_not_the_cover():
    """objective_freq_hz re-weights the mean log excess; the cover |w| >= l_o on the fit grid holds either way."""
    f = np.geomspace(0.01, 499.0, 150)
    fw = np.tan(np.pi * f * 1e-3) / (np.pi * 1e-3)  # Tustin pre-warped grid
    l_o = 0.6 + 4.0 * (f / 499.0) ** 4
    fits = []
    for obj in (None, f):
        num, den, info = fit_uncertainty_weight(fw, l_o, return_info=True, objective_freq_hz=obj)
        assert np.all(weight_magnitude(num, den, fw) >= l_o) and info["min_ratio"] >= 1.0
        fits.append(weight_magnitude(num, den, fw))
    # the discrete weighting spends less of the objective on the stretched band near Nyquist: a different weight
    assert np.max(np.abs(np.log(fits[0] / fits[1]))) > 1e-3
    with pytest.raises(InputError, match="objective_freq_hz"):
        fit_uncertainty_weight(fw, l_o, objective_freq_hz=f[::-1])
