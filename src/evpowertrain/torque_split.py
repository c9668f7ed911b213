"""Torque split between two driven axles: the optimal traction split of eq. (16)-(20) and the
fixed braking split of eq. (21).

The split s is the front axle's share of the total wheel torque (T_front = s T_w,
T_rear = (1 - s) T_w). The paper writes it per machine with w_M = w_w / G (eq. (17)-(19)),
which contradicts eq. (4); at the wheels the two forms are the same problem, and this one needs
no gear ratio convention.
"""

from __future__ import annotations

from numba import njit

from evpowertrain.gearbox import machine_speed_rad_s, machine_torque_nm
from evpowertrain.motor_map import electric_power_w, envelope_torque_nm, machine_loss_w


@njit(cache=True)
def brake_front_share(front_rating_kw, rear_rating_kw):
    """Eq. (21): T_SB = phi_F / (phi_F + phi_R), the front share of braking torque."""
    return front_rating_kw / (front_rating_kw + rear_rating_kw)


@njit(cache=True)
def axle_traction_power_w(wheel_torque, wheel_speed, machines, ratio, efficiency, peak_torque,
                          max_speed, loss):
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
    return machines * envelope_torque_nm(envelope, speed, peak_torque, max_speed) * ratio * efficiency


@njit(cache=True)
def best_front_share(wheel_torque, wheel_speed, cap_front, cap_rear, steps,
                     n_f, g_f, e_f, tp_f, wm_f, loss_f,
                     n_r, g_r, e_r, tp_r, wm_r, loss_r):
    """Eq. (20): the front share s that minimises the machines' input power.

    Tries `steps` shares evenly over the feasible interval [max(0, 1 - cap_rear/T),
    min(1, cap_front/T)], so the result never exceeds either axle's envelope. Returns
    (share, input power W, feasible); when no share is feasible it returns the share that
    loads both axles to the same fraction of their capacity.
    """
    lo = max(0.0, 1.0 - cap_rear / wheel_torque)
    hi = min(1.0, cap_front / wheel_torque)
    if lo > hi:
        total = cap_front + cap_rear
        share = cap_front / total if total > 0.0 else 0.5
        power = axle_traction_power_w(share * wheel_torque, wheel_speed, n_f, g_f, e_f, tp_f,
                                      wm_f, loss_f)
        power += axle_traction_power_w((1.0 - share) * wheel_torque, wheel_speed, n_r, g_r, e_r,
                                       tp_r, wm_r, loss_r)
        return share, power, False
    best_share = lo
    best_power = 1e300
    count = steps if hi - lo > 1e-12 else 1
    for i in range(count):
        share = lo + (hi - lo) * i / (count - 1) if count > 1 else lo
        power = axle_traction_power_w(share * wheel_torque, wheel_speed, n_f, g_f, e_f, tp_f,
                                      wm_f, loss_f)
        power += axle_traction_power_w((1.0 - share) * wheel_torque, wheel_speed, n_r, g_r, e_r,
                                       tp_r, wm_r, loss_r)
        if power < best_power:
            best_power = power
            best_share = share
    return best_share, best_power, True
