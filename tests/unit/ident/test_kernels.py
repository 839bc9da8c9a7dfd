"""Compiled PEM recursions (gustcli.ident.kernels) against independent references.

References: ``scipy.signal.dlsim`` of the real block-diagonal realisation (simulation), the
explicit transposed Jacobian ``_jacobian_t`` (itself checked against finite differences in
test_pem.py) for the Gram product, and the NumPy PEM for the refined model.
"""

import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose

from gustcli.ident import kernels, pem

LAM = np.array([0.9 * np.exp(0.3j), 0.7 + 0j, 0.95 * np.exp(1.1j), -0.5 + 0j])
PAIR = np.array([True, False, True, False])


def _model(ft, seed=1, T=700):
    rng = np.random.default_rng(seed)
    p, m = 2, 3
    ct = rng.normal(size=(p, LAM.size)) + 1j * rng.normal(size=(p, LAM.size))
    ct[:, ~PAIR] = ct[:, ~PAIR].real
    u, y = rng.normal(size=(T, m)), rng.normal(size=(T, p))
    mod = pem.fit_linear_part(LAM, PAIR, ct, u, y, feedthrough=ft)
    mod.xi0 = mod.xi0 + (rng.normal(size=LAM.size) + 1j * rng.normal(size=LAM.size)) * np.where(PAIR, 1, 0)
    mod.xi0[~PAIR] += rng.normal(size=int((~PAIR).sum()))
    return mod, u


@pytest.mark.parametrize("ft", [True, False, np.array([True, False, True])])
def test_simulate_equals_dlsim_of_the_real_realisation(ft):
    mod, u = _model(ft)
    A, B, C, D, x0 = pem.modal_to_ss(mod)
    _, ref, _ = scipy.signal.dlsim((A, B, C, D, 1.0), u, x0=x0)
    ref = ref + mod.off[None]
    got = kernels.simulate(mod, u).T
    assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    assert_allclose(got, pem.simulate_modal(mod, u), rtol=0, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("ft", [True, False, np.array([False, True, False])])
def test_compiled_gram_equals_explicit_jacobian(ft):
    mod, u = _model(ft, seed=2)
    Jt = pem._jacobian_t(mod, u)
    r = np.random.default_rng(3).normal(size=Jt.shape[1])
    H, g = pem._jacobian_gram(mod, u, r, compiled=True)
    assert_allclose(H, Jt @ Jt.T, rtol=1e-11, atol=1e-12 * np.abs(H).max())
    assert_allclose(g, Jt @ r, rtol=1e-11, atol=1e-12 * np.abs(g).max())


def test_compiled_pem_follows_the_numpy_pem():
    # a lightly damped 3x3 record (the crosswind situation): same iterations, same model to round-off
    from tests.unit.ident.systems import modal_truth

    A, B, C, D = modal_truth(seed=4, feedthrough=False)
    rng = np.random.default_rng(5)
    T = 4000
    u = rng.normal(size=(T, 3))
    _, y, _ = scipy.signal.dlsim((A, B, C, D, 1.0), u)
    y = y + 0.05 * rng.normal(size=y.shape) * y.std(0)
    lam, pair, ct = pem.modal_from_ac(A * 0.999, C + 0.05 * rng.normal(size=C.shape))
    mod0 = pem.fit_linear_part(lam, pair, ct, u, y, feedthrough=False)
    m1, i1 = pem.pem_refine(mod0, u, y, max_iter=15)
    m2, i2 = pem.pem_refine(mod0, u, y, max_iter=15, compiled=True)
    assert i1["n_iter"] == i2["n_iter"] and i1["nfev"] == i2["nfev"] and i1["message"] == i2["message"]
    assert i1["cost"] < 0.5 * i1["cost0"]  # the refinement did something
    assert_allclose(i2["cost"], i1["cost"], rtol=1e-10)
    for a, b in zip(pem.modal_to_ss(m1), pem.modal_to_ss(m2)):
        assert_allclose(b, a, rtol=0, atol=1e-8 * max(np.abs(a).max(), 1e-300))


@pytest.mark.parametrize("ft", [True, False])
def test_real_modes_in_real_arithmetic_give_the_complex_recursion_bit_for_bit(ft):
    # the real-mode path of _simulate against the complex path forced on every mode
    mod, u = _model(ft, seed=6, T=900)
    real = kernels._real_modes(mod)
    assert real.tolist() == (~PAIR).tolist()
    args = [np.ascontiguousarray(a) for a in (mod.lam, mod.pair)]
    rest = (np.ascontiguousarray(mod.bt, complex), np.ascontiguousarray(mod.ct, complex), np.asarray(mod.D, float),
            np.ascontiguousarray(mod.xi0, complex), np.asarray(mod.off, float), np.ascontiguousarray(u.T),
            bool(np.any(mod.feedthrough)))
    fast = kernels._simulate(*args, real, *rest)
    slow = kernels._simulate(*args, np.zeros_like(real), *rest)
    assert fast.tobytes() == slow.tobytes()
    assert fast.tobytes() == kernels.simulate(mod, u).tobytes()


def test_a_real_pole_with_a_complex_state_is_not_a_real_mode():
    mod, _ = _model(False, seed=7)
    mod.xi0[1] = mod.xi0[1] + 0.5j  # index 1: a real pole (PAIR False)
    assert not kernels._real_modes(mod)[1]
    mod, _ = _model(False, seed=7)
    mod.bt[3, 0] += 1e-3j
    assert not kernels._real_modes(mod)[3]
