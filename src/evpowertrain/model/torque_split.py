"""Torque split between two driven axles: the optimal traction split of eq. (16)-(20) and the
fixed braking split of eq. (21).

The split s is the front axle's share of the total wheel torque (T_front = s T_w,
T_rear = (1 - s) T_w). The paper writes it per machine with w_M = w_w / G (eq. (17)-(19)),
which contradicts eq. (4); at the wheels the two forms are the same problem, and this one needs
no gear ratio convention.
"""

from __future__ import annotations

import math

from numba import njit

from evpowertrain.model.gearbox import machine_speed_rad_s, machine_torque_nm
from evpowertrain.model.motor_map import (
    electric_power_w,
    envelope_torque_nm,
    loss_at_grid,
    machine_loss_w,
    speed_cell,
)


@njit(cache=True)
def brake_front_share(front_rating_kw, rear_rating_kw):
    """Eq. (21): T_SB = phi_F / (phi_F + phi_R), the front share of braking torque."""
    return front_rating_kw / (front_rating_kw + rear_rating_kw)


@njit(cache=True)
def axle_traction_power_w(
    wheel_torque, wheel_speed, machines, ratio, efficiency, peak_torque, max_speed, loss
):
    """Electrical power (W) of an axle's machines giving `wheel_torque` >= 0 (N m) at
    `wheel_speed` (rad/s): each of `machines` machines takes an equal share, eq. (4)-(6)."""
    speed = machine_speed_rad_s(wheel_speed, ratio)
    torque = machine_torque_nm(wheel_torque / machines, ratio, efficiency)
    lookup_speed = min(speed, max_speed)
    return machines * electric_power_w(
        torque, speed, machine_loss_w(loss, torque, lookup_speed, peak_torque, max_speed)
    )


@njit(cache=True)
def axle_capacity_nm(wheel_speed, machines, ratio, efficiency, peak_torque, max_speed, envelope):
    """Largest wheel torque (N m) an axle's machines can give at `wheel_speed` (rad/s)."""
    speed = machine_speed_rad_s(wheel_speed, ratio)
    return (
        machines * envelope_torque_nm(envelope, speed, peak_torque, max_speed) * ratio * efficiency
    )


GOLDEN = 0.5 * (math.sqrt(5.0) - 1.0)


@njit(cache=True)
def best_front_share(
    wheel_torque,
    wheel_speed,
    cap_front,
    cap_rear,
    steps,
    refine,
    n_f,
    g_f,
    e_f,
    tp_f,
    wm_f,
    loss_f,
    n_r,
    g_r,
    e_r,
    tp_r,
    wm_r,
    loss_r,
):
    """Eq. (20): the front share s that minimises the machines' input power.

    Searches the feasible interval [max(0, 1 - cap_rear/T), min(1, cap_front/T)], so the
    result never exceeds either axle's envelope: `steps` evenly spaced shares, then `refine`
    golden-section steps within one spacing either side of the best of them (the paper does
    not say how it solves eq. (20)). Returns (share, input power W, feasible); when no share
    is feasible it returns the share that loads both axles to the same fraction of their
    capacity.
    """
    # Only torque changes with the split: find each machine's map rows once, and write each
    # axle's torque-grid coordinate as a linear function of the share (no division per try).
    w_f = wheel_speed * g_f
    w_r = wheel_speed * g_r
    i_f, fx_f = speed_cell(loss_f, min(w_f, wm_f), wm_f)
    i_r, fx_r = speed_cell(loss_r, min(w_r, wm_r), wm_r)
    half_f = 0.5 * (loss_f.shape[1] - 1)
    half_r = 0.5 * (loss_r.shape[1] - 1)
    slope_f = wheel_torque / (n_f * g_f * e_f) / tp_f * half_f  # eq. (5) per machine, driving
    slope_r = wheel_torque / (n_r * g_r * e_r) / tp_r * half_r
    wheel_power = wheel_torque * wheel_speed
    axle_f = (wheel_power / e_f, half_f, slope_f, n_f * tp_f * wm_f, loss_f, i_f, fx_f)
    axle_r = (wheel_power / e_r, half_r, slope_r, n_r * tp_r * wm_r, loss_r, i_r, fx_r)
    lo = max(0.0, 1.0 - cap_rear / wheel_torque)
    hi = min(1.0, cap_front / wheel_torque)
    if lo > hi:
        total = cap_front + cap_rear
        share = cap_front / total if total > 0.0 else 0.5
        power = _split_power(share, axle_f, axle_r)
        return share, power, False
    best_share = lo
    best_power = 1e300
    count = steps if hi - lo > 1e-12 else 1
    for k in range(count):
        share = lo + (hi - lo) * k / (count - 1) if count > 1 else lo
        power = _split_power(share, axle_f, axle_r)
        if power < best_power:
            best_power = power
            best_share = share
    if count < 2 or refine < 1:
        return best_share, best_power, True
    spacing = (hi - lo) / (count - 1)
    a = max(lo, best_share - spacing)
    c = min(hi, best_share + spacing)
    x1 = c - GOLDEN * (c - a)
    x2 = a + GOLDEN * (c - a)
    p1 = _split_power(x1, axle_f, axle_r)
    p2 = _split_power(x2, axle_f, axle_r)
    for _ in range(refine - 1):
        if p1 < p2:
            c, x2, p2 = x2, x1, p1
            x1 = c - GOLDEN * (c - a)
            p1 = _split_power(x1, axle_f, axle_r)
        else:
            a, x1, p1 = x1, x2, p2
            x2 = a + GOLDEN * (c - a)
            p2 = _split_power(x2, axle_f, axle_r)
    if p1 < best_power:
        best_power, best_share = p1, x1
    if p2 < best_power:
        best_power, best_share = p2, x2
    return best_share, best_power, True


@njit(cache=True)
def _split_power(share, axle_f, axle_r):
    """Input power (W) of both axles' machines at front share `share`: shaft power (wheel power
    over gearbox efficiency) plus the machines' loss, the same sum as `axle_traction_power_w`
    over the two axles, from the per-step coefficients that `best_front_share` prepares."""
    return _axle_power(share, axle_f) + _axle_power(1.0 - share, axle_r)


@njit(cache=True)
def _axle_power(share, axle):
    shaft_per_share, half, slope, loss_scale, loss, i, fx = axle
    return shaft_per_share * share + loss_at_grid(loss, i, fx, half + slope * share) * loss_scale
