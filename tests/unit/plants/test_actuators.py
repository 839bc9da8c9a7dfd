"""Coanda actuators (eqs. 18-19) of crosswind-bluff-body-hinf."""

import numpy as np
import control
from numpy.testing import assert_allclose

from gustcli.plants.actuators import actuator_bank, bandwidth_hz


def test_bank_bandwidth_delay_and_order():
    b = actuator_bank()
    for m, bw in zip(b.models, (19.5, 20.0, 20.5)):
        assert m.nstates == 3  # x_a,i ∈ R^3 (eq. 18)
        assert_allclose(float(control.dcgain(m)), 1.0, rtol=1e-10)
        assert_allclose(bandwidth_hz(m), bw, rtol=1e-6)  # ≈ 20 Hz (sec. 4.1)
    S = b.ss()
    assert S.nstates == 9 + 3 * 7 and S.dt == 1e-3  # n0 = 7 samples at Ts = 1 ms
    u = np.zeros((60, 3))
    u[10:] = 1.0
    _, y = control.forced_response(S, U=u.T)
    assert np.all(y[:, :18] == 0) and np.all(y[:, 18] > 0)  # 10 + 7 delay + 1 (ZOH)
    assert_allclose(b.simulate(u), y.T, atol=1e-12)  # lfilter path equals the state space
