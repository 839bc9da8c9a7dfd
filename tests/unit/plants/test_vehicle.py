"""Single-track model (eqs. 4-9) of crosswind-bluff-body-hinf."""

import numpy as np
from numpy.testing import assert_allclose

from gustcli.plants.vehicle import (VehicleParams, aero_disturbance, scale_vehicle,
                                    single_track_coefficients, single_track_ss)


def test_coefficients_table1():
    c = single_track_coefficients(VehicleParams())
    # eq. 6 by hand with Table 1: a11 = -(302500+157500)/(3000*33.3)
    assert_allclose(c["a11"], -460000 / (3000 * 33.3), rtol=1e-12)
    # physical sign: a21 = (C_ar L_r - C_af L_f)/J_z = (450725 - 269325)/7300
    assert_allclose(c["a21"], 181400 / 7300, rtol=1e-12)
    assert_allclose(single_track_coefficients(VehicleParams(), paper_sign_a21=True)["a21"], 720050 / 7300, rtol=1e-12)
    assert_allclose(c["b1"], 157500 / (17.5 * 3000 * 33.3), rtol=1e-12)


def test_lateral_acceleration_and_steady_cornering():
    vp = VehicleParams()
    sys = single_track_ss(vp)
    # a_l = v (β' + r) (eq. 7): steady a_l per δ equals v r per δ
    # (ψ and y_l are pure integrators: evaluate at a small frequency instead of dcgain)
    G0 = np.real(np.asarray(sys[2:4, 0](1e-4j))).ravel()
    assert_allclose(G0[0], vp.v * G0[1], rtol=1e-5)
    # understeer gradient > 0 (C_ar L_r > C_af L_f): steady yaw rate below the neutral-steer v δ_f / L_wb
    assert 0 < G0[1] < vp.v / (vp.i_s * vp.L_wb)


def test_scaling_keeps_dimensionless_dynamics():
    vp = VehicleParams()
    vm, lam = scale_vehicle(vp, 0.4065, 15.2)
    ev_r = np.sort_complex(np.linalg.eigvals(np.asarray(single_track_ss(vp).A)))
    ev_m = np.sort_complex(np.linalg.eigvals(np.asarray(single_track_ss(vm).A)))
    # eigenvalues scale by 1/λ_T (t* kept)
    assert_allclose(ev_m * lam["T"], ev_r, rtol=1e-9, atol=1e-9)
    M = aero_disturbance(vm, 100.0, 0.0184)
    assert_allclose(M, 100.0 * 0.0184 * np.array([[1, 0], [-vm.d_CG, vm.L_wb]]))
