"""The detail of a few designs per front, simulated when the explorer is written so that the
page needs no server: each design's cycle trace (machine torques, battery power, state of
charge), where its machines work on their efficiency maps, and its energy balance beside the
case study's.

Which designs: `designs_per_front` spread evenly along each front (ordered by 0-100 km/h time),
every constrained optimum of the study, and the case study of each case.
"""

from __future__ import annotations

import base64
from collections.abc import Iterable

import numpy as np
import pandas as pd

from evpowertrain import engine
from evpowertrain.evaluation import J_PER_KWH, engine_inputs
from evpowertrain.explorer.data import Front, StudyResults
from evpowertrain.model.cycles import KMH_PER_MPS, Cycle
from evpowertrain.model.design import DesignBatch, default_design
from evpowertrain.model.motor_map import N_SPEED, N_TORQUE, RPM_PER_RAD_S, efficiency_from_loss
from evpowertrain.model.topology import AxleDrive
from evpowertrain.model.vehicle import Vehicle
from evpowertrain.optimisation.objectives import METRICS

#: Energy balance terms (engine result columns, label), in kWh/100 km on the page.
ENERGY_TERMS = (
    ("rolling_j", "rolling resistance"),
    ("aero_j", "aerodynamic drag"),
    ("gearbox_j", "gearboxes"),
    ("machine_j", "machines and inverters"),
    ("battery_j", "battery (internal resistance)"),
    ("friction_j", "friction brakes"),
    ("auxiliary_j", "auxiliaries"),
    # what the vehicle holds at the end that it did not at the start (0 for a cycle that ends
    # at rest where it began, as the packaged ones do), so that the terms add up to the cells'
    ("kinetic_j potential_j", "kinetic and potential energy (net)"),
)
MAP_NAMES = ("central", "in-wheel")  # engine map_id 0 and 1


def float32_b64(values: Iterable[float] | np.ndarray) -> str:
    """An array as base64 of little-endian float32 (NaN kept), decoded by the page."""
    return base64.b64encode(np.asarray(values, dtype="<f4").tobytes()).decode("ascii")


def thinned(front: Front, count: int, order_by: str) -> list[int]:
    """`count` row numbers spread evenly along `front` sorted by `order_by` (all rows if it
    has no more)."""
    n = len(front.rows)
    if count <= 0 or n == 0:
        return []
    order = np.argsort(front.rows[order_by].to_numpy(), kind="stable")
    if n <= count:
        return [int(k) for k in order]
    picks = np.unique(np.round(np.linspace(0, n - 1, count)).astype(int))
    return [int(order[p]) for p in picks]


def chosen_designs(
    data: StudyResults, designs_per_front: int, optima: dict[str, list[str]]
) -> dict[tuple[str, str], list[int]]:
    """Row numbers to simulate per (case, topology): the thinned ones and the optima."""
    accel = METRICS["accel"].column()
    wanted = {ident for ids in optima.values() for ident in ids}
    out = {}
    for front in data.fronts:
        rows = set(thinned(front, designs_per_front, accel))
        rows |= {k for k, ident in enumerate(front.ids()) if ident in wanted}
        out[(front.case, front.topology)] = sorted(rows)
    return out


def map_grids(vehicle: Vehicle) -> dict[str, dict]:
    """Each machine map's efficiency on its normalised grid (speed / top speed from 0 to 1,
    torque / peak torque from -1 to 1) and its torque envelope: the page scales the axes to a
    design's machine, whose efficiency at corresponding points is the same (`MotorMap.scaled`)."""
    out = {}
    for name, motor_map in zip(MAP_NAMES, (vehicle.central_map, vehicle.in_wheel_map), strict=True):
        u = np.linspace(0.0, 1.0, N_SPEED)
        tau = np.linspace(-1.0, 1.0, N_TORQUE)
        mech = u[:, None] * tau[None, :]
        eta = efficiency_from_loss(mech, motor_map.loss)
        env_u = np.linspace(0.0, 1.0, motor_map.envelope_motoring.size)
        top = np.interp(u, env_u, motor_map.envelope_motoring)[:, None]
        bottom = np.interp(u, env_u, motor_map.envelope_generating)[:, None]
        # no efficiency where there is no power, nor beyond the torque envelope (one grid step
        # of slack, so that the contour reaches the envelope line)
        slack = 2.0 / (N_TORQUE - 1)
        inside = (tau[None, :] <= top + slack) & (tau[None, :] >= bottom - slack)
        eta = np.where((np.abs(mech) > 0) & inside, eta, np.nan)
        out[name] = {
            "speed_fraction": [float(v) for v in u],
            "torque_fraction": [float(v) for v in tau],
            # rows: torque, columns: speed (plotly's z[y][x]); efficiency in %
            "efficiency_pct": [
                [None if not np.isfinite(v) else round(100.0 * float(v), 2) for v in row]
                for row in eta.T
            ],
            "envelope_speed_fraction": [float(v) for v in env_u],
            "envelope_motoring": [float(v) for v in motor_map.envelope_motoring],
            "envelope_generating": [float(v) for v in motor_map.envelope_generating],
            "name": motor_map.name,
        }
    return out


def cycle_arrays(cycle: Cycle) -> dict:
    """The cycle's step times (s, each step's start) and mean speeds (km/h) for the traces."""
    v_mean, _, _, _ = cycle.steps()
    return {
        "name": cycle.name,
        "steps": int(v_mean.size),
        "time_s": float32_b64(cycle.time_s[:-1]),
        "speed_kmh": float32_b64(v_mean * KMH_PER_MPS),
        "distance_km": float(cycle.distance_km),
    }


def simulate_details(
    vehicle: Vehicle, batch: DesignBatch, ids: list[str], cycle: Cycle
) -> dict[str, dict]:
    """The detail of each design of `batch` (named by `ids`) over `cycle`."""
    inputs = engine_inputs(vehicle, batch)
    v_mean, _, _, _ = cycle.steps()
    moving = v_mean > 0.1
    per_100km = 100.0 / cycle.distance_km / J_PER_KWH
    out = {}
    for i, ident in enumerate(ids):
        raw, run = engine.trace_cycle(inputs, i, cycle)
        trace = pd.DataFrame(raw, columns=list(engine.TRACE_COLUMNS))
        axles = []
        for a, axle in enumerate(("front", "rear")):
            if int(batch.drive[i, a]) == int(AxleDrive.NONE):
                continue
            speed = trace[f"{axle}_machine_speed_rad_s"].to_numpy()
            factor = float(np.median(speed[moving] / v_mean[moving])) if moving.any() else 0.0
            axles.append(
                {
                    "axle": axle,
                    "map": MAP_NAMES[int(inputs.map_id[i, a])],
                    "machines": int(batch.machines[i, a]),
                    "rating_kw": float(batch.machine_kw[i, a]),
                    "peak_torque_nm": float(inputs.peak_torque_nm[i, a]),
                    "max_speed_rpm": float(inputs.max_speed_rad_s[i, a] * RPM_PER_RAD_S),
                    # machine speed per road speed, rad/s per m/s (gear ratio / wheel radius)
                    "speed_per_mps": factor,
                    "torque_nm": float32_b64(trace[f"{axle}_machine_torque_nm"]),
                }
            )
        status = int(run.status[0])
        out[ident] = {
            "axles": axles,
            "battery_kw": float32_b64(trace["battery_power_w"] / 1000.0),
            "soc_pct": float32_b64(trace["soc"] * 100.0),
            "energy_kwh_per_100km": {
                label: sum(float(run.column(c)[0]) for c in columns.split()) * per_100km
                for columns, label in ENERGY_TERMS
            },
            "cells_kwh_per_100km": float(run.column("cells_j")[0]) * per_100km,
            "completed": status == engine.OK,
            "status": engine.STATUS_NAMES[status],
        }
    return out


def front_details(
    data: StudyResults, rows: dict[tuple[str, str], list[int]], cycle: Cycle
) -> dict[str, dict]:
    """The detail of the chosen rows of every front, over the study's energy cycle."""
    study = data.study
    out: dict[str, dict] = {}
    for case in study.cases:
        vehicle = study.vehicle_for(case)
        for topo in study.topologies:
            front = data.front(case.name, topo)
            picks = rows.get((case.name, topo), [])
            if front is None or not picks:
                continue
            space = study.space(topo)
            x = front.rows.loc[picks, list(space.names)].to_numpy(dtype=float)
            ids = [front.ids()[k] for k in picks]
            out |= simulate_details(vehicle, space.to_batch(x), ids, cycle)
    return out


def case_study_details(data: StudyResults, cycle: Cycle) -> dict[str, dict]:
    """The case-study vehicle's detail in each case, keyed by case name."""
    study = data.study
    out = {}
    for case in study.cases:
        vehicle = study.vehicle_for(case)
        design = default_design(vehicle, vehicle.case_study.topology)
        batch = DesignBatch.from_designs([design])
        out[case.name] = simulate_details(vehicle, batch, ["case study"], cycle)["case study"]
    return out
