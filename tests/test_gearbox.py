"""Eq. (4)-(5): the fixed-ratio gearbox, with the loss applied in the direction power flows."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from evpowertrain.model.gearbox import (
    machine_speed_rad_s,
    machine_torque_nm,
    wheel_torque_from_machine_nm,
)


def test_eq4_machine_speed():
    # w_M = w_w x G: 100 rad/s x 7.9377 = 793.77 rad/s.
    assert machine_speed_rad_s(100.0, 7.9377) == pytest.approx(793.77)
    assert machine_speed_rad_s(0.0, 8.0) == 0.0


def test_eq5_driving_divides_by_ratio_and_efficiency():
    # T_M = T_w / (G eta_G) = 1000 / (8 x 0.96) = 130.2083 N m.
    assert machine_torque_nm(1000.0, 8.0, 0.96) == pytest.approx(130.208333)


def test_regenerating_applies_efficiency_the_other_way():
    # Braking, power flows wheel -> machine: T_M = T_w eta_G / G = -1000 x 0.96 / 8 = -120 N m.
    # Eq. (5) as printed would give -130.2 N m: more braking torque than the wheels supply.
    assert machine_torque_nm(-1000.0, 8.0, 0.96) == pytest.approx(-120.0)


def test_gearbox_loses_power_in_both_directions():
    # Wheel at 100 rad/s, machine at 800 rad/s. Driving: wheel 100 kW, machine
    # 130.2083 x 800 = 104.17 kW. Braking: wheel -100 kW, machine -120 x 800 = -96 kW.
    drive = machine_torque_nm(1000.0, 8.0, 0.96) * 800.0
    brake = machine_torque_nm(-1000.0, 8.0, 0.96) * 800.0
    assert drive == pytest.approx(104166.667)
    assert brake == pytest.approx(-96000.0)


def test_inverse_both_directions():
    # 130.2083 N m at the machine gives 130.2083 x 8 x 0.96 = 1000 N m at the wheels;
    # -120 N m regenerating takes -120 x 8 / 0.96 = -1000 N m from the wheels.
    assert wheel_torque_from_machine_nm(130.2083333, 8.0, 0.96) == pytest.approx(1000.0)
    assert wheel_torque_from_machine_nm(-120.0, 8.0, 0.96) == pytest.approx(-1000.0)
    assert wheel_torque_from_machine_nm(0.0, 8.0, 0.96) == 0.0


@given(
    wheel=st.floats(-5000.0, 5000.0, allow_subnormal=False),  # a subnormal can round to -0
    ratio=st.floats(1.0, 12.0),
    eta=st.floats(0.8, 1.0),
)
def test_inverse_undoes_eq5(wheel, ratio, eta):
    machine = machine_torque_nm(wheel, ratio, eta)
    assert (machine >= 0.0) == (wheel >= 0.0)
    assert wheel_torque_from_machine_nm(machine, ratio, eta) == pytest.approx(wheel, abs=1e-9)
