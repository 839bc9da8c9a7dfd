"""Eqs. 15-17 of crosswind-bluff-body-hinf on hand-computed cases."""

import numpy as np
from numpy.testing import assert_allclose

from gustcli.evaluate.power import (drag_reduction, jet_power_ratio, net_power_savings,
                                    time_averaged_savings)


def test_eq17_hand_computed_single_slot():
    # c_D0 = 0.4, c_D = 0.34 -> Δc_D/c_D0 = 0.15; one slot with A_a/A_B = 0.01, u* = 2:
    # P_a/P_0 = 0.01 * 8 / 0.4 = 0.2 -> ΔP/P_0 = 0.15 - 0.2 = -0.05 (hand computation)
    assert_allclose(net_power_savings(0.34, 0.4, [2.0], [0.01]), -0.05, rtol=0, atol=1e-12)
    assert_allclose(drag_reduction(0.34, 0.4), 0.15, atol=1e-12)
    assert_allclose(jet_power_ratio([2.0], [0.01], 0.4), [0.2], atol=1e-12)


def test_eq17_hand_computed_three_slots():
    # slots r, l, ul: area ratios (0.002, 0.002, 0.004), u* = (1, 1.5, 0.5), c_D0 = 0.5, c_D = 0.45
    # jet: (0.002*1 + 0.002*3.375 + 0.004*0.125)/0.5 = (0.002 + 0.00675 + 0.0005)/0.5 = 0.0185
    # ΔP/P_0 = 0.1 - 0.0185 = 0.0815
    got = net_power_savings(0.45, 0.5, [1.0, 1.5, 0.5], [0.002, 0.002, 0.004])
    assert_allclose(got, 0.0815, atol=1e-12)


def test_eq17_no_actuation_is_zero_and_broadcasts():
    cD = np.array([0.43, 0.40])
    u = np.zeros((2, 3))
    out = net_power_savings(cD, np.array([0.43, 0.40]), u, [0.1, 0.1, 0.1])
    assert_allclose(out, [0.0, 0.0], atol=1e-15)


def test_time_average_uses_mean_cube_of_velocity():
    # u* alternates 0 and 2: mean(u³) = 4 (not mean(u)³ = 1); area 0.01, c_D0 = 0.4 -> 0.1
    u = np.array([[0.0], [2.0], [0.0], [2.0]])
    out = time_averaged_savings([0.3] * 4, [0.4] * 4, u, [0.01])
    assert_allclose(out["jet_power"], [0.1], atol=1e-12)
    assert_allclose(out["net_savings"], 0.25 - 0.1, atol=1e-12)
