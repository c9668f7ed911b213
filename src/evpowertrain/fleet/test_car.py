"""A vehicle from one configuration of EPA's test car list (`fleet/epa.py`), by written rules,
and the fleet-wide parameters that the validation fits (docs/validation.md, "From a row to a
vehicle").

Rules:
1. Test mass: the Equivalent Test Weight, exactly (kerb mass = test mass, no payload; the
   design simulated is the vehicle's own case study, so eq. (22)-(23) give that mass back).
2. Road load: EPA's target coast-down curve, less the drag of the car's machines turning at
   no torque. A coast-down is run with the machines turning, so their shaft drag (iron and
   mechanical loss, the map's `no_load_drag_w`) is in the curve, and the engine charges the
   machines' whole loss again; `corrected_road_load` takes the drag force off the curve and
   refits A + B v + C v^2 between 10 and 130 km/h, never leaving less than half the force.
3. Topology: front-wheel drive is SM-SA, rear-wheel drive none/central, all-wheel drive
   DM-DA with the rated power split `AWD_FRONT_SHARE` = 0.5 front, 0.5 rear.
4. Machines: the measured-anchored LEAF map (`MACHINE_MAP`) scaled along torque to each
   machine's share of the rated power (its speed range kept, unless `top_speed_kmh` is
   given), with its losses x (P / P_map)^(beta - 1): the size law of machine losses, beta
   being a fleet parameter (beta = 1: losses in proportion to the rating, as the paper
   scales; beta < 1: a larger machine loses less per kW, as geometrically similar machines
   do).
5. Gear: the N/V ratio gives the machine's speed per road speed, so the ratio is
   N/V x (2 pi / 60) / 0.44704 x r for the generic `WHEEL_RADIUS_M` (only ratio / r
   matters to the engine); without a usable N/V, the axle ratio. EPA's 1.00 axle ratios
   (Tesla, two-speed boxes) are never used as a ratio; the reader sets them to NaN.
6. Battery: a generic pack of the LEAF's cells, `CELLS_SERIES` x `CELLS_PARALLEL` (96 x 6,
   70.5 kWh at 3.7 V nominal): the tests' energies barely depend on the pack's size.
7. Fleet parameters (`FleetParameters`): charger efficiency (wall to cells), auxiliary power
   and beta. Everything else is the LEAF baseline's (gearbox efficiency 0.97, cells, the
   simulation settings).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pandas as pd

from evpowertrain.errors import EvptError
from evpowertrain.fleet.parameters import FleetParameters
from evpowertrain.model.motor_map import load_motor_map, machine_loss_w
from evpowertrain.model.vehicle import Vehicle, load_vehicle

MACHINE_MAP = "leaf_em57"
WHEEL_RADIUS_M = 0.33
AWD_FRONT_SHARE = 0.5
CELLS_SERIES, CELLS_PARALLEL = 96, 6
#: Road speeds (km/h) over which the machines' no-load drag is fitted (rule 2).
DRAG_FIT_KMH = (10.0, 130.0)
RAD_S_PER_RPM = 2.0 * math.pi / 60.0
MPS_PER_MPH = 0.44704
TOPOLOGY = {"front": "SM-SA", "rear": "none/central", "all": "DM-DA"}
#: Rule 2 never takes off more than leaves this share of the coast-down force.
MIN_ROAD_LOAD_SHARE = 0.5


def gear_ratio(car: pd.Series) -> tuple[float, str]:
    """Rule 5: the gear ratio for `WHEEL_RADIUS_M`, and how it was found."""
    nv = float(car["machine_rpm_per_mph"])
    if math.isfinite(nv):
        ratio = nv * RAD_S_PER_RPM / MPS_PER_MPH * WHEEL_RADIUS_M
        return ratio, f"N/V {nv:g} rpm/mph"
    ratio = float(car["axle_ratio"])
    if not (math.isfinite(ratio) and ratio > 1.0):
        raise EvptError(f"{car['config_id']}: no usable gear ratio (no N/V, axle ratio {ratio})")
    return ratio, f"axle ratio {ratio:g}"


def machine_kw(car: pd.Series) -> float:
    """Each machine's rating (kW): the rated power, split by rule 3 for all-wheel drive."""
    total = float(car["rated_power_kw"])
    return total * AWD_FRONT_SHARE if car["drive"] == "all" else total


def machine_drag_n(vehicle: Vehicle, speed_mps: np.ndarray) -> np.ndarray:
    """Rule 2: the drag force (N) at the wheels of the vehicle's case-study machines turning at
    no torque, at each road speed: the shaft part of their no-load loss (iron and mechanical,
    the map's `no_load_drag_w`) over the speed; a map without it gives its whole loss at zero
    torque."""
    cs = vehicle.case_study
    motor_map = vehicle.central_map
    machines = 2 if cs.topology == "DM-DA" else 1
    per_machine_kw = cs.machine_kw / machines
    omega = np.asarray(speed_mps, dtype=float) / vehicle.body.wheel_radius_m * cs.gear_ratio
    drag_w = motor_map.no_load_drag_w(omega, per_machine_kw)
    if drag_w is None:
        peak_nm = motor_map.scaled(per_machine_kw).peak_torque_nm
        drag_w = np.array(
            [
                machine_loss_w(motor_map.loss, 0.0, w, peak_nm, motor_map.max_speed_rad_s)
                for w in omega
            ]
        )
    return machines * drag_w / np.asarray(speed_mps, dtype=float)


def corrected_road_load(vehicle: Vehicle) -> tuple[dict[str, float], float]:
    """Rule 2: the vehicle's coast-down curve less its machines' drag, refitted as
    A + B v + C v^2 over `DRAG_FIT_KMH`; and the share of the drag taken off (1, unless the
    whole drag would leave less than `MIN_ROAD_LOAD_SHARE` of the curve at some fitted speed,
    or a curve negative below 250 km/h: then the largest share that does not)."""
    cd = vehicle.body.coast_down
    if cd is None:
        raise EvptError(f"{vehicle.name}: rule 2 needs a vehicle whose road load is a coast-down")
    speed = np.linspace(*DRAG_FIT_KMH, 61) / 3.6
    target = cd.a_n + cd.b_n_per_mps * speed + cd.c_n_per_mps2 * speed**2
    drag = machine_drag_n(vehicle, speed)
    share = float(min(1.0, np.min((1.0 - MIN_ROAD_LOAD_SHARE) * target / drag)))
    check = np.linspace(0.0, 250.0, 251) / 3.6
    for _ in range(60):  # 0.9^60 = 0.0018 of the drag: then none of it
        c, b, a = np.polyfit(speed, target - share * drag, 2)
        if a >= 0.0 and c >= 0.0 and np.all(a + b * check + c * check**2 >= 0.0):
            return {"a_n": float(a), "b_n_per_mps": float(b), "c_n_per_mps2": float(c)}, share
        share *= 0.9
    return cd.model_dump(), 0.0


@dataclass(frozen=True)
class BuildRules:
    """The rules that can be switched: rule 2's drag correction (`correct_drag`), rule 4's
    alternative speed range (`top_speed_kmh`: the machines reach their maximum speed at that
    road speed; None: the map's own), and regeneration fading out below
    `regen_full_speed_kmh` (`simulation.regen_full_speed_kmh`; 0: down to standstill)."""

    correct_drag: bool = True
    top_speed_kmh: float | None = None
    regen_full_speed_kmh: float = 0.0

    def describe(self) -> list[str]:
        """Sentences for a report: how these rules differ from the defaults."""
        lines = []
        if not self.correct_drag:
            lines.append("The machines' drag is left in the coast-down curves (rule 2 off).")
        if self.top_speed_kmh is not None:
            lines.append(
                "The machine map is stretched along speed so that every car's machines reach "
                f"their maximum speed at {self.top_speed_kmh:g} km/h."
            )
        if self.regen_full_speed_kmh > 0.0:
            lines.append(
                f"Regeneration fades out below {self.regen_full_speed_kmh:g} km/h, the friction "
                "brakes taking the rest."
            )
        return lines


#: The rules as docs/validation.md states them.
DEFAULT_RULES = BuildRules()


class TestCarVehicle(NamedTuple):
    """A vehicle built from a test car, with how two of its rules came out."""

    vehicle: Vehicle
    gear_rule: str  # where the gear ratio came from (rule 5)
    drag_share: float  # the share of the machines' drag taken off the curve (rule 2; 0: off)


def vehicle_from_test_car(
    car: pd.Series,
    parameters: FleetParameters,
    rules: BuildRules = DEFAULT_RULES,
    base: Vehicle | None = None,
) -> Vehicle:
    """`build_vehicle(...).vehicle`."""
    return build_vehicle(car, parameters, rules, base).vehicle


def build_vehicle(
    car: pd.Series,
    parameters: FleetParameters,
    rules: BuildRules = DEFAULT_RULES,
    base: Vehicle | None = None,
) -> TestCarVehicle:
    """The vehicle of one configuration (a row of `TestCarList.configurations`), by the rules
    of this module (`rules` for those that can be switched), with the fleet `parameters`;
    `base` (default: the LEAF baseline) gives the cells, gearbox efficiency and simulation
    settings."""
    base = base or load_vehicle()
    ratio, gear_rule = gear_ratio(car)
    per_machine_kw = machine_kw(car)
    target = {
        "a_n": float(car["coast_down_a_n"]),
        "b_n_per_mps": float(car["coast_down_b_n_per_mps"]),
        "c_n_per_mps2": float(car["coast_down_c_n_per_mps2"]),
    }
    beta = parameters.loss_size_exponent
    sections = {
        "body": {
            "kerb_mass_kg": float(car["test_mass_kg"]),
            "payload_kg": 0.0,
            "rolling_resistance": None,
            "drag_coefficient": None,
            "frontal_area_m2": None,
            "coast_down": target,
            "wheel_radius_m": WHEEL_RADIUS_M,
            "auxiliary_power_w": parameters.auxiliary_power_w,
        },
        "machine": {
            "map_file": MACHINE_MAP,
            "max_speed_rpm": (
                None
                if rules.top_speed_kmh is None
                else rules.top_speed_kmh / 3.6 / WHEEL_RADIUS_M * ratio / RAD_S_PER_RPM
            ),
            "loss_factor": (per_machine_kw / load_motor_map(MACHINE_MAP).rated_power_kw)
            ** (beta - 1.0),
        },
        "case_study": {
            "topology": TOPOLOGY[car["drive"]],
            "machine_kw": float(car["rated_power_kw"]),
            "gear_ratio": ratio,
            "cells_series": CELLS_SERIES,
            "cells_parallel": float(CELLS_PARALLEL),
        },
        "charging": {"efficiency": parameters.charger_efficiency},
        "simulation": {"regen_full_speed_kmh": rules.regen_full_speed_kmh},
    }
    name = f"{car['make']} {car['model']} ({car['test_vehicle_id']}, {car['configuration']})"
    raw = base.model_copy(update={"name": name}).with_changes(**sections)
    if not rules.correct_drag:
        return TestCarVehicle(raw, gear_rule, 0.0)
    road, share = corrected_road_load(raw)
    return TestCarVehicle(raw.with_changes(body={"coast_down": road}), gear_rule, share)
