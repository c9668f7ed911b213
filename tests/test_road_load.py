"""Eq. (1)-(3): wheel speed, wheel torque and the tractive force, with an optional grade."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from evpowertrain.model.road_load import (
    road_load_n,
    tractive_force_n,
    wheel_speed_rad_s,
    wheel_torque_nm,
)

G = 9.81
RHO = 1.2


def test_eq1_wheel_speed():
    # w_w = v / r_w: 20 m/s on a 0.25 m wheel is 80 rad/s; 100 km/h on the LEAF's 0.316 m
    # wheel: 27.7778 / 0.316 = 87.9044 rad/s.
    assert wheel_speed_rad_s(20.0, 0.25) == pytest.approx(80.0)
    assert wheel_speed_rad_s(100.0 / 3.6, 0.316) == pytest.approx(87.9044, rel=1e-5)


def test_eq2_wheel_torque():
    # T_w = F r_w: 1000 N at 0.3 m is 300 N m; a braking force gives a braking torque.
    assert wheel_torque_nm(1000.0, 0.3) == pytest.approx(300.0)
    assert wheel_torque_nm(-500.0, 0.316) == pytest.approx(-158.0)


def test_eq3_terms_on_a_flat_road():
    # M = 1500 kg, v = 20 m/s, C_r = 0.01, C_d A = 0.6 m^2:
    # rolling 1500 x 9.81 x 0.01 = 147.15 N; aero 0.5 x 1.2 x 0.6 x 20^2 = 144 N; no climb.
    rolling, aero, climb = road_load_n(1500.0, 20.0, 0.0, 0.01, 0.6, RHO, G)
    assert rolling == pytest.approx(147.15)
    assert aero == pytest.approx(144.0)
    assert climb == 0.0


def test_eq3_tractive_force_adds_inertia():
    # 1500 x 1.5 + 147.15 + 144 = 2541.15 N accelerating; 1500 x (-2) + 291.15 = -2708.85 N.
    assert tractive_force_n(1500.0, 20.0, 1.5, 0.0, 0.01, 0.6, RHO, G) == pytest.approx(2541.15)
    assert tractive_force_n(1500.0, 20.0, -2.0, 0.0, 0.01, 0.6, RHO, G) == pytest.approx(-2708.85)


def test_grade_is_rise_over_run_with_rolling_times_cos_and_climb_m_g_sin():
    # Grade 0.75 = 3/4: a 3-4-5 triangle, cos = 0.8, sin = 0.6.
    # Rolling 1500 x 9.81 x 0.01 x 0.8 = 117.72 N; climb 1500 x 9.81 x 0.6 = 8829 N.
    rolling, aero, climb = road_load_n(1500.0, 20.0, 0.75, 0.01, 0.6, RHO, G)
    assert rolling == pytest.approx(117.72)
    assert aero == pytest.approx(144.0)
    assert climb == pytest.approx(8829.0)
    # Downhill the climb term changes sign, rolling does not.
    rolling, _, climb = road_load_n(1500.0, 20.0, -0.75, 0.01, 0.6, RHO, G)
    assert rolling == pytest.approx(117.72)
    assert climb == pytest.approx(-8829.0)
    # Total: 1500 x 0.5 + 117.72 + 144 + 8829 = 9840.72 N.
    force = tractive_force_n(1500.0, 20.0, 0.5, 0.75, 0.01, 0.6, RHO, G)
    assert force == pytest.approx(9840.72)


def test_no_rolling_resistance_at_rest_but_the_slope_still_pulls():
    rolling, aero, climb = road_load_n(1500.0, 0.0, 0.75, 0.01, 0.6, RHO, G)
    assert rolling == 0.0
    assert aero == 0.0
    assert climb == pytest.approx(8829.0)
    # Starting from rest on the flat at 2 m/s^2: only inertia, 3000 N.
    assert tractive_force_n(1500.0, 0.0, 2.0, 0.0, 0.01, 0.6, RHO, G) == pytest.approx(3000.0)


@given(mass=st.floats(500.0, 3000.0), speed=st.floats(0.1, 60.0), grade=st.floats(-0.3, 0.3))
def test_rolling_and_climb_are_the_components_of_weight(mass, speed, grade):
    # (rolling / C_r)^2 + climb^2 = (M g)^2: the normal and along-slope parts of the weight.
    crr = 0.01
    rolling, _, climb = road_load_n(mass, speed, grade, crr, 0.6, RHO, G)
    assert (rolling / crr) ** 2 + climb**2 == pytest.approx((mass * G) ** 2, rel=1e-9)
    assert climb * grade >= 0.0
