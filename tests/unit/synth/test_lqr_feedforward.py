"""Boeing feedforward LQR (iawtm-tdt2025-gla Sec. IV.A.2): eq. 27 Riccati, eqs. 29-30, full-order behaviour."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from gustcli.campaigns.tdt2025 import rig
from gustcli.campaigns.tdt2025.loop import discretize_controller, spectral_radius
from gustcli.synth.lqr_feedforward import VARIANTS, design_boeing, output_weighted_lqr, strain_weights
from gustcli.synth.model_reduction import band_truncate

DT = 1e-3


@pytest.fixture(scope="module")
def models():
    return rig.ase_model(), rig.actuator_model(), rig.discrete_plant(dt=DT)


def test_strain_weights_roll_off_to_zero_at_sg10():
    # eq. 27 text: high weight on SG01, rolling off towards zero at SG10
    Q = strain_weights(10, 2.0, 0.0)
    d = np.diag(Q)
    assert d[0] == 2.0 and d[-1] == 0.0 and np.all(np.diff(d) < 0)


def test_output_weighted_lqr_riccati_residual():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((6, 6)) - 4 * np.eye(6)
    B, C, D = rng.standard_normal((6, 2)), rng.standard_normal((3, 6)), rng.standard_normal((3, 2))
    Q, R = np.diag([3.0, 1.0, 0.2]), np.diag([0.5, 2.0])
    K, S, res = output_weighted_lqr(A, B, C, D, Q, R)
    Qx, N, Rt = C.T @ Q @ C, C.T @ Q @ D, R + D.T @ Q @ D
    ric = A.T @ S + S @ A - (S @ B + N) @ np.linalg.solve(Rt, B.T @ S + N.T) + Qx
    assert np.linalg.norm(ric) / np.linalg.norm(S) < 1e-10
    assert_allclose(K, np.linalg.solve(Rt, B.T @ S + N.T), rtol=1e-12)
    assert res < 1e-10


def test_band_truncation_keeps_dc_gain(models):
    ase = models[0]
    A, B, C, D = (np.asarray(M) for M in (ase.A, ase.B, ase.C, ase.D))
    Ar, Br, Cr, Dr, info = band_truncate(A, B, C, D, (0.0, 6.0))
    assert info["n_removed"] > 0
    G0 = D - C @ np.linalg.solve(A, B)
    Gr = Dr - Cr @ np.linalg.solve(Ar, Br)
    assert_allclose(Gr, G0, rtol=1e-8, atol=1e-8 * np.abs(G0).max())


def test_band_truncation_drops_the_removed_modes_and_keeps_d(models):
    # eqs. 25-26: only A, B, C are reduced.  The full response is the kept part plus the removed modes' own
    # response (the real modal form is block diagonal), so full - truncated at any s is the removed part,
    # whose DC value is what the residualisation adds to D.
    ase = models[0]
    A, B, C, D = (np.asarray(M) for M in (ase.A, ase.B, ase.C, ase.D))
    Ar, Br, Cr, Dr, info = band_truncate(A, B, C, D, (0.0, 6.0), method="truncate")
    _, _, _, Dres, _ = band_truncate(A, B, C, D, (0.0, 6.0))
    assert_allclose(Dr, D, rtol=0, atol=0)
    assert info["n_removed"] > 0 and Ar.shape[0] + info["n_removed"] == A.shape[0]
    G0 = D - C @ np.linalg.solve(A, B)
    Gr = Dr - Cr @ np.linalg.solve(Ar, Br)
    assert_allclose(G0 - Gr, Dres - D, rtol=1e-8, atol=1e-8 * np.abs(G0).max())
    with pytest.raises(ValueError):
        band_truncate(A, B, C, D, (0.0, 6.0), method="balanced")


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_feedforward_stable_and_alleviates_with_full_order_rig(models, variant):
    # controller (eqs. 29-30) is open-loop stable and reads no wing sensor, so the loop with the full-order rig is the
    # cascade rig <- controller: stable iff both are.  With the true vane signal it must reduce SG01 at 0.5-3 Hz.
    ase, act, dp = models
    d = design_boeing(ase, act, variant)
    assert d.residuals["riccati_27"] < 1e-8
    cd = discretize_controller(d.controller, DT)
    assert spectral_radius(cd.A) < 1.0 and spectral_radius(np.asarray(dp.A)) < 1.0
    if VARIANTS[variant][1] is False:
        assert np.all(cd.C[list(rig.SURFACES).index("AILB")] == 0.0)       # AILB zeroed (1B/2B)
    Phi, Gu, Gg = np.asarray(dp.A), np.asarray(dp.B)[:, :3], np.asarray(dp.B)[:, 3:6]
    C0, Dg0 = np.asarray(dp.C)[0], np.asarray(dp.D)[0, 3:6]
    for f in (0.5, 1.0, 2.0, 3.0):
        w = 2 * np.pi * f
        z, s = np.exp(1j * w * DT), 1j * w
        g = 3.0 * np.array([1.0, s, s * s])        # 3 deg vanes (eq. 1) at the model
        u = cd.C @ np.linalg.solve(z * np.eye(cd.A.shape[0]) - cd.A, cd.B_s @ g)
        y_ol = C0 @ np.linalg.solve(z * np.eye(Phi.shape[0]) - Phi, Gg @ g) + Dg0 @ g
        y_cl = C0 @ np.linalg.solve(z * np.eye(Phi.shape[0]) - Phi, Gg @ g + Gu @ u) + Dg0 @ g
        assert abs(y_cl) < 0.7 * abs(y_ol)
        assert np.abs(u).max() < 10.0                # within the +-10 deg aileron limit
