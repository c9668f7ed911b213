"""The records the numba kernels take: NamedTuples of arrays and numbers.

NamedTuples, not structrefs: numba types them by value in nopython mode (with `cache=True` and
inside `prange`), their fields are read at compile time at no run-time cost, and they stay
plain, immutable, picklable Python tuples outside the kernels. A kernel reads a field by its
name, so two arrays of the same type cannot trade places the way two positional arguments
can; and no two records share their fields, so a record handed to the wrong parameter does
not compile. Python code builds them in one place, `inputs.py`, by field name; the kernels
build the per-axle `AxleMachines` in `axle_machines` only.

The records a parallel kernel takes are flat (arrays and numbers, no record inside a record):
numba's `prange` cannot hand a nested tuple to its worker function (numba issues #5703, #9098).

Units: kg, m, m^2, W, N m, rad/s, C (coulomb), Ohm, m/s, s.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from evpowertrain.model.torque_split import AxleMachines, SplitSearch


class Designs(NamedTuple):
    """Body, road load and axles of n designs: arrays of shape (n,), per axle (n, 2) with
    axle 0 the front; and the air density (kg/m^3) and gravity (m/s^2) they all drive in.
    `machines` is the count per axle (0: not driven), `map_id` indexes the `MachineMaps`,
    `brake_front_share` is the front's share of braking torque, eq. (21)."""

    air_density: float
    gravity: float
    mass_kg: np.ndarray
    crr: np.ndarray
    cda_m2: np.ndarray
    wheel_radius_m: np.ndarray
    auxiliary_w: np.ndarray
    brake_front_share: np.ndarray
    machines: np.ndarray
    gear_ratio: np.ndarray
    gear_efficiency: np.ndarray
    peak_torque_nm: np.ndarray
    max_speed_rad_s: np.ndarray
    map_id: np.ndarray


class MachineMaps(NamedTuple):
    """Normalised machine maps, stacked along axis 0 (see motor_map.py): loss grids
    (maps, speed, torque) and motoring and generating envelopes (maps, speed)."""

    loss_maps: np.ndarray
    envelope_motoring: np.ndarray
    envelope_generating: np.ndarray


class BatteryArrays(NamedTuple):
    """Packs of n designs, eq. (8)-(13): cells in series, capacity (C), resistance (Ohm) and
    initial SOC, each (n,); and the cell OCV on a uniform SOC grid (see battery.py)."""

    cells_series: np.ndarray
    capacity_c: np.ndarray
    resistance_ohm: np.ndarray
    initial_soc: np.ndarray
    ocv_table: np.ndarray


class AccelRun(NamedTuple):
    """The 0-100 km/h run, eq. (30): target speed (m/s) and trapezoid intervals."""

    accel_target_mps: float
    accel_steps: int


class KernelInputs(NamedTuple):
    """The records of `EngineInputs` (`inputs.pack` builds them); a kernel takes the ones it
    reads, each as an argument of its own."""

    designs: Designs
    maps: MachineMaps
    battery: BatteryArrays
    split: SplitSearch
    accel: AccelRun


class CycleSteps(NamedTuple):
    """The steps of a cycle, each (steps,): mean speed (m/s), acceleration (m/s^2), length
    (s), cosine and sine of the slope angle, and the larger of the step's two end speeds
    (m/s); and the cycle's top speed (m/s)."""

    mean_speed_mps: np.ndarray
    accel_mps2: np.ndarray
    dt_s: np.ndarray
    cos_slope: np.ndarray
    sin_slope: np.ndarray
    peak_speed_mps: np.ndarray
    top_speed_mps: float


class CycleOutputs(NamedTuple):
    """What a cycle kernel writes: `values` (n, len(RESULT_COLUMNS)), `status` (n,), the first
    failing step `fail_step` (n,), and `trace` (steps, len(TRACE_COLUMNS)), or no rows where
    none is wanted."""

    values: np.ndarray
    status: np.ndarray
    fail_step: np.ndarray
    trace: np.ndarray


class AccelOutputs(NamedTuple):
    """What the 0-100 km/h kernel writes, each (n,): time (s), status, speed reached (m/s)."""

    time_s: np.ndarray
    status: np.ndarray
    reached_mps: np.ndarray


@njit(cache=True)
def axle_machines(designs, maps, d, a):
    """The `AxleMachines` of axle a (0 front, 1 rear) of design d of `designs`."""
    kind = designs.map_id[d, a]
    return AxleMachines(
        machines=designs.machines[d, a],
        ratio=designs.gear_ratio[d, a],
        efficiency=designs.gear_efficiency[d, a],
        peak_torque_nm=designs.peak_torque_nm[d, a],
        max_speed_rad_s=designs.max_speed_rad_s[d, a],
        loss=maps.loss_maps[kind],
        motoring=maps.envelope_motoring[kind],
        generating=maps.envelope_generating[kind],
    )
