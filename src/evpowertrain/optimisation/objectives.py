"""Objectives and constraints of a sizing study, computed for a batch of designs at once.

A metric has a short name for study files (`energy`, `accel`, `cost`, `range`, `mass`), a
column in result tables and a sense (range is maximised; the rest are minimised). `metrics`
runs the engine directly (no per-design Python, no result strings): energy over the energy
cycle, range over the range cycle, 0-100 km/h, plus any further cycles the design must follow.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from evpowertrain import engine
from evpowertrain.errors import unknown_name
from evpowertrain.evaluation import (
    energy_kwh_per_100km,
    engine_inputs,
    range_km,
    usable_energy_kwh,
)
from evpowertrain.model import sizing
from evpowertrain.model.cycles import KMH_PER_MPS, Cycle, cycle_key
from evpowertrain.model.design import DesignBatch
from evpowertrain.model.vehicle import Vehicle


@dataclass(frozen=True)
class Metric:
    """A quantity of a design an objective or a constraint can use."""

    name: str
    unit: str
    label: str
    maximise: bool = False

    def column(self, range_cycle: str = "nedc") -> str:
        """Its column in result tables (`fronts.csv`, `evaluate`)."""
        if self.name == "range":
            return f"range_{cycle_key(range_cycle)}_km"
        return _COLUMNS[self.name]


_COLUMNS = {
    "energy": "energy_kwh_per_100km",
    "accel": "accel_0_100_s",
    "cost": "cost_usd",
    "mass": "mass_kg",
}
METRICS: dict[str, Metric] = {
    "energy": Metric("energy", "kWh/100 km", "Energy consumption"),
    "accel": Metric("accel", "s", "0-100 km/h time"),
    "cost": Metric("cost", "US$", "Powertrain cost"),
    "range": Metric("range", "km", "Range", maximise=True),
    "mass": Metric("mass", "kg", "Vehicle mass"),
}


def metric(name: str) -> Metric:
    """A metric by its short name or its column name (case-insensitive; range_<cycle>_km)."""
    key = name.strip().lower()
    for m in METRICS.values():
        if (
            key == m.name
            or key == _COLUMNS.get(m.name)
            or (m.name == "range" and re.fullmatch(r"range(_\w+)?_km", key) is not None)
        ):
            return m
    raise unknown_name("metric", name, METRICS)


def metrics(
    vehicle: Vehicle,
    batch: DesignBatch,
    energy_cycle: Cycle,
    range_cycle: Cycle,
    follow: Sequence[Cycle] = (),
    kernel: str = "block",
) -> dict[str, np.ndarray]:
    """Metrics of every design of `batch` as arrays over designs.

    Keys: the metric names of `METRICS` (energy kWh/100 km, accel s, cost US$, range km, mass
    kg; NaN or inf where the design cannot complete that run), `follow_violation` (largest
    relative excess over a machine, axle or battery limit on any cycle, 0 if none) and
    `accel_shortfall` (share of the target speed the 0-100 run cannot reach, 0 if it can).
    `kernel` is the engine's (`engine.run_cycle`).
    """
    inputs = engine_inputs(vehicle, batch)
    main = engine.run_cycle(inputs, energy_cycle, kernel)
    ranged = main if range_cycle is energy_cycle else engine.run_cycle(inputs, range_cycle, kernel)
    runs = [main, ranged, *(engine.run_cycle(inputs, c, kernel) for c in follow)]
    accel_s, accel_status, reached = engine.accel_time(inputs, kernel)
    violation = np.zeros(len(batch))
    for run in runs:
        failed = run.status != engine.OK
        # A failure always counts, however small its recorded excess.
        violation = np.maximum(
            violation, np.where(failed, np.maximum(run.column("violation"), 1e-6), 0.0)
        )
    target = vehicle.simulation.accel_target_kmh / KMH_PER_MPS
    return {
        "energy": energy_kwh_per_100km(main),
        "accel": accel_s,
        "cost": sizing.powertrain_cost_usd(batch, vehicle),
        "range": range_km(usable_energy_kwh(vehicle, batch), ranged),
        "mass": sizing.vehicle_mass_kg(batch, vehicle),
        "follow_violation": violation,
        "accel_shortfall": np.where(
            accel_status == engine.OK, 0.0, np.clip(1.0 - reached / target, 1e-6, 1.0)
        ),
    }
