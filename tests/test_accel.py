"""Eq. (27)-(30): T = integral from 0 to V of M / f_w(v) dv, on synthetic envelopes with
closed-form answers.

Common synthetic machine: wheel radius 0.5 m, ratio 5, gearbox 80 %, peak torque 100 N m, so
machine speed = 10 v (rad/s) and the full-torque wheel force is 100 x 5 x 0.8 / 0.5 = 800 N.
Mass 1000 kg, target 20 m/s, 400 speed steps of 0.05 m/s.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from evpowertrain import DesignBatch, engine
from evpowertrain.evaluation import engine_inputs

FLAT = np.ones(1025)
# Constant power above 50 rad/s on 4001 samples over 0-400 rad/s: min(1, 50 / w). Every
# integration speed (machine 0.5 i rad/s) is a sample, and so is the corner at 50 rad/s.
W_ENV = np.linspace(0.0, 400.0, 4001)
CONSTANT_POWER = np.minimum(1.0, 50.0 / np.maximum(W_ENV, 1e-9))


def synthetic(leaf, topo="SM-SA", envelope=FLAT, **fields):
    batch = DesignBatch.for_topology(
        topo, front_kw=80.0, rear_kw=80.0, front_ratio=5.0, rear_ratio=5.0
    )
    settings = {
        "mass_kg": np.array([1000.0]),
        "road_load_a_n": np.array([0.0]),
        "road_load_b_n_per_mps": np.array([0.0]),
        "road_load_c_n_per_mps2": np.array([0.0]),
        "wheel_radius_m": np.array([0.5]),
        "gear_ratio": np.array([[5.0, 5.0]]),
        "gear_efficiency": np.array([[0.8, 0.8]]),
        "peak_torque_nm": np.array([[100.0, 100.0]]),
        "max_speed_rad_s": np.array([[400.0, 400.0]]),
        "map_id": np.array([[0, 0]]),
        "envelope_motoring": np.ascontiguousarray(np.stack([envelope, envelope])),
        "accel_target_mps": 20.0,
        "accel_steps": 400,
    }
    settings.update(fields)
    return replace(engine_inputs(leaf, batch), **settings)


@pytest.fixture(params=["block", "reference"])
def kernel(request):
    """Both kernels of the run: each must give the closed-form answers."""
    return request.param


def run(inputs, kernel):
    time_s, status, reached = engine.accel_time(inputs, kernel)
    return float(time_s[0]), int(status[0]), float(reached[0])


def test_the_run_ends_at_the_vehicles_100_kmh(leaf, kernel):
    # Eq. (30) integrates up to the vehicle's 100 km/h = 27.778 m/s (its own target, not 20):
    # with no road load T = M V / F = 1000 x 27.778 / 800 = 34.722 s. The machine turns at
    # 10 v rad/s, so a 278 rad/s limit (27.8 m/s) gets there and 277 rad/s (27.7 m/s) does not.
    batch = DesignBatch.for_topology("SM-SA", front_kw=80.0, front_ratio=5.0)
    target = engine_inputs(leaf, batch).accel_target_mps
    time_s, status, reached = run(
        synthetic(leaf, accel_target_mps=target, max_speed_rad_s=np.array([[278.0, 278.0]])), kernel
    )
    assert status == engine.OK
    assert reached == pytest.approx(100 / 3.6, rel=1e-12)
    assert time_s == pytest.approx(1000 * 100 / 3.6 / 800, rel=1e-12)
    _, status, reached = run(
        synthetic(leaf, accel_target_mps=target, max_speed_rad_s=np.array([[277.0, 277.0]])), kernel
    )
    assert status == engine.SPEED
    assert 27.7 < reached < 100 / 3.6


def test_constant_force_gives_m_v_over_f(leaf, kernel):
    # No road load: T = M V / F = 1000 x 20 / 800 = 25 s.
    time_s, status, reached = run(synthetic(leaf), kernel)
    assert status == engine.OK
    assert time_s == pytest.approx(25.0, rel=1e-12)
    assert reached == pytest.approx(20.0)


def test_rolling_resistance_is_taken_from_the_force(leaf, kernel):
    # C_r = 0.01: 800 - 1000 x 9.81 x 0.01 = 701.9 N, T = 20000 / 701.9 = 28.49409 s.
    time_s, status, _ = run(synthetic(leaf, road_load_a_n=np.array([1000 * 9.81 * 0.01])), kernel)
    assert status == engine.OK
    assert time_s == pytest.approx(28.49409, rel=1e-6)


def test_aero_drag_against_the_closed_form(leaf, kernel):
    # F - k v^2 with k = 0.5 x 1.2 x 0.6 = 0.36: T = M / sqrt(F k) artanh(V sqrt(k / F))
    # = 1000 / sqrt(288) x artanh(20 x sqrt(0.00045)) = 26.68625 s.
    time_s, status, _ = run(
        synthetic(leaf, road_load_c_n_per_mps2=np.array([0.5 * 1.2 * 0.6])), kernel
    )
    assert status == engine.OK
    assert time_s == pytest.approx(
        1000 / math.sqrt(288) * math.atanh(20 * math.sqrt(0.00045)), rel=1e-5
    )
    assert time_s == pytest.approx(26.68625, rel=1e-5)


def test_constant_power_above_base_speed(leaf, kernel):
    # 800 N up to v_b = 5 m/s (machine 50 rad/s), then P = 800 x 5 = 4000 W: f = P / v.
    # T = M v_b / F + M (V^2 - v_b^2) / (2 P) = 6.25 + 46.875 = 53.125 s.
    time_s, status, _ = run(synthetic(leaf, envelope=CONSTANT_POWER), kernel)
    assert status == engine.OK
    assert time_s == pytest.approx(53.125, rel=1e-9)


def test_two_axles_add_their_forces(leaf, kernel):
    # Front 800 N; rear 100 x 4 x 0.9 / 0.5 = 720 N: T = 20000 / 1520 = 13.15789 s.
    inputs = synthetic(
        leaf,
        topo="DM-DA",
        gear_ratio=np.array([[5.0, 4.0]]),
        gear_efficiency=np.array([[0.8, 0.9]]),
    )
    time_s, status, _ = run(inputs, kernel)
    assert status == engine.OK
    assert time_s == pytest.approx(13.157895, rel=1e-6)


def test_speed_limit_below_target_is_unreachable(leaf, kernel):
    # Max 150 rad/s = 15 m/s at the wheels: the first grid speed past it is 15.05 m/s.
    time_s, status, reached = run(
        synthetic(leaf, max_speed_rad_s=np.array([[150.0, 150.0]])), kernel
    )
    assert status == engine.SPEED
    assert time_s == math.inf
    assert 15.0 < reached <= 15.05 + 1e-9


def test_road_load_above_the_force_is_unreachable(leaf, kernel):
    # C_r = 0.09: 1000 x 9.81 x 0.09 = 882.9 N > 800 N, so the car cannot move off.
    time_s, status, reached = run(
        synthetic(leaf, road_load_a_n=np.array([1000 * 9.81 * 0.09])), kernel
    )
    assert status == engine.TORQUE
    assert time_s == math.inf
    assert reached == 0.0
