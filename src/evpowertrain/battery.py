"""Battery pack of cells in series and parallel: eq. (8)-(15)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def pack_ocv_v(soc, ocv_soc, ocv_cell_v, cells_series):
    """Eq. (14): V_OCV,bat = V_OCV,cell(SOC) x N_series (V); cell OCV interpolated linearly in
    SOC (`ocv_soc` increasing), held at the end values outside it, as np.interp does.

    Written out because numba's np.interp costs ~200 ns a call, more than the rest of a step.
    """
    last = ocv_soc.size - 1
    if soc <= ocv_soc[0]:
        return ocv_cell_v[0] * cells_series
    if soc >= ocv_soc[last]:
        return ocv_cell_v[last] * cells_series
    j = 1
    while ocv_soc[j] < soc:
        j += 1
    slope = (ocv_cell_v[j] - ocv_cell_v[j - 1]) / (ocv_soc[j] - ocv_soc[j - 1])
    return (ocv_cell_v[j - 1] + (soc - ocv_soc[j - 1]) * slope) * cells_series


@njit(cache=True)
def pack_resistance_ohm(cell_resistance_ohm, cells_series, cells_parallel):
    """Internal resistance of the pack (Ohm): N_series R_cell / N_parallel."""
    return cell_resistance_ohm * cells_series / cells_parallel


@njit(cache=True)
def power_discriminant(power_w, ocv_v, resistance_ohm):
    """V_OCV^2 - 4 P R from eq. (12)-(13); negative means the pack cannot deliver `power_w`."""
    return ocv_v * ocv_v - 4.0 * power_w * resistance_ohm


@njit(cache=True)
def terminal_voltage_v(power_w, ocv_v, resistance_ohm):
    """Eq. (13): V_T = (V_OCV + sqrt(V_OCV^2 - 4 P R)) / 2 (V); needs a discriminant >= 0."""
    return 0.5 * (ocv_v + math.sqrt(power_discriminant(power_w, ocv_v, resistance_ohm)))


@njit(cache=True)
def terminal_current_a(power_w, ocv_v, resistance_ohm):
    """Eq. (10)-(11): I = P / V_T (A), positive when discharging.

    Written as 2P / (V_OCV + sqrt(V_OCV^2 - 4 P R)), which equals P / V_T and stays exact at
    R = 0. Needs a discriminant >= 0.
    """
    root = math.sqrt(power_discriminant(power_w, ocv_v, resistance_ohm))
    return 2.0 * power_w / (ocv_v + root)


@njit(cache=True)
def soc_after(soc, current_a, dt_s, capacity_c):
    """Eq. (8)-(9): SOC = Q/Q_bat with Q(t) = Q_init - integral of I dt (one explicit step)."""
    return soc - current_a * (dt_s / capacity_c)


def pack_capacity_kwh(cells_series, cells_parallel, cell_capacity_ah, cell_voltage_v):
    """Eq. (15): capacity (kWh) = N_series N_parallel x cell capacity (kWh)."""
    return cells_series * cells_parallel * cell_capacity_ah * cell_voltage_v / 1000.0


def usable_energy_j(
    cells_series,
    cells_parallel,
    cell_capacity_ah,
    ocv_soc,
    ocv_cell_v,
    soc_min,
    soc_max,
    points=2001,
):
    """Energy at open-circuit voltage between two states of charge (J): Q x integral of OCV dSOC."""
    soc = np.linspace(soc_min, soc_max, points)
    ocv = np.interp(soc, ocv_soc, ocv_cell_v)
    mean_ocv = np.trapezoid(ocv, soc)
    charge_c = np.asarray(cells_parallel) * cell_capacity_ah * 3600.0
    return charge_c * np.asarray(cells_series) * mean_ocv
