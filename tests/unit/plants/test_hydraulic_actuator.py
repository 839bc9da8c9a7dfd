"""Eq. 2 actuator model: step responses against Table 3 and exact delayed discretisation."""

import numpy as np
import pytest
import control
from numpy.testing import assert_allclose

from gustcli.plants.hydraulic_actuator import (
    actuator_step, c2d_input_delay, hydraulic_actuator, simulate_actuator, step_metrics)

# Paper Table 3: surface, K, zeta, wn [rad/s], tau [s]
TABLE3 = [("AILA", 0.9792, 0.5482, 156.0, 0.0027),
          ("AILB", 1.0760, 0.5857, 59.055, 0.0048),
          ("AILC", 1.0280, 0.3508, 195.75, 0.0040)]
DT = 1e-3


@pytest.mark.parametrize("name,K,zeta,wn,tau", TABLE3)
def test_step_response_matches_table3(name, K, zeta, wn, tau):
    t = np.arange(0.0, 0.6, DT)
    pos, rate, acc = simulate_actuator(np.ones_like(t), DT, K, zeta, wn, tau)
    # exact sampled solution of eq. 2 (fractional delay handled exactly): machine precision
    assert_allclose(pos, actuator_step(t, K, zeta, wn, tau), atol=1e-10)
    m = step_metrics(t, pos)
    wd = wn * np.sqrt(1 - zeta**2)
    assert_allclose(m["gain"], K, rtol=1e-6)                                          # Table 3 K
    assert_allclose(m["overshoot"], np.exp(-np.pi * zeta / np.sqrt(1 - zeta**2)), atol=2e-3)  # Table 3 zeta
    assert abs(m["peak_time_s"] - (tau + np.pi / wd)) <= DT                           # Table 3 wn, tau
    assert np.all(pos[t <= tau] == 0.0) and np.all(pos[t >= tau + DT] > 0.0)   # Table 3 tau
    # rate/acceleration outputs consistent with the position (central differences)
    assert_allclose(np.gradient(pos, DT)[20:-1], rate[20:-1], atol=0.02 * np.abs(rate).max())


def test_c2d_input_delay_splits_the_zoh_integral():
    A = np.array([[0.0, 1.0], [-156.0**2, -2 * 0.5482 * 156.0]])
    B = np.array([[0.0], [156.0**2]])
    Phi, G0, G1, d, frac = c2d_input_delay(A, B, DT, 0.0027)
    assert d[0] == 2 and abs(frac[0] - 0.7) < 1e-9
    ref = control.sample_system(control.ss(A, B, np.eye(2), 0), DT, method="zoh")
    assert_allclose(Phi, ref.A, rtol=1e-12)
    assert_allclose(G0 + G1, ref.B, rtol=1e-10, atol=1e-12)


def test_continuous_model_frequency_response():
    K, zeta, wn, tau = TABLE3[2][1:]
    sys = hydraulic_actuator(K, zeta, wn, tau, pade_order=3, name="AILC")
    assert sys.input_labels == ["AILC_cmd"] and sys.output_labels == ["AILC", "AILC_rate", "AILC_acc"]
    assert sys.state_labels[:2] == ["AILC_pos", "AILC_vel"]
    w = 2 * np.pi * np.array([1.0, 10.0, 30.0])
    H = np.array([sys(1j * x)[0, 0] for x in w])
    exact = K * wn**2 / ((1j * w) ** 2 + 2 * zeta * wn * 1j * w + wn**2) * np.exp(-1j * w * tau)
    assert_allclose(H, exact, rtol=1e-4)      # 3rd-order Padé, omega tau <= 0.75
    # rate and acceleration outputs are s and s^2 times the position
    H3 = np.asarray(sys(1j * w[1]))[:, 0]
    assert_allclose(H3[1:], H3[0] * np.array([1j * w[1], (1j * w[1]) ** 2]), rtol=1e-9)
