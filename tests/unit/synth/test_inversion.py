"""Tests for gustcli.synth.inversion (saccon-roll-feedforward-sindy secs. 3, 4.2; Fig. 4)."""

import tomllib
from pathlib import Path

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from gustcli.errors import SynthesisError
from gustcli.synth import inversion as inv

PUB = tomllib.loads((Path(__file__).resolve().parents[3] / "pipelines" / "saccon.toml").read_text())["published"]
# published nominal plant at alpha = 10 deg (sec. 4.2): valve voltage -> C_l
GP = control.tf(PUB["plant_nominal"]["num"], PUB["plant_nominal"]["den"])
W = 2 * np.pi * np.logspace(-2, 2.5, 300)  # rad/s


def test_published_nominal_has_rhp_zero_at_89():
    z = inv.rhp_zeros(GP)
    assert z.size == 1
    assert_allclose(z.real, [89.0], rtol=5e-3)  # sec. 4.2: "RHP zero at 89 s^-1" (2 significant figures)
    assert_allclose(2.0 / z.real[0], 0.022, rtol=0.05)  # "analogous to a time delay of approximately 0.022 s"


def test_allpass_factorisation_continuous():
    g_mp, g_ap = inv.allpass_factor(GP)
    ap = np.array([complex(g_ap(1j * w)) for w in W])
    assert_allclose(np.abs(ap), 1.0, atol=1e-12)  # all-pass on the jw axis
    assert_allclose(complex(g_ap(0.0)), 1.0, atol=1e-12)  # unit DC gain
    prod = np.array([complex(g_mp(1j * w) * g_ap(1j * w)) for w in W])
    ref = np.array([complex(GP(1j * w)) for w in W])
    assert_allclose(prod, ref, rtol=1e-10)  # G_mp G_ap = G_p
    assert inv.rhp_zeros(g_mp).size == 0  # minimum phase
    assert_allclose(np.sort(np.roots(g_mp.num[0][0]).real), [-162.13, -88.975], rtol=1e-3)  # 89 reflected


def test_allpass_factorisation_discrete():
    dt = 0.005
    gd = control.sample_system(GP, dt, method="zoh")
    g_mp, g_ap = inv.allpass_factor(gd)
    z = np.exp(1j * W[W < np.pi / dt] * dt)
    assert_allclose(np.abs([complex(g_ap(zi)) for zi in z]), 1.0, atol=1e-12)  # unit circle
    assert_allclose([complex(g_mp(zi) * g_ap(zi)) for zi in z], [complex(gd(zi)) for zi in z], rtol=1e-9)
    assert inv.rhp_zeros(g_mp).size == 0 and inv.relative_degree(g_mp) == 0  # delay moved to the all-pass
    # the sampled RHP zero is exp(89 dt) (ZOH maps the continuous zero approximately)
    assert_allclose(np.log(inv.rhp_zeros(gd).real) / dt, 89.0, rtol=0.03)


def test_zero_on_boundary_is_rejected():
    with pytest.raises(SynthesisError):
        inv.allpass_factor(control.tf([1.0, 0.0, 4.0], [1.0, 3.0, 3.0, 1.0]))  # zeros at ±2j


def test_controller_proper_and_stable():
    g_mp, g_ap = inv.allpass_factor(GP)
    g_f = inv.butterworth_lowpass(2, 10.0)
    g_kin = inv.butterworth_lowpass(2, 10.0)
    f = [0.5, 1.0, 1.5, 2.0]  # roll frequencies, sec. 2.1
    kp, kd, res = inv.tune_pd(g_ap * g_f * g_kin, f)
    assert kd > 0.0  # lead: compensates the lag of G_ap G_f G_kin
    K = inv.feedforward_controller(g_mp, g_f, kp, kd)
    assert inv.is_proper(K) and inv.relative_degree(K) == 0
    assert np.all(np.real(K.poles()) < 0)
    # K G_p = -G_ap PD G_f exactly
    lhs = np.array([complex(K(1j * w) * GP(1j * w)) for w in W])
    rhs = np.array([-complex(g_ap(1j * w) * (kp + kd * 1j * w) * g_f(1j * w)) for w in W])
    assert_allclose(lhs, rhs, rtol=1e-8)
    # a first-order G_f cannot make the inverse times the PD proper
    with pytest.raises(SynthesisError):
        inv.feedforward_controller(g_mp, inv.butterworth_lowpass(1, 10.0), kp, kd)


def test_tune_pd_exact_cases():
    kp, kd, res = inv.tune_pd(control.tf([1.0], [1.0]), [0.5, 1.0, 2.0])
    assert_allclose([kp, kd], [1.0, 0.0], atol=1e-12)
    # chain 1/(1 + tau s) is inverted exactly by PD = 1 + tau s
    kp, kd, res = inv.tune_pd(control.tf([1.0], [0.02, 1.0]), [0.5, 1.0, 2.0])
    assert_allclose([kp, kd], [1.0, 0.02], rtol=1e-10)
    assert_allclose(np.abs(res), 0.0, atol=1e-12)


def test_d2c_zoh_round_trip():
    sys_c = control.ss(GP)
    d = control.sample_system(sys_c, 0.005, method="zoh")
    back = inv.d2c_zoh(d.A, d.B, d.C, d.D, 0.005)
    g_back = inv.ss_to_tf(back)
    assert_allclose([complex(g_back(1j * w)) for w in W], [complex(GP(1j * w)) for w in W], rtol=1e-7)


def test_kinematic_filter_derivatives_and_sos_run():
    dt = 1e-3
    t = np.arange(20000) * dt
    w = 2 * np.pi * 1.0
    phi = 0.35 * np.sin(w * t)
    svf = inv.kinematic_filter(10.0)
    kin = inv.run_kinematic_filter(svf, phi, dt)
    gk = complex(inv.butterworth_lowpass(2, 10.0)(1j * w))  # filter response at 1 Hz
    k = t > 2.0
    assert_allclose(kin["phidot"][k], np.abs(gk) * 0.35 * w * np.cos(w * t[k] + np.angle(gk)), atol=2e-3 * 0.35 * w)
    assert_allclose(kin["phiddot"][k], -np.abs(gk) * 0.35 * w * w * np.sin(w * t[k] + np.angle(gk)),
                    atol=2e-3 * 0.35 * w * w)
    sos = inv.discretise_sos(inv.butterworth_lowpass(2, 10.0), dt)
    y = inv.run_sos(sos, np.ones(3000))
    assert_allclose(y[-1], 1.0, atol=1e-9)  # unit DC gain kept by Tustin
