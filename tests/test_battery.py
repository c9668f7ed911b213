"""Eq. (8)-(15): cell OCV to pack, the terminal-voltage root, current, SOC and capacity."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from evpowertrain.model.battery import (
    pack_capacity_kwh,
    pack_ocv_uniform_v,
    pack_ocv_v,
    pack_resistance_ohm,
    power_discriminant,
    soc_after,
    terminal_current_a,
    terminal_voltage_v,
    uniform_ocv_table,
    usable_energy_j,
)

# The packaged LEAF cell OCV table (ORNL HPPC data).
OCV_SOC = np.array([0.00, 0.06, 0.17, 0.27, 0.38, 0.48, 0.58, 0.69, 0.79, 0.90, 1.00])
OCV_V = np.array([3.000, 3.531, 3.723, 3.802, 3.869, 3.909, 3.949, 3.984, 4.048, 4.086, 4.182])


def test_eq14_pack_ocv_is_cell_ocv_times_series_cells():
    # At a table point: 4.086 V x 96 = 392.256 V.
    assert pack_ocv_v(0.90, OCV_SOC, OCV_V, 96) == pytest.approx(392.256)
    # Between points: 4.048 + (0.85 - 0.79) / 0.11 x 0.038 = 4.068727 V, x 96 = 390.5978 V.
    assert pack_ocv_v(0.85, OCV_SOC, OCV_V, 96) == pytest.approx(390.5978, rel=1e-6)


def test_leaf_96s2p_pack_resistance():
    # 96 x 1.6 mOhm in series, two strings in parallel: 96 x 0.0016 / 2 = 76.8 mOhm.
    assert pack_resistance_ohm(0.0016, 96, 2) == pytest.approx(0.0768)


def test_eq13_terminal_voltage_and_eq10_current_by_hand():
    # V_OCV = 400 V, R = 0.1 Ohm, P = 300 kW: disc = 160000 - 4 x 300000 x 0.1 = 40000,
    # V_T = (400 + 200) / 2 = 300 V, I = 300000 / 300 = 1000 A; eq. (11): 400 - 1000 x 0.1 = 300.
    assert power_discriminant(300e3, 400.0, 0.1) == pytest.approx(40000.0)
    assert terminal_voltage_v(300e3, 400.0, 0.1) == pytest.approx(300.0)
    assert terminal_current_a(300e3, 400.0, 0.1) == pytest.approx(1000.0)


def test_charging_raises_terminal_voltage_above_ocv():
    # P = -100 kW: disc = 160000 + 40000 = 200000, V_T = (400 + 447.2136) / 2 = 423.6068 V,
    # I = -100000 / 423.6068 = -236.068 A (negative: charging).
    v = terminal_voltage_v(-100e3, 400.0, 0.1)
    i = terminal_current_a(-100e3, 400.0, 0.1)
    assert v == pytest.approx(423.6068, rel=1e-6)
    assert i == pytest.approx(-236.068, rel=1e-5)
    assert v > 400.0


def test_zero_resistance_limit():
    # R = 0: V_T = V_OCV and I = P / V_OCV = 40000 / 400 = 100 A.
    assert terminal_voltage_v(40e3, 400.0, 0.0) == pytest.approx(400.0)
    assert terminal_current_a(40e3, 400.0, 0.0) == pytest.approx(100.0)


def test_discriminant_negative_when_no_real_root():
    # The most a 400 V, 0.1 Ohm pack can give is V^2 / 4R = 400 kW; 500 kW has no root.
    assert power_discriminant(400e3, 400.0, 0.1) == pytest.approx(0.0, abs=1e-6)
    assert power_discriminant(500e3, 400.0, 0.1) == pytest.approx(-40000.0)
    assert power_discriminant(500e3, 400.0, 0.1) < 0.0


@given(
    ocv=st.floats(100.0, 800.0),
    resistance=st.floats(0.0, 0.5),
    power=st.floats(-200e3, 200e3),
)
def test_eq13_root_solves_eq12_and_power_is_v_times_i(ocv, resistance, power):
    assume(power_discriminant(power, ocv, resistance) >= 0.0)
    v = terminal_voltage_v(power, ocv, resistance)
    i = terminal_current_a(power, ocv, resistance)
    # Eq. (12): V_T^2 - V_OCV V_T + P R = 0 (relative to the size of its terms).
    assert v * v - ocv * v + power * resistance == pytest.approx(0.0, abs=1e-9 * ocv * ocv)
    assert v * i == pytest.approx(power, rel=1e-9, abs=1e-6)  # eq. (10)
    assert v == pytest.approx(ocv - i * resistance, rel=1e-9)  # eq. (11)
    assert v >= ocv / 2.0  # the physical (larger) root
    assert i * power >= 0.0  # positive current discharges, negative charges


def test_eq8_eq9_soc_after_one_step():
    # 96s2p of 33.1 Ah cells: Q_bat = 2 x 33.1 x 3600 = 238320 C. 66.2 A (1 C) for 1800 s
    # takes 119160 C = half the pack: 0.9 -> 0.4. Charging at -66.2 A for 360 s adds 0.1.
    q = 2 * 33.1 * 3600.0
    assert soc_after(0.9, 66.2, 1800.0, q) == pytest.approx(0.4)
    assert soc_after(0.5, -66.2, 360.0, q) == pytest.approx(0.6)


def test_eq15_leaf_capacity():
    # 96 x 2 x 33.1 Ah x 3.7 V = 23514.24 Wh = 23.5 kWh (the LEAF's nominal 24 kWh).
    assert pack_capacity_kwh(96, 2, 33.1, 3.7) == pytest.approx(23.51424)


def test_usable_energy_with_linear_ocv():
    # OCV 3.0 V at SOC 0 to 4.2 V at SOC 1: mean 3.6 V. Q = 238320 C per string, 96 in series:
    # 238320 x 96 x 3.6 = 82363392 J. Window 0.2-0.8: integral of (3 + 1.2 s) ds = 1.8 + 0.36
    # = 2.16 V -> 238320 x 96 x 2.16 = 49418035.2 J.
    soc, ocv = np.array([0.0, 1.0]), np.array([3.0, 4.2])
    assert usable_energy_j(96, 2, 33.1, soc, ocv, 0.0, 1.0) == pytest.approx(82363392.0)
    assert usable_energy_j(96, 2, 33.1, soc, ocv, 0.2, 0.8) == pytest.approx(49418035.2)


def test_usable_energy_leaf_table():
    # Trapezoids over the OCV table (piecewise linear, so exact): mean OCV 3.87354 V;
    # 238320 C x 96 x 3.87354 V = 88621637 J = 24.617 kWh.
    assert usable_energy_j(96, 2, 33.1, OCV_SOC, OCV_V, 0.0, 1.0) == pytest.approx(
        88621637.07, rel=1e-9
    )


def test_uniform_ocv_table_is_the_tables_own_interpolation():
    # The LEAF table's SOCs are multiples of 0.01, so 101 nodes carry it exactly.
    table = uniform_ocv_table(OCV_SOC, OCV_V)
    assert table.size == 101
    for soc in np.linspace(-0.05, 1.05, 2001):
        assert pack_ocv_uniform_v(soc, table, 96) == pytest.approx(
            pack_ocv_v(soc, OCV_SOC, OCV_V, 96), rel=1e-13
        )


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.001, 0.999), min_size=1, max_size=8, unique=True))
def test_uniform_ocv_table_of_an_unaligned_table_is_close(inner):
    soc = np.array(sorted({0.0, *inner, 1.0}))
    assume(np.all(np.diff(soc) > 1e-3))
    volts = 3.0 + 1.2 * np.sqrt(soc)  # slopes up to 1.2 / (2 sqrt(0.001)) = 19 V per unit SOC
    table = uniform_ocv_table(soc, volts)
    for x in np.linspace(0.0, 1.0, 501):
        # Within (slope change) x h / 4 with h = 1e-5: below 1e-4 V here.
        assert abs(pack_ocv_uniform_v(x, table, 1) - pack_ocv_v(x, soc, volts, 1)) < 1e-4
