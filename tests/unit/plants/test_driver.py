"""Virtual driver (eqs. 10-13) and driver-vehicle loop of crosswind-bluff-body-hinf."""

import numpy as np
import control
from numpy.testing import assert_allclose

from gustcli.plants.driver import (DriverParams, crossover, design_driver, driver_ss,
                                   driver_vehicle_closed_loop, driver_vehicle_open_loop, pade2,
                                   scale_driver)
from gustcli.plants.vehicle import VehicleParams, scale_vehicle


def test_pade2_step_response():
    # eq. 13, second-order Padé of e^{-sτ}: all-pass (|G| = 1), G(0) = 1, step starts at +1
    # (direct feedthrough (τ²/12)/(τ²/12) = 1) and settles to 1; phase matches -ωτ within 1° for ωτ < 1.5
    tau = 0.2
    P = pade2(tau)
    t = np.linspace(0, 3.0, 3001)
    _, y = control.step_response(P, T=t)
    y = np.ravel(y)
    assert_allclose(y[0], 1.0, atol=1e-9)
    assert_allclose(y[-1], 1.0, atol=1e-6)
    assert y.min() < 0  # non-minimum-phase undershoot of the approximation
    w = np.linspace(0.1, 1.5 / tau, 50)
    g = np.array([complex(P(1j * x)) for x in w])
    assert_allclose(np.abs(g), 1.0, atol=1e-12)
    assert_allclose(np.unwrap(np.angle(g)), -w * tau, atol=np.deg2rad(1.0))


def test_driver_feedback_dc_and_feedforward():
    d = DriverParams()
    kF, kM = 1e-5, 2e-5
    D = driver_ss(d, kF, kM)
    G0 = np.asarray(control.dcgain(D)).reshape(-1)
    # eq. 12 at s = 0: δ = -V_M (y_l + T_P v_l + T_P²/2 a_l) + k_δFy F_y + k_δMz M_z
    VM = np.deg2rad(d.V_M)
    assert_allclose(G0, [-VM, -VM * d.T_P, -VM * d.T_P**2 / 2, kF, kM], rtol=1e-10)


def test_feedforward_cancels_steady_disturbance():
    vp = VehicleParams()
    cl = driver_vehicle_closed_loop(vp, design_driver(vp, DriverParams()))
    assert np.max(np.linalg.eigvals(np.asarray(cl.A)).real) < 0
    # steady F_y, M_z: the lateral acceleration returns to 0 (driver + feedforward, eq. 11)
    G0 = np.asarray(control.dcgain(cl))
    assert_allclose(G0[2], [0.0, 0.0], atol=1e-12)


def test_design_driver_meets_targets_and_scaling_keeps_phase():
    vp, d = VehicleParams(), DriverParams()
    d2 = design_driver(vp, d)
    fc, ph = crossover(driver_vehicle_open_loop(vp, d2))
    assert_allclose(fc, 0.35, rtol=1e-4)  # Table 1 ω_c = 0.35·2π
    assert_allclose(ph, 35.0, atol=0.05)  # Table 1 φ_r = 35°
    vm, lam = scale_vehicle(vp, 0.4065, 15.2)
    fct, pht = crossover(driver_vehicle_open_loop(vm, scale_driver(d2, lam)))
    # t* = t v / L kept: frequencies scale by 1/λ_T, the phase reserve is unchanged
    assert_allclose(fct, 0.35 / lam["T"], rtol=1e-4)
    assert_allclose(pht, ph, atol=0.05)
