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
from evpowertrain.model.motor_map import RPM_PER_RAD_S, MotorMap, efficiency_from_loss
from evpowertrain.model.topology import AxleDrive
from evpowertrain.model.torque_split import brake_front_share
from evpowertrain.model.vehicle import (
    FASTSIM_REGEN_A,
    FASTSIM_REGEN_B_PER_MPH,
    MPS_PER_MPH,
    Vehicle,
)

J_PER_KWH = 3.6e6


def engine_inputs(vehicle: Vehicle, batch: DesignBatch) -> engine.EngineInputs:
    """Arrays for the engine from a vehicle definition and a batch of designs."""
    n = len(batch)
    body, bat = vehicle.body, vehicle.battery
    # Maps: the central machine's, the in-wheel machine's, then each axle's own (if any).
    maps = [vehicle.central_map, vehicle.in_wheel_map]
    in_wheel = batch.drive == AxleDrive.IN_WHEEL
    central = batch.drive == AxleDrive.CENTRAL
    map_id = in_wheel.astype(np.int64)
    for a in range(2):
        own = vehicle.axle_map(a)
        if own is not None:
            map_id[central[:, a], a] = len(maps)
            maps.append(own)
    base_kw = np.array([m.rated_power_kw for m in maps])[map_id]
    base_torque = np.array([m.peak_torque_nm for m in maps])[map_id]
    top_speed = np.array([m.max_speed_rad_s for m in maps])[map_id]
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
    gear_efficiency = np.where(central, vehicle.gearbox.efficiency, 1.0)
    gears = _gears(vehicle, batch, central, gear_efficiency)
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
        gear_efficiency=gears["gear_efficiency"],
        peak_torque_nm=base_torque * batch.machine_kw / base_kw,
        max_speed_rad_s=top_speed,
        map_id=map_id,
        brake_front_share=share,
        regen_full_speed_mps=full * (vehicle.simulation.regen_full_speed_kmh / KMH_PER_MPS),
        **_couplings(vehicle, both),
        **_regeneration(vehicle, n),
        gear_count=gears["gear_count"],
        gear_ratios=gears["gear_ratios"],
        gear_efficiencies=gears["gear_efficiencies"],
        min_time_in_gear_s=gears["min_time_in_gear_s"],
        shift_time_s=gears["shift_time_s"],
        adhesion_limited=np.full(n, adhesion.enabled),
        friction_coefficient=full * _or_nan(adhesion.friction_coefficient),
        front_static_load_share=full * _or_nan(adhesion.front_static_load_share),
        cg_height_m=full * _or_nan(adhesion.cg_height_m),
        wheelbase_m=full * _or_nan(adhesion.wheelbase_m),
        loss_maps=np.ascontiguousarray(np.stack([m.loss for m in maps])),
        envelope_motoring=np.ascontiguousarray(np.stack([m.envelope_motoring for m in maps])),
        envelope_generating=np.ascontiguousarray(np.stack([m.envelope_generating for m in maps])),
        drag_maps=np.ascontiguousarray(np.stack([unexcited_drag(m) for m in maps])),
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


def unexcited_drag(motor_map: MotorMap) -> np.ndarray:
    """A map's unexcited drag, normalised as its loss grid, on its speed rows: the map's
    `no_load_drag` (`no_load_drag_w` of the file), or, where the file has none, its whole loss
    at zero torque (the most such a machine can cost)."""
    if motor_map.no_load_drag is not None:
        return np.asarray(motor_map.no_load_drag, dtype=float)
    return np.ascontiguousarray(motor_map.loss[:, (motor_map.loss.shape[1] - 1) // 2])


def _couplings(vehicle: Vehicle, both: np.ndarray) -> dict[str, np.ndarray]:
    """`coupling` codes and open-clutch drags (n, 2): the vehicle's axles' couplings for the
    designs that drive both axles; 'always' (0) elsewhere, as a single driven axle is."""
    n = both.size
    code = np.zeros((n, 2), dtype=np.int64)
    drag = np.zeros((n, 2))
    for a in range(2):
        axle = vehicle.axles.axle(a)
        code[both, a] = engine.COUPLING_CODES[axle.coupling]
        drag[both, a] = axle.open_clutch_drag_nm
    return {"coupling": code, "open_clutch_drag_nm": drag}


def _regeneration(vehicle: Vehicle, n: int) -> dict[str, np.ndarray]:
    """The regeneration share's constants and the machines' deceleration limit, per design
    (`[braking]`; the paper's: a share of 1, no limit)."""
    braking = vehicle.braking
    if braking.regeneration == "fastsim":
        s_max, a = braking.max_regen_share, FASTSIM_REGEN_A
        b, offset = FASTSIM_REGEN_B_PER_MPH / MPS_PER_MPH, MPS_PER_MPH  # v_mph + 1 in m/s
    else:
        s_max, a, b, offset = 1.0, 0.0, 0.0, 0.0
    limit_g = braking.machine_decel_limit_g
    limit = math.inf if limit_g is None else limit_g * vehicle.body.gravity_m_s2
    full = np.ones(n)
    return {
        "regen_share_max": full * s_max,
        "regen_share_a": full * a,
        "regen_share_b_per_mps": full * b,
        "regen_share_offset_mps": full * offset,
        "regen_decel_limit_mps2": full * limit,
    }


def _gears(
    vehicle: Vehicle, batch: DesignBatch, central: np.ndarray, top_efficiency: np.ndarray
) -> dict[str, np.ndarray]:
    """Gear arrays per design and axle: counts (n, 2), ratios and efficiencies (n, 2, G), first
    gear first, the design's `gear_ratio` being the top gear; the top gear's efficiency
    (n, 2); and the minimum time in gear and shift time (n, 2). An axle of a single gear (or
    not driven by a central machine) has the design's ratio and the gearbox's efficiency."""
    n = len(batch)
    specs = [vehicle.axles.axle(a) for a in range(2)]
    width = max(s.gear_count for s in specs)
    ratios = np.repeat(np.asarray(batch.gear_ratio, dtype=float)[:, :, None], width, axis=2)
    effs = np.repeat(top_efficiency[:, :, None], width, axis=2)
    count = np.ones((n, 2), dtype=np.int64)
    top_eff = top_efficiency.copy()
    hold, shift = np.zeros((n, 2)), np.zeros((n, 2))
    for a, spec in enumerate(specs):
        hold[:, a], shift[:, a] = spec.min_time_in_gear_s, spec.shift_time_s
        if spec.gears is None:
            continue
        rows = central[:, a]
        top = spec.gears[-1]
        count[rows, a] = len(spec.gears)
        for g, gear in enumerate(spec.gears):
            ratios[rows, a, g] = batch.gear_ratio[rows, a] * (gear.ratio / top.ratio)
            effs[rows, a, g] = gear.efficiency
        top_eff[rows, a] = top.efficiency
    return {
        "gear_count": count,
        "gear_ratios": np.ascontiguousarray(ratios),
        "gear_efficiencies": np.ascontiguousarray(effs),
        "gear_efficiency": top_eff,
        "min_time_in_gear_s": hold,
        "shift_time_s": shift,
    }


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
    *,
    reasons: bool = True,
    kernel: str = "block",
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

    `infeasible_reason` says why each infeasible design failed (what, where, by how much; ''
    for a feasible one). With `reasons=False` the column is left out, not left empty, so that
    code reading it fails loudly instead of taking every design for one without a reason: the
    rest of the table is the same, and it saves formatting a string per infeasible design
    where no one reads them (a search, a benchmark). `kernel` is the engine's ("block", or
    "reference" for the one-design-at-a-time kernels the block ones are tested against).
    """
    batch = as_batch(designs)
    cycle, range_cycle = as_cycle(cycle), as_cycle(range_cycle)
    inputs = engine_inputs(vehicle, batch)
    main = engine.run_cycle(inputs, cycle, kernel)
    ranged = main if range_cycle is cycle else engine.run_cycle(inputs, range_cycle, kernel)
    accel_s, accel_status, reached = engine.accel_time(inputs, kernel)
    return metrics_table(
        vehicle, batch, inputs, main, ranged, accel_s, accel_status, reached, reasons=reasons
    )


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


def metrics_table(
    vehicle, batch, inputs, main, ranged, accel_s, accel_status, reached, reasons: bool = True
):
    """Assemble the tidy result table from engine runs (see `evaluate`; `reasons` as there)."""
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
    if reasons:
        table["infeasible_reason"] = infeasible_reasons(
            vehicle, main, ranged, accel_status, reached, ~table["feasible"].to_numpy()
        ).tolist()
    return table


def infeasible_reasons(vehicle, main, ranged, accel_status, reached, infeasible) -> np.ndarray:
    """The `infeasible_reason` column: for each design where `infeasible` is true, why (the
    main cycle's failure, the range cycle's, the 0-100 km/h run's, joined by '; '); '' for the
    rest."""
    reasons = np.full(infeasible.size, "", dtype=object)
    rows = np.flatnonzero(infeasible)
    if rows.size:
        reasons[rows] = join_reasons(
            failure_reasons(main, rows),
            failure_reasons(ranged, rows)
            if ranged is not main
            else np.full(rows.size, "", dtype=object),
            accel_reasons(accel_status[rows], reached[rows], vehicle),
        )
    return reasons


# What each failure code says, %-formatted with (value, limit) in the units shown, then the
# place: " in the step t = ... of <cycle>". One table for the batch and the one-design paths.
_FAILURE_TEXT = {
    engine.TORQUE: "machine torque %.1f N m needed, above its limit %.1f N m, ",
    engine.AXLES_TORQUE: "wheel torque %.0f N m needed, above the %.0f N m both axles give, ",
    engine.ADHESION: (
        "tractive force %.0f N needed, above the %.0f N the driven axles can transmit "
        "(tyre adhesion), "
    ),
    engine.SPEED: "machine speed %.0f rpm, above its limit %.0f rpm, ",
    engine.BATTERY_POWER: (
        "battery power %.1f kW needed, above the %.1f kW the pack can give "
        "(eq. 13 has no real root), "
    ),
    engine.DEPLETED: "battery empty (state of charge below 0) ",
    engine.OVERCHARGED: "battery overcharged (state of charge above 1) ",
}
# The recorded value and limit in the units of the text (rpm, kW), computed as the one-design
# text always did (x / 1000, not x * 0.001, which can differ in the last bit).
_FAILURE_UNITS = {
    engine.SPEED: lambda x: x * RPM_PER_RAD_S,
    engine.BATTERY_POWER: lambda x: x / 1000.0,
}


def _failure_place(cycle: Cycle, k: int) -> str:
    """Where a design failed: the step k of the cycle, its times and speeds."""
    t0, t1 = (float(t) for t in cycle.time_s[k : k + 2])
    v0, v1 = (float(v) * KMH_PER_MPS for v in cycle.speed_mps[k : k + 2])
    return f"in the step t = {t0:g}-{t1:g} s ({v0:.1f}-{v1:.1f} km/h) of {cycle.name}"


def failure_reasons(run: engine.CycleRun, rows: np.ndarray) -> np.ndarray:
    """Why each design of `rows` (indices into the run) failed the cycle: what, where and by
    how much, as an object array of strings ('' for a design that did not fail).

    Built per failure code and per failing step, not per design: the place of a step is
    formatted once for all the designs that failed there, and each code's text in one pass
    over its designs' (value, limit) pairs."""
    rows = np.asarray(rows, dtype=np.int64)
    out = np.full(rows.size, "", dtype=object)
    codes = run.status[rows]
    for code in np.unique(codes).tolist():
        if code == engine.OK:
            continue
        sel = np.flatnonzero(codes == code)
        designs = rows[sel]
        steps, at = np.unique(run.fail_step[designs], return_inverse=True)
        places = np.array([_failure_place(run.cycle, k) for k in steps.tolist()], dtype=object)
        text = _FAILURE_TEXT[code]
        if "%" in text:
            units = _FAILURE_UNITS.get(code, lambda x: x)
            value = units(run.values[designs, engine.FAIL_VALUE])
            limit = units(run.values[designs, engine.FAIL_LIMIT])
            what = np.array(
                [text % pair for pair in zip(value.tolist(), limit.tolist(), strict=True)],
                dtype=object,
            )
        else:
            what = np.full(sel.size, text, dtype=object)
        out[sel] = what + places[at]
    return out


def failure_reason(run: engine.CycleRun, i: int) -> str:
    """Why design i failed the cycle: what, where and by how much; '' when it did not."""
    return str(failure_reasons(run, np.array([i]))[0])


def accel_reasons(codes: np.ndarray, reached_mps: np.ndarray, vehicle: Vehicle) -> np.ndarray:
    """`accel_reason` for many designs at once (an object array of strings)."""
    out = np.full(codes.size, "", dtype=object)
    for code in np.unique(codes).tolist():
        sel = np.flatnonzero(codes == code)
        if code in _ACCEL_TEXT:
            out[sel] = [accel_reason(code, v, vehicle) for v in reached_mps[sel].tolist()]
    return out


_ACCEL_TEXT = {
    engine.SPEED: "a machine reaches its speed limit",
    engine.TORQUE: "tractive force falls to the road load",
    engine.ADHESION: "the force the tyres transmit (adhesion) falls to the road load",
}


def accel_reason(code: int, reached_mps: float, vehicle: Vehicle) -> str:
    """Why the 0-100 km/h run could not finish; '' when it did."""
    if code not in _ACCEL_TEXT:
        return ""
    target = vehicle.simulation.accel_target_kmh
    return (
        f"cannot reach {target:g} km/h: {_ACCEL_TEXT[code]} at {reached_mps * KMH_PER_MPS:.1f} km/h"
    )


def join_reasons(*parts: np.ndarray) -> np.ndarray:
    """The non-empty reasons of each design joined by '; ' (object arrays of equal length)."""
    out = np.full(parts[0].size, "", dtype=object)
    for part in parts:
        have_out, have_part = out != "", part != ""
        both = have_out & have_part
        out[both] = out[both] + "; " + part[both]
        only = have_part & ~have_out
        out[only] = part[only]
    return out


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


def warm_engine() -> None:
    """Compile the engine's kernels, or load them from numba's cache, by running a short cycle
    of one single-axle and one two-axle design on each kernel (a Dask worker does this once,
    as it starts, so that its first task is not slower than the rest)."""
    from evpowertrain.model.design import default_design
    from evpowertrain.model.vehicle import load_vehicle

    vehicle = load_vehicle()
    designs = [default_design(vehicle, "SM-SA"), default_design(vehicle, "DM-DA")]
    base = load_cycle("nedc")
    short = Cycle("warm-up", base.time_s[:40], base.speed_mps[:40], base.grade[:40])
    for kernel in ("block", "reference"):
        evaluate(vehicle, designs, short, short, reasons=False, kernel=kernel)
