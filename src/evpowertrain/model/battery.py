"""Battery pack of cells in series and parallel: eq. (8)-(15)."""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit


@njit(cache=True)
def pack_ocv_v(soc, ocv_soc, ocv_cell_v, cells_series):
    """Eq. (14): V_OCV,bat = V_OCV,cell(SOC) x N_series (V); cell OCV interpolated linearly in
    SOC (`ocv_soc` increasing), held at the end values outside it. The engine uses the same
    curve from a uniform table (`pack_ocv_uniform_v`): np.interp costs ~200 ns a call."""
    return np.interp(soc, ocv_soc, ocv_cell_v) * cells_series


def uniform_ocv_table(ocv_soc, ocv_cell_v, max_nodes: int = 100_000) -> np.ndarray:
    """See `_uniform_ocv_table`; cached, as every batch of a vehicle uses the same table."""
    table = _uniform_ocv_table(tuple(map(float, ocv_soc)), tuple(map(float, ocv_cell_v)), max_nodes)
    return table.copy()


@functools.lru_cache(maxsize=64)
def _uniform_ocv_table(ocv_soc, ocv_cell_v, max_nodes: int) -> np.ndarray:
    """The cell OCV curve (V) resampled on N + 1 evenly spaced SOCs over [0, 1], for
    `pack_ocv_uniform_v`.

    N is the smallest number up to `max_nodes` that puts every SOC of the table on a node (100
    for SOCs given to 0.01), so that linear interpolation in the resampled curve is the table's
    own to rounding; a table with no such N is resampled on `max_nodes` + 1 nodes, within
    (largest slope change) x (1 / max_nodes) / 4 of it.
    """
    soc = np.asarray(ocv_soc, dtype=float)
    scaled = np.arange(1, max_nodes + 1)[:, None] * soc[None, :]
    exact = np.all(np.abs(scaled - np.round(scaled)) < 1e-9, axis=1)
    n = int(np.argmax(exact)) + 1 if exact.any() else max_nodes
    return np.interp(np.linspace(0.0, 1.0, n + 1), soc, np.asarray(ocv_cell_v, dtype=float))


@njit(cache=True)
def pack_ocv_uniform_v(soc, table, cells_series):
    """Eq. (14) from a uniform OCV table (`uniform_ocv_table`): no search, one multiply (the
    engine's form of `pack_ocv_v`; SOC outside [0, 1] is held at the ends)."""
    n = table.size - 1
    x = min(max(soc, 0.0), 1.0) * n
    i = min(int(x), n - 1)
    return (table[i] + (x - i) * (table[i + 1] - table[i])) * cells_series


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
