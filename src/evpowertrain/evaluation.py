"""Metrics of designs: energy over a cycle, range, 0-100 km/h, mass, cost, feasibility.

`evaluate(vehicle, designs)` is the batch entry point (a tidy table, one row per design);
`simulate(vehicle, design, cycle)` runs one design with a full time-series trace.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from evpowertrain import engine
from evpowertrain.errors import invalid
from evpowertrain.model import sizing
from evpowertrain.model.battery import pack_resistance_ohm, uniform_ocv_table, usable_energy_j
from evpowertrain.model.cycles import KMH_PER_MPS, Cycle, cycle_key, load_cycle
from evpowertrain.model.design import Design, DesignBatch
from evpowertrain.model.motor_map import RPM_PER_RAD_S, efficiency_from_loss
from evpowertrain.model.topology import AxleDrive
from evpowertrain.model.torque_split import brake_front_share
from evpowertrain.model.vehicle import Vehicle

J_PER_KWH = 3.6e6


def engine_inputs(vehicle: Vehicle, batch: DesignBatch) -> engine.EngineInputs:
    """Arrays for the engine from a vehicle definition and a batch of designs."""
    n = len(batch)
    body, bat = vehicle.body, vehicle.battery
    maps = (vehicle.central_map, vehicle.in_wheel_map)
    in_wheel = batch.drive == AxleDrive.IN_WHEEL
    map_id = in_wheel.astype(np.int64)
    base_kw = np.where(in_wheel, maps[1].rated_power_kw, maps[0].rated_power_kw)
    base_torque = np.where(in_wheel, maps[1].peak_torque_nm, maps[0].peak_torque_nm)
    rating = batch.machines * batch.machine_kw
    share = np.where(rating[:, 1] == 0, 1.0, 0.0)
    both = (rating > 0).all(axis=1)
    share[both] = np.maximum(  # eq. (21), with an optional front bias
        brake_front_share(rating[both, 0], rating[both, 1]),
        vehicle.simulation.brake_min_front_share,
    )
    full = np.full(n, 1.0)
    adhesion = vehicle.adhesion
    mass_kg = sizing.vehicle_mass_kg(batch, vehicle) + body.payload_kg
    road_a, road_b, road_c = body.road_load_coefficients(mass_kg)
    return engine.EngineInputs(
        mass_kg=mass_kg,
        road_load_a_n=road_a,
        road_load_b_n_per_mps=road_b,
        road_load_c_n_per_mps2=road_c,
        wheel_radius_m=full * body.wheel_radius_m,
        auxiliary_w=full * body.auxiliary_power_w,
        gravity=body.gravity_m_s2,
        machines=np.ascontiguousarray(batch.machines, dtype=np.int64),
        gear_ratio=np.ascontiguousarray(batch.gear_ratio, dtype=float),
        gear_efficiency=np.where(batch.drive == AxleDrive.CENTRAL, vehicle.gearbox.efficiency, 1.0),
        peak_torque_nm=base_torque * batch.machine_kw / base_kw,
        max_speed_rad_s=np.where(in_wheel, maps[1].max_speed_rad_s, maps[0].max_speed_rad_s),
        map_id=map_id,
        brake_front_share=share,
        regen_full_speed_mps=full * (vehicle.simulation.regen_full_speed_kmh / KMH_PER_MPS),
        adhesion_limited=np.full(n, adhesion.enabled),
        friction_coefficient=full * _or_nan(adhesion.friction_coefficient),
        front_static_load_share=full * _or_nan(adhesion.front_static_load_share),
        cg_height_m=full * _or_nan(adhesion.cg_height_m),
        wheelbase_m=full * _or_nan(adhesion.wheelbase_m),
        loss_maps=np.ascontiguousarray(np.stack([m.loss for m in maps])),
        envelope_motoring=np.ascontiguousarray(np.stack([m.envelope_motoring for m in maps])),
        envelope_generating=np.ascontiguousarray(np.stack([m.envelope_generating for m in maps])),
        cells_series=batch.cells_series.astype(float),
        capacity_c=batch.cells_parallel * bat.cell_capacity_ah * 3600.0,
        resistance_ohm=pack_resistance_ohm(
            bat.cell_resistance_ohm, batch.cells_series, batch.cells_parallel
        ),
        initial_soc=full * bat.initial_soc,
        ocv_table=uniform_ocv_table(bat.ocv_soc, bat.ocv_cell_v),
        split_steps=vehicle.simulation.torque_split_steps,
        split_refine=vehicle.simulation.torque_split_refine,
        accel_target_mps=vehicle.simulation.accel_target_kmh / KMH_PER_MPS,
        accel_steps=vehicle.simulation.accel_steps,
    )


def _or_nan(value: float | None) -> float:
    """A vehicle value the engine takes as a number: NaN where the vehicle has none."""
    return math.nan if value is None else value


def as_batch(designs: Design | Sequence[Design] | DesignBatch) -> DesignBatch:
    if isinstance(designs, DesignBatch):
        return designs
    if isinstance(designs, Design):
        designs = [designs]
    return DesignBatch.from_designs(list(designs))


def as_cycle(cycle: str | Cycle) -> Cycle:
    return cycle if isinstance(cycle, Cycle) else load_cycle(cycle)


def usable_energy_kwh(vehicle: Vehicle, batch: DesignBatch) -> np.ndarray:
    """Energy at open-circuit voltage between usable_soc_min and usable_soc_max (kWh)."""
    b = vehicle.battery
    return (
        usable_energy_j(
            batch.cells_series,
            batch.cells_parallel,
            b.cell_capacity_ah,
            b.ocv_soc,
            b.ocv_cell_v,
            b.usable_soc_min,
            b.usable_soc_max,
        )
        / J_PER_KWH
    )


def evaluate(
    vehicle: Vehicle,
    designs: Design | Sequence[Design] | DesignBatch,
    cycle: str | Cycle = "cadc",
    range_cycle: str | Cycle = "nedc",
) -> pd.DataFrame:
    """One row per design: design variables, mass, cost, energy over `cycle`, range over
    `range_cycle`, 0-100 km/h time and feasibility with its reason.

    `energy_kwh_per_100km` is the energy drawn from the battery's cells at open-circuit
    voltage (kWh/100 km), so the battery's internal loss counts;
    `energy_terminal_kwh_per_100km` is at the battery's terminals; `wall_energy_kwh_per_100km`
    is the energy from the wall that recharging it takes (over `charging.efficiency`). Range is the
    usable energy (`battery.usable_soc_min..max`) over the range cycle's energy per km, in
    column `range_<cycle name>_km` (`range_nedc_km` by default); infinite where the range
    cycle returns energy (downhill).
    """
    batch = as_batch(designs)
    cycle, range_cycle = as_cycle(cycle), as_cycle(range_cycle)
    inputs = engine_inputs(vehicle, batch)
    main = engine.run_cycle(inputs, cycle)
    ranged = main if range_cycle is cycle else engine.run_cycle(inputs, range_cycle)
    accel_s, accel_status, reached = engine.accel_time(inputs)
    return metrics_table(vehicle, batch, inputs, main, ranged, accel_s, accel_status, reached)


def energy_kwh_per_100km(run: engine.CycleRun, column: str = "cells_j") -> np.ndarray:
    """Energy per 100 km over the run's cycle (kWh, from the cells or, with `column` =
    "terminal_j", at the terminals); NaN where the design cannot follow the cycle."""
    per_km = run.column(column) / J_PER_KWH / run.cycle.distance_km
    return np.where(run.status == engine.OK, 100.0 * per_km, np.nan)


def wall_energy_kwh_per_100km(vehicle: Vehicle, run: engine.CycleRun) -> np.ndarray:
    """Energy from the wall per 100 km (kWh) that puts back what the run drew from the cells:
    the cells' energy over `charging.efficiency`; negative on a cycle that charges the cells
    (downhill), where it is the wall energy saved; NaN where the design cannot follow the
    cycle."""
    return energy_kwh_per_100km(run) / vehicle.charging.efficiency


def range_km(usable_kwh: np.ndarray, run: engine.CycleRun) -> np.ndarray:
    """Usable energy over the run's energy per km (km); NaN where the design cannot follow the
    cycle. A cycle that returns energy (downhill) has no limit: the range is infinite."""
    per_km = run.column("cells_j") / J_PER_KWH / run.cycle.distance_km
    with np.errstate(divide="ignore", invalid="ignore"):
        distance = np.where(per_km > 0.0, usable_kwh / per_km, np.inf)
    return np.where(run.status == engine.OK, distance, np.nan)


def metrics_table(vehicle, batch, inputs, main, ranged, accel_s, accel_status, reached):
    """Assemble the tidy result table from engine runs (see `evaluate`)."""
    table = batch.table()
    table["mass_kg"] = sizing.vehicle_mass_kg(batch, vehicle)
    table["test_mass_kg"] = inputs.mass_kg
    table["powertrain_mass_kg"] = sizing.powertrain_mass_kg(batch, vehicle)
    table["cost_usd"] = sizing.powertrain_cost_usd(batch, vehicle)
    cells = batch.cells_series * batch.cells_parallel
    table["battery_kwh"] = sizing.pack_energy_kwh(cells, vehicle.battery)
    usable = usable_energy_kwh(vehicle, batch)
    table["usable_kwh"] = usable
    ok = main.status == engine.OK
    table["cycle"] = main.cycle.name
    table["energy_kwh_per_100km"] = energy_kwh_per_100km(main)
    table["energy_terminal_kwh_per_100km"] = energy_kwh_per_100km(main, "terminal_j")
    table["wall_energy_kwh_per_100km"] = wall_energy_kwh_per_100km(vehicle, main)
    range_ok = ranged.status == engine.OK
    table[f"range_{cycle_key(ranged.cycle.name)}_km"] = range_km(usable, ranged)
    table["accel_0_100_s"] = accel_s
    table["feasible"] = ok & range_ok & (accel_status == engine.OK)
    table["violation"] = np.maximum(main.column("violation"), ranged.column("violation"))
    reasons = [""] * len(batch)
    for i in np.flatnonzero(~table["feasible"].to_numpy()).tolist():
        parts = (
            failure_reason(main, i),
            failure_reason(ranged, i) if ranged is not main else "",
            accel_reason(accel_status[i], reached[i], vehicle),
        )
        reasons[i] = "; ".join(r for r in parts if r)
    table["infeasible_reason"] = reasons
    return table


def failure_reason(run: engine.CycleRun, i: int) -> str:
    """Why design i failed the cycle: what, where and by how much; '' when it did not."""
    code = int(run.status[i])
    if code == engine.OK:
        return ""
    k = int(run.fail_step[i])
    t0, t1 = (float(t) for t in run.cycle.time_s[k : k + 2])
    v0, v1 = (float(v) * KMH_PER_MPS for v in run.cycle.speed_mps[k : k + 2])
    value = float(run.values[i, engine.FAIL_VALUE])
    limit = float(run.values[i, engine.FAIL_LIMIT])
    where = f"in the step t = {t0:g}-{t1:g} s ({v0:.1f}-{v1:.1f} km/h) of {run.cycle.name}"
    if code == engine.TORQUE:
        return f"machine torque {value:.1f} N m needed, above its limit {limit:.1f} N m, {where}"
    if code == engine.AXLES_TORQUE:
        return (
            f"wheel torque {value:.0f} N m needed, above the {limit:.0f} N m both axles "
            f"give, {where}"
        )
    if code == engine.ADHESION:
        return (
            f"tractive force {value:.0f} N needed, above the {limit:.0f} N the driven axles "
            f"can transmit (tyre adhesion), {where}"
        )
    if code == engine.SPEED:
        return (
            f"machine speed {value * RPM_PER_RAD_S:.0f} rpm, above its limit "
            f"{limit * RPM_PER_RAD_S:.0f} rpm, {where}"
        )
    if code == engine.BATTERY_POWER:
        return (
            f"battery power {value / 1000:.1f} kW needed, above the {limit / 1000:.1f} kW "
            f"the pack can give (eq. 13 has no real root), {where}"
        )
    if code == engine.DEPLETED:
        return f"battery empty (state of charge below 0) {where}"
    return f"battery overcharged (state of charge above 1) {where}"


def accel_reason(code: int, reached_mps: float, vehicle: Vehicle) -> str:
    """Why the 0-100 km/h run could not finish; '' when it did."""
    target = vehicle.simulation.accel_target_kmh
    at = f"{reached_mps * KMH_PER_MPS:.1f} km/h"
    if code == engine.SPEED:
        return f"cannot reach {target:g} km/h: a machine reaches its speed limit at {at}"
    if code == engine.TORQUE:
        return f"cannot reach {target:g} km/h: tractive force falls to the road load at {at}"
    if code == engine.ADHESION:
        return (
            f"cannot reach {target:g} km/h: the force the tyres transmit (adhesion) falls to "
            f"the road load at {at}"
        )
    return ""


@dataclass(frozen=True)
class SimulationResult:
    """One design over one cycle: `summary` (one row of `evaluate`'s table, as a dict), the
    per-step `trace` (a DataFrame) and the energy balance `energy_j` (dict of J)."""

    summary: dict
    trace: pd.DataFrame
    energy_j: dict


def simulate(
    vehicle: Vehicle, design: Design, cycle: str | Cycle = "cadc", range_cycle: str | Cycle = "nedc"
) -> SimulationResult:
    """Simulate one design with a full time-series trace."""
    batch = as_batch(design)
    if len(batch) != 1:
        raise invalid("design", f"{len(batch)} designs", "one design (evaluate() takes many)")
    cycle = as_cycle(cycle)
    summary = evaluate(vehicle, batch, cycle, range_cycle).iloc[0].to_dict()
    inputs = engine_inputs(vehicle, batch)
    raw, run = engine.trace_cycle(inputs, 0, cycle)
    return SimulationResult(
        summary,
        trace_table(cycle, raw),
        {
            c: float(run.values[0, i])
            for i, c in enumerate(engine.RESULT_COLUMNS)
            if c.endswith("_j")
        },
    )


def trace_table(cycle: Cycle, raw: np.ndarray) -> pd.DataFrame:
    """The engine's raw trace as a tidy table with units in the column names."""
    v_mean, accel, dt, grade = cycle.steps()
    table = pd.DataFrame(raw, columns=list(engine.TRACE_COLUMNS))
    table.insert(0, "time_s", cycle.time_s[:-1])
    table.insert(1, "dt_s", dt)
    table.insert(2, "speed_kmh", v_mean * KMH_PER_MPS)
    table.insert(3, "accel_mps2", accel)
    table.insert(4, "grade_percent", grade * 100.0)
    for axle in ("front", "rear"):
        table[f"{axle}_machine_speed_rpm"] = table[f"{axle}_machine_speed_rad_s"] * RPM_PER_RAD_S
        loss = table[f"{axle}_machine_loss_w"]
        shaft = table[f"{axle}_electric_power_w"] - loss
        table[f"{axle}_machine_efficiency"] = efficiency_from_loss(shaft, loss)
    table["status"] = [engine.STATUS_NAMES[int(s)] for s in table["status"]]
    return table


def finite_or_none(value):
    """For JSON: a float, or None where it is not finite."""
    if isinstance(value, float | np.floating) and not math.isfinite(value):
        return None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value
