"""Reference filter (eq. 36) and set-point look-up of crosswind-bluff-body-hinf."""

import numpy as np
import control
from numpy.testing import assert_allclose

from gustcli.synth.reference import lookup, reference_filter, setpoint_table, steady_gain


def test_reference_filter_step():
    # eq. 36: r2 = k/(T1 s + 1) β, T1 = 1/ω_F, ω_F = 1.2·2π: step -> k (1 - exp(-t/T1))
    k, dt = 0.016, 1e-3
    F = reference_filter(k, 1.2, dt)
    assert F.dt == dt
    t = np.arange(2000) * dt
    _, y = control.step_response(F, T=t)
    T1 = 1.0 / (2 * np.pi * 1.2)
    # ZOH discretisation samples the continuous step response exactly (tolerance: float round-off)
    assert_allclose(np.ravel(y), k * (1 - np.exp(-t / T1)), rtol=0, atol=1e-12)
    assert_allclose(float(control.dcgain(F)), k, rtol=1e-12)


def test_steady_gain_and_lookup():
    assert_allclose(steady_gain(lambda b: 0.02 * b + 0.001 * b**2), 0.02, atol=1e-9)
    assert_allclose(lookup([0, 5, 10], [1.0, 0.5, 0.0], [-2.5, 7.5, 20.0]), [0.75, 0.25, 0.0])


def test_setpoint_table_quadratic_problem():
    # maximise -(u0-1)² - (u1-2)² subject to u0 - u1 = target(β) = β: analytic optimum
    # u0 = (3 + β)/2, u1 = (3 - β)/2
    sy = lambda b, u: np.array([u[0] + u[1], u[0] - u[1]])
    sav = lambda b, u: -((u[0] - 1) ** 2 + (u[1] - 2) ** 2)
    tab = setpoint_table([0.0, 1.0], sy, sav, lambda b: b, [0.0, 0.0], [(-10, 10)] * 2)
    assert tab["success"].all()
    assert_allclose(tab["u"], [[1.5, 1.5], [2.0, 1.0]], atol=1e-6)
    assert_allclose(tab["r1"], [3.0, 3.0], atol=1e-6)
