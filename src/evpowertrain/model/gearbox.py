"""Fixed-ratio gearbox with differential, eq. (4)-(5)."""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def machine_speed_rad_s(wheel_speed_rad_s, gear_ratio):
    """Eq. (4): w_M = w_w x gear ratio (rad/s)."""
    return wheel_speed_rad_s * gear_ratio


@njit(cache=True)
def machine_torque_nm(wheel_torque_nm, gear_ratio, efficiency):
    """Eq. (5): T_M = T_w / (gear ratio x eta_G) when driving (T_w >= 0).

    When regenerating (T_w < 0) power flows from the wheels to the machine, so the loss is
    applied the other way: T_M = T_w eta_G / gear ratio. (Eq. (5) as printed would give the
    machine more braking torque than the wheels supply.)
    """
    if wheel_torque_nm >= 0.0:
        return wheel_torque_nm / (gear_ratio * efficiency)
    return wheel_torque_nm * efficiency / gear_ratio


@njit(cache=True)
def wheel_torque_from_machine_nm(machine_torque_nm, gear_ratio, efficiency):
    """Inverse of eq. (5): wheel torque (N m) that a machine torque gives, either direction."""
    if machine_torque_nm >= 0.0:
        return machine_torque_nm * gear_ratio * efficiency
    return machine_torque_nm * gear_ratio / efficiency
