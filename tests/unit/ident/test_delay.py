"""Tests for gustcli.ident.delay (per-input delay estimation, MATLAB delayest-like).

Reference systems are generated here: ZOH discretisations (dt = 1 ms) of a
3x3 modal system with two lightly damped modes (6 and 23 Hz, zeta = 0.02)
plus a full feedthrough; inputs are delayed by known integer delays.

Convention: ``estimate_delays`` returns ``nk``, the number of leading zero
impulse-response samples (MATLAB ``delayest``).  With the feedthrough systems
used here (``y = C x + D u[k-d]``) ``nk = d``; for a strictly proper system
(``D = 0``) ``nk >= d + 1`` -- ``identify_run`` (``strictly_proper=True``)
converts to ``d = nk - 1``, see ``test_api.py``.
"""

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from numpy.testing import assert_array_equal

from tests.unit.ident.systems import modal_truth
from gustcli.errors import IdentificationError, InputError
from gustcli.ident.delay import estimate_delays, shift_inputs


_truth = modal_truth


def _data(u, delay, noise, seed, **kw):
    A, B, C, D = _truth(**kw)
    _, yc, _ = scipy.signal.dlsim((A, B, C, D, 1.0), shift_inputs(u, delay))
    rng = np.random.default_rng(seed)
    return yc + noise * yc.std(axis=0) * rng.normal(size=yc.shape)


def _prbs(T, m, seed, hold=3):
    rng = np.random.default_rng(seed)
    return np.repeat(rng.choice([-1.0, 1.0], size=(-(-T // hold), m)), hold, axis=0)[:T]


def test_shift_inputs():
    u = np.arange(10.0).reshape(5, 2)
    ud = shift_inputs(u, [0, 2])
    assert_array_equal(ud[:, 0], u[:, 0])
    assert_array_equal(ud[:, 1], [0, 0, 1, 3, 5])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_prbs_7_samples_noise(seed):
    # MIMO PRBS, 7-sample delay on every input, 5 % output noise: exact
    u = _prbs(6000, 3, seed)
    y = _data(u, [7, 7, 7], 0.05, seed + 10)
    assert_array_equal(estimate_delays(u, y, max_delay=30), [7, 7, 7])


def test_distinct_delays():
    u = _prbs(6000, 3, 5)
    y = _data(u, [3, 7, 12], 0.05, 6)
    assert_array_equal(estimate_delays(u, y, max_delay=30), [3, 7, 12])


def test_coloured_inputs():
    # strongly coloured inputs (first-order low-pass, pole 0.95, on white noise) where a
    # cross-correlation peak is smeared over many lags; the joint ARX regression is exact
    rng = np.random.default_rng(3)
    u = scipy.signal.lfilter([1.0], [1.0, -0.95], rng.normal(size=(8000, 3)), axis=0)
    y = _data(u, [5, 7, 9], 0.05, 4)
    assert_array_equal(estimate_delays(u, y, max_delay=30), [5, 7, 9])
    # the naive cross-correlation argmax is indeed off for this data (fragile)
    xc = [np.argmax(np.abs([np.dot(u[: len(u) - k, 0], y[k:, 0]) for k in range(31)]))]
    assert xc[0] != 5


def test_no_feedthrough_gives_apparent_delay():
    # nk convention on a strictly proper system: D = 0 and relative degree 2 (ZOH of a position output): the Markov parameters
    # ramp up from lag d + 1, so the *apparent* delay is a few samples later, never earlier
    u = _prbs(6000, 3, 7)
    y = _data(u, [7, 7, 7], 0.02, 8, feedthrough=False)
    d = estimate_delays(u, y, max_delay=30)
    assert np.all(d >= 8) and np.all(d <= 11), d


def test_bad_inputs():
    u = _prbs(3000, 3, 0)
    y = _data(u, [7, 7, 7], 0.05, 1)
    with pytest.raises(InputError, match="max_delay"):
        estimate_delays(u, y, max_delay=-1)
    with pytest.raises(InputError, match="same T"):
        estimate_delays(u, y[:-1], max_delay=10)
    with pytest.raises(InputError, match="too few samples"):
        estimate_delays(u[:200], y[:200], max_delay=30)
    with pytest.raises(IdentificationError, match="no significant response from input 0"):
        estimate_delays(u, y + 0.0 * u, max_delay=3)  # true delay 7 > max_delay
