"""The engine's inputs (`EngineInputs`, Python side) and the one place where kernel records
are built from them, from a cycle, and for the outputs.

Records are built by field name only: a record field takes the `EngineInputs` field of the
same name (`_by_name`), or a keyword argument; a test checks both.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cache
from typing import Any, TypeVar

import numpy as np

from evpowertrain.engine.columns import RESULT_COLUMNS, TRACE_COLUMNS
from evpowertrain.engine.records import (
    AccelOutputs,
    AccelRun,
    BatteryArrays,
    CycleOutputs,
    CycleSteps,
    Designs,
    KernelInputs,
    MachineMaps,
)
from evpowertrain.model.cycles import Cycle
from evpowertrain.model.torque_split import SplitSearch


@dataclass(frozen=True, eq=False)
class EngineInputs:
    """Everything the engine needs, as arrays over n designs (axle arrays are (n, 2)).

    Units: kg, m, m^2, W, N m, rad/s, C (coulomb), Ohm. `map_id` indexes `loss_maps`,
    `envelope_motoring` and `envelope_generating` (normalised maps, see motor_map.py).
    """

    mass_kg: np.ndarray
    crr: np.ndarray
    cda_m2: np.ndarray
    wheel_radius_m: np.ndarray
    auxiliary_w: np.ndarray
    air_density: float
    gravity: float
    machines: np.ndarray
    gear_ratio: np.ndarray
    gear_efficiency: np.ndarray
    peak_torque_nm: np.ndarray
    max_speed_rad_s: np.ndarray
    map_id: np.ndarray
    brake_front_share: np.ndarray
    loss_maps: np.ndarray
    envelope_motoring: np.ndarray
    envelope_generating: np.ndarray
    cells_series: np.ndarray
    capacity_c: np.ndarray
    resistance_ohm: np.ndarray
    initial_soc: np.ndarray
    ocv_table: np.ndarray
    split_steps: int
    split_refine: int
    accel_target_mps: float
    accel_steps: int

    def __len__(self) -> int:
        return self.mass_kg.shape[0]

    def subset(self, designs: Any) -> EngineInputs:
        """The same inputs for some designs only (an index array or list)."""
        idx = np.asarray(designs)
        cut: dict[str, Any] = {
            f: np.ascontiguousarray(getattr(self, f)[idx]) for f in PER_DESIGN_FIELDS
        }
        return replace(self, **cut)


# The fields of `EngineInputs` with one entry (or row) per design.
PER_DESIGN_FIELDS = (
    "mass_kg",
    "crr",
    "cda_m2",
    "wheel_radius_m",
    "auxiliary_w",
    "machines",
    "gear_ratio",
    "gear_efficiency",
    "peak_torque_nm",
    "max_speed_rad_s",
    "map_id",
    "brake_front_share",
    "cells_series",
    "capacity_c",
    "resistance_ohm",
    "initial_soc",
)


R = TypeVar("R")


@cache
def _field_names(record: Callable[..., Any]) -> tuple[str, ...]:
    return tuple(inspect.signature(record).parameters)


def _by_name(record: Callable[..., R], source: EngineInputs) -> R:
    """A record whose every field is the field of the same name of `source`."""
    return record(**{name: getattr(source, name) for name in _field_names(record)})


def pack(inputs: EngineInputs) -> KernelInputs:
    """The kernel records of `inputs` (no copies: the records share its arrays)."""
    return KernelInputs(
        designs=_by_name(Designs, inputs),
        maps=_by_name(MachineMaps, inputs),
        battery=_by_name(BatteryArrays, inputs),
        split=_by_name(SplitSearch, inputs),
        accel=_by_name(AccelRun, inputs),
    )


def cycle_steps(cycle: Cycle) -> CycleSteps:
    """The steps of `cycle` as the cycle kernels read them."""
    v_mean, accel, dt, grade = cycle.steps()
    theta = np.arctan(grade)
    return CycleSteps(
        mean_speed_mps=np.ascontiguousarray(v_mean),
        accel_mps2=np.ascontiguousarray(accel),
        dt_s=np.ascontiguousarray(dt),
        cos_slope=np.cos(theta),
        sin_slope=np.sin(theta),
        peak_speed_mps=np.maximum(cycle.speed_mps[1:], cycle.speed_mps[:-1]),
        top_speed_mps=float(cycle.speed_mps.max()),
    )


def cycle_outputs(designs: int, trace_steps: int = 0) -> CycleOutputs:
    """Zeroed outputs of a cycle run of `designs` designs (no failure yet), with a trace of
    `trace_steps` rows (0: none)."""
    return CycleOutputs(
        values=np.zeros((designs, len(RESULT_COLUMNS))),
        status=np.zeros(designs, dtype=np.int64),
        fail_step=np.full(designs, -1, dtype=np.int64),
        trace=np.zeros((trace_steps, len(TRACE_COLUMNS))),
    )


def accel_outputs(designs: int) -> AccelOutputs:
    """Zeroed outputs of the 0-100 km/h run of `designs` designs."""
    return AccelOutputs(
        time_s=np.zeros(designs),
        status=np.zeros(designs, dtype=np.int64),
        reached_mps=np.zeros(designs),
    )
