"""Reference systems shared by the identification tests.

ZOH discretisation (dt = 1 ms by default) of a 3x3 modal system with lightly damped
modes (6 and 23 Hz, zeta = 0.02 by default), random (seeded) modal gains and, optionally,
a full feedthrough.  Exact by construction (matrix exponential of the augmented system).
"""

import numpy as np
import scipy.linalg

__all__ = ["modal_truth"]


def modal_truth(seed=1, freqs=(6.0, 23.0), zeta=0.02, dt=1e-3, feedthrough=True):
    """``(A, B, C, D)`` of the discrete reference system, shapes (n, n), (n, 3), (3, n), (3, 3)."""
    rng = np.random.default_rng(seed)
    n, m, p = 2 * len(freqs), 3, 3
    Ac, Bc, Cc = np.zeros((n, n)), np.zeros((n, m)), np.zeros((p, n))
    for i, f in enumerate(freqs):
        w = 2 * np.pi * f
        Ac[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[0, 1], [-w * w, -2 * zeta * w]]
        Bc[2 * i + 1] = rng.normal(size=m) * w * w
        Cc[:, 2 * i] = rng.normal(size=p)
    D = 0.3 * rng.normal(size=(p, m))
    if not feedthrough:
        D = np.zeros((p, m))
    M = scipy.linalg.expm(np.block([[Ac, Bc], [np.zeros((m, n + m))]]) * dt)
    return M[:n, :n], M[:n, n:], Cc, D
