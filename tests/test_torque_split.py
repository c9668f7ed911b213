"""Eq. (16)-(21): traction torque split between two axles and the fixed braking split.

Synthetic normalised maps: loss grids of shape (n_speed, n_torque) over speed 0..1 and torque
-1..1 of peak (loss / (peak torque x max speed)), with 41 torque nodes 0.05 apart so that
every candidate split below lands on a node and the interpolated loss is exact.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evpowertrain.model.torque_split import (
    AxleMachines,
    SplitSearch,
    axle_capacity_nm,
    axle_traction_power_w,
    best_front_share,
    brake_front_share,
)

TAU = np.linspace(-1.0, 1.0, 41)
FLAT = np.ones(5)  # envelope: peak torque at every speed
PEAK, W_MAX = 100.0, 100.0  # N m, rad/s; loss scale PEAK x W_MAX = 10 kW


def grid(values_of_tau):
    return np.ascontiguousarray(np.tile(values_of_tau, (3, 1)))


ZERO = grid(np.zeros_like(TAU))
QUADRATIC = grid(0.01 * TAU**2)  # 0.01 tau^2 x 10 kW = 100 tau^2 W
LINEAR = grid(0.02 * np.abs(TAU))  # 200 |tau| W


def axle(loss=ZERO, machines=1, ratio=1.0, eta=1.0, peak=PEAK, max_speed=W_MAX):
    return AxleMachines(
        machines=machines,
        ratio=ratio,
        efficiency=eta,
        peak_torque_nm=peak,
        max_speed_rad_s=max_speed,
        loss=loss,
        motoring=FLAT,
        generating=-FLAT,
    )


def split(torque, speed, cap_f, cap_r, front, rear, steps=21, refine=0):
    search = SplitSearch(split_steps=steps, split_refine=refine)
    return best_front_share(torque, speed, cap_f, cap_r, search, front, rear)


def test_eq21_brake_split_follows_ratings():
    # 48 kW front, 32 kW rear (the paper's Figure 11 pair): 48 / 80 = 0.6.
    assert brake_front_share(48.0, 32.0) == pytest.approx(0.6)
    assert brake_front_share(40.0, 40.0) == pytest.approx(0.5)


def test_axle_capacity():
    # Central: 1 x 280 N m x 8 x 0.97 = 2172.8 N m at the wheels; in-wheel: 2 x 700 = 1400 N m.
    central = axle(ratio=8.0, eta=0.97, peak=280.0, max_speed=1100.0)
    in_wheel = axle(machines=2, peak=700.0, max_speed=210.0)
    assert axle_capacity_nm(10.0, central) == pytest.approx(2172.8)
    assert axle_capacity_nm(10.0, in_wheel) == pytest.approx(1400.0)
    # Above the machine's speed limit (140 x 8 = 1120 > 1100 rad/s) there is none.
    assert axle_capacity_nm(140.0, central) == 0.0


def test_eq16_to_19_axle_power_is_wheel_power_without_losses():
    # Wheel torque 1000 N m at 20 rad/s split 0.6 / 0.4 over ratios 8 and 6: each machine's
    # T_M w_M equals its wheel power (eq. 17), 12 kW + 8 kW = T_w w_w = 20 kW.
    front = axle_traction_power_w(600.0, 20.0, axle(ratio=8.0, peak=280.0, max_speed=1100.0))
    rear = axle_traction_power_w(400.0, 20.0, axle(ratio=6.0, peak=280.0, max_speed=1100.0))
    assert front == pytest.approx(12000.0)
    assert rear == pytest.approx(8000.0)


def test_axle_power_with_gearbox_and_machine_loss():
    # 1000 N m at 10 rad/s through 8:1 at 97 %: shaft 10000 / 0.97 = 10309.28 W; a constant
    # normalised loss 0.001 x 280 N m x 1100 rad/s = 308 W; total 10617.28 W.
    const = np.full((3, 41), 0.001)
    central = axle(const, ratio=8.0, eta=0.97, peak=280.0, max_speed=1100.0)
    power = axle_traction_power_w(1000.0, 10.0, central)
    assert power == pytest.approx(10617.28, rel=1e-6)


def test_identical_axles_with_quadratic_loss_split_evenly():
    # 100 N m at 50 rad/s, 100 N m capacity each: input 5000 W + 100 (s^2 + (1 - s)^2) W,
    # least at s = 0.5: 5000 + 2 x 100 x 0.25 = 5050 W.
    share, power, feasible = split(100.0, 50.0, 100.0, 100.0, axle(QUADRATIC), axle(QUADRATIC))
    assert feasible
    assert share == pytest.approx(0.5)
    assert power == pytest.approx(5050.0)


def test_lossless_axle_takes_all_it_can():
    # Front lossless with 60 N m capacity, rear 200 |tau| W: the rear should carry as little as
    # possible, 40 N m -> s = 0.6 and 5000 + 200 x 0.4 = 5080 W.
    share, power, feasible = split(100.0, 50.0, 60.0, 100.0, axle(ZERO), axle(LINEAR))
    assert feasible
    assert share == pytest.approx(0.6)
    assert power == pytest.approx(5080.0)
    # With the roles swapped and enough capacity, everything goes to the rear: s = 0.
    share, power, _ = split(100.0, 50.0, 100.0, 100.0, axle(LINEAR), axle(ZERO))
    assert share == pytest.approx(0.0)
    assert power == pytest.approx(5000.0)


def test_demand_above_both_capacities_is_infeasible():
    # 100 N m wanted, 30 + 20 N m available: infeasible, split in proportion 30 / 50 = 0.6.
    share, _, feasible = split(100.0, 50.0, 30.0, 20.0, axle(ZERO), axle(ZERO))
    assert not feasible
    assert share == pytest.approx(0.6)


@settings(max_examples=200, deadline=None)
@given(
    torque=st.floats(1.0, 3000.0),
    cap_f=st.floats(0.0, 2000.0),
    cap_r=st.floats(0.0, 2000.0),
    steps=st.integers(2, 41),
    bump=st.floats(0.0, 0.05),
)
def test_split_never_exceeds_an_axle_capacity(torque, cap_f, cap_r, steps, bump):
    loss_f = grid(0.01 * TAU**2 + bump)
    loss_r = grid(0.03 * np.abs(TAU))
    share, _, feasible = split(torque, 50.0, cap_f, cap_r, axle(loss_f), axle(loss_r), steps)
    assert 0.0 <= share <= 1.0
    if cap_f + cap_r > torque * (1 + 1e-9):
        assert feasible
    elif cap_f + cap_r < torque * (1 - 1e-9):
        assert not feasible
    if feasible:
        assert share * torque <= cap_f * (1 + 1e-9) + 1e-9
        assert (1.0 - share) * torque <= cap_r * (1 + 1e-9) + 1e-9


def test_golden_refinement_finds_the_optimum_between_coarse_shares():
    # Front 100 tau^2 W, rear 200 tau^2 W, 100 N m wanted: the continuous optimum is s = 2/3;
    # on the map's 0.05 torque grid the interpolated loss is least at the node s = 0.65, where
    # the input is 5000 + 100 x 0.65^2 + 200 x 0.35^2 = 5066.75 W. Five coarse shares alone
    # (0, 0.25, 0.5, 0.75, 1) stop at 0.75.
    rear = grid(0.02 * TAU**2)
    coarse, p_coarse, _ = split(100.0, 50.0, 100.0, 100.0, axle(QUADRATIC), axle(rear), 5, 0)
    share, power, _ = split(100.0, 50.0, 100.0, 100.0, axle(QUADRATIC), axle(rear), 5, 12)
    assert coarse == pytest.approx(0.75)
    assert share == pytest.approx(0.65, abs=0.01)
    assert power == pytest.approx(5066.75, abs=0.5)
    assert power < p_coarse
