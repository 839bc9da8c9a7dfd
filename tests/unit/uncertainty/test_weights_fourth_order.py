"""A fourth-order weight: the second complex pole and zero pairs of fit_uncertainty_weight (eq. 27 bound)."""

import numpy as np
import pytest
from scipy.signal import freqs

from gustcli.uncertainty.weights import fit_uncertainty_weight


def _pair(wn, zeta):
    """s²/ω² + 2ζ s/ω + 1: unit-DC-gain second-order section (roots −ζω ± jω√(1−ζ²))."""
    return [1.0 / wn**2, 2.0 * zeta / wn, 1.0]


def test_order4_recovers_two_complex_pole_pairs_and_two_zero_pairs():
    """l_o is itself a stable, minimum-phase 4th-order weight with two distinct complex pole pairs
    (1 Hz, ζ 0.3; 20 Hz, ζ 0.5) and zero pairs (3 Hz, ζ 0.6; 8 Hz, ζ 0.2), its magnitude taken from scipy's
    ``freqs``.  The tightest order-4 cover is l_o itself times the 1e-4 margin, so the fit must give back the
    planted roots (hand formula −ζω ± jω√(1−ζ²)) and a ratio |w|/l_o of 1 + 1e-4 on the grid.  Order 4 is the
    only one with two second-order sections per polynomial (the second pair's parameters)."""
    f = np.geomspace(0.1, 100.0, 31)
    w = 2 * np.pi * f
    poles = [(2 * np.pi * 1.0, 0.3), (2 * np.pi * 20.0, 0.5)]
    zeros = [(2 * np.pi * 3.0, 0.6), (2 * np.pi * 8.0, 0.2)]
    num = 0.2 * np.polymul(_pair(*zeros[0]), _pair(*zeros[1]))
    den = np.polymul(_pair(*poles[0]), _pair(*poles[1]))
    l_o = np.abs(freqs(num, den, worN=w)[1])

    n4, d4, info = fit_uncertainty_weight(f, l_o, order=4, return_info=True)

    ratio = np.abs(freqs(n4, d4, worN=w)[1]) / l_o
    np.testing.assert_allclose(ratio, 1.0 + 1e-4, rtol=1e-5)  # eq. 27 holds, tightly, everywhere on the grid
    assert info["at_limit"] == []

    def hand_roots(pairs):
        r = [complex(-z * wn, s * wn * np.sqrt(1 - z * z)) for wn, z in pairs for s in (1, -1)]
        return np.sort_complex(np.array(r))

    np.testing.assert_allclose(np.sort_complex(np.roots(d4)), hand_roots(poles), rtol=1e-4)
    np.testing.assert_allclose(np.sort_complex(np.roots(n4)), hand_roots(zeros), rtol=1e-4)
    assert d4[0] == 1.0 and n4.shape == d4.shape == (5,)
    assert np.polyval(n4, 0.0) / np.polyval(d4, 0.0) == pytest.approx(0.2 * (1 + 1e-4), rel=1e-6)
