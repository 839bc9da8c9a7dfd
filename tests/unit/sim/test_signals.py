"""lfsr_sequence: the rotation of the cached cycle against stepping the register from the given state."""

import numpy as np
import pytest

from gustcli.sim.signals import _TAPS, lfsr_sequence


def _stepped(nbits, state):
    # the Fibonacci register stepped from ``state`` (the definition)
    period = 2**nbits - 1
    reg = int(state) % period or 1
    out = np.empty(period, dtype=np.int8)
    for k in range(period):
        out[k] = reg & 1
        fb = 0
        for t in _TAPS[nbits]:
            fb ^= (reg >> (nbits - t)) & 1
        reg = (reg >> 1) | (fb << (nbits - 1))
    return out


@pytest.mark.parametrize("nbits", [5, 6, 7, 8])
def test_every_state_gives_the_stepped_register(nbits):
    for state in range(0, 2**nbits + 2):  # incl. 0 and values >= period (taken modulo, 0 -> 1)
        got = lfsr_sequence(nbits, state)
        assert got.dtype == np.int8 and got.flags.writeable
        assert np.array_equal(got, _stepped(nbits, state))


def test_long_registers_and_independent_results():
    rng = np.random.default_rng(0)
    for state in rng.integers(1, 2**12, 10):
        assert np.array_equal(lfsr_sequence(12, int(state)), _stepped(12, int(state)))
    a = lfsr_sequence(12, 5)
    a[:] = 0  # the caller's copy: the cached cycle is untouched
    assert np.array_equal(lfsr_sequence(12, 5), _stepped(12, 5))
    assert lfsr_sequence(12, 1).sum() == 2**11  # maximum length: 2^(n-1) ones per period
