"""The compiled play operator equals the textbook recursion y[k] = min(max(y[k-1], v[k] - h), v[k] + h) bit for bit."""

import numpy as np

from gustcli.sim.play import play


def _reference(v, h, y0):
    y, prev = [], y0
    for x in v:
        prev = min(max(prev, x - h), x + h)
        y.append(prev)
    return np.array(y)


def test_play_equals_python_recursion_bitwise():
    rng = np.random.default_rng(3)
    v = np.cumsum(rng.standard_normal(5000)) * 0.3
    v[100:200] = 1.25  # flat stretch: ties between the previous output and the band edges
    for h, y0 in ((0.0, None), (0.4, None), (0.4, 5.0), (2.0, -3.0)):
        got = play(v, h, y0)
        ref = _reference(v, h, float(v[0]) if y0 is None else y0)
        assert got.dtype == np.float64 and got.shape == v.shape
        assert np.array_equal(got.view(np.uint64), ref.view(np.uint64)), (h, y0)


def test_play_is_backlash():
    # a triangle of amplitude 1 through a play of half-width 0.25 peaks 0.25 below the input and waits 0.5 on reversal
    v = np.r_[np.linspace(0.0, 1.0, 101), np.linspace(1.0, 0.0, 101)[1:]]
    y = play(v, 0.25, 0.0)
    assert np.isclose(y.max(), 0.75)
    k = int(np.argmax(v))
    assert np.all(y[k:k + 50] == y[k])      # dead band after the reversal
    assert y[k + 60] < y[k]                  # then follows the input down
    assert play(np.zeros(0), 0.1).size == 0
