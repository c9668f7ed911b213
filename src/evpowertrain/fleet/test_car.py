"""A vehicle from one configuration of EPA's test car list (`fleet/epa.py`), by written rules,
and the fleet-wide parameters that the validation fits (docs/validation.md, "From a row to a
vehicle").

Rules:
1. Test mass: the Equivalent Test Weight, exactly (kerb mass = test mass, no payload; the
   design simulated is the vehicle's own case study, so eq. (22)-(23) give that mass back).
2. Road load: EPA's target coast-down curve, less the drag of the car's machines spinning at
   no torque. A coast-down is run with the machines turning, so their no-load loss is in
   the curve, and the engine counts the machines' losses again; `machine_drag_curve` fits the
   drag force, loss(speed, 0) / v, with A + B v + C v^2 between 10 and 130 km/h.
3. Topology: front-wheel drive is SM-SA, rear-wheel drive none/central, all-wheel drive
   DM-DA with the rated power split `AWD_FRONT_SHARE` = 0.5 front, 0.5 rear.
4. Machines: the measured-anchored LEAF map (`MACHINE_MAP`) scaled to each machine's share of
   the rated power, with its losses x (P / P_map)^(beta - 1): the size law of machine losses,
   beta being a fleet parameter (beta = 1: losses in proportion to the rating, as the paper
   scales; beta < 1: a larger machine loses less per kW, as geometrically similar machines do).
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

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from evpowertrain.errors import EvptError, read_json
from evpowertrain.model.motor_map import load_motor_map, machine_loss_w
from evpowertrain.model.vehicle import Vehicle, load_vehicle, validation_error

MACHINE_MAP = "leaf_em57"
WHEEL_RADIUS_M = 0.33
AWD_FRONT_SHARE = 0.5
CELLS_SERIES, CELLS_PARALLEL = 96, 6
#: Road speeds (km/h) over which the machines' no-load drag is fitted (rule 2).
DRAG_FIT_KMH = (10.0, 130.0)
RAD_S_PER_RPM = 2.0 * math.pi / 60.0
MPS_PER_MPH = 0.44704
TOPOLOGY = {"front": "SM-SA", "rear": "none/central", "all": "DM-DA"}


class FleetParameters(BaseModel):
    """The fleet-wide parameters of the validation (at most three, none per vehicle)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)

    charger_efficiency: float = Field(gt=0.5, le=1.0, description="wall to cells")
    auxiliary_power_w: float = Field(ge=0.0, le=3000.0, description="constant, during the test")
    loss_size_exponent: float = Field(ge=0.2, le=1.5, description="beta of rule 4")

    def as_array(self) -> np.ndarray:
        return np.array([self.charger_efficiency, self.auxiliary_power_w, self.loss_size_exponent])

    @classmethod
    def from_array(cls, x: np.ndarray) -> FleetParameters:
        return cls(
            charger_efficiency=float(x[0]),
            auxiliary_power_w=float(x[1]),
            loss_size_exponent=float(x[2]),
        )


#: Where the fit starts: 0.88 wall to cells, 300 W, beta = 0.75 (losses ~ P^(3/4)).
START = FleetParameters(charger_efficiency=0.88, auxiliary_power_w=300.0, loss_size_exponent=0.75)
#: The fit's bounds, in the order of `FleetParameters.as_array`.
BOUNDS = ((0.6, 0.0, 0.2), (1.0, 2000.0, 1.5))


def read_parameters(path: str | Path) -> FleetParameters:
    """Fleet parameters from a `parameters.json` that `evpt study validation` wrote."""
    path = Path(path)
    raw = read_json(path, "fleet parameters")
    values = raw.get("parameters", raw) if isinstance(raw, dict) else raw
    try:
        return FleetParameters.model_validate(values)
    except ValidationError as exc:
        raise validation_error(exc, f"fleet parameters {path.name}", FleetParameters) from None


def parameters_json(parameters: FleetParameters, fitted_on: str, fit: dict) -> str:
    """The text of `parameters.json`: the parameters, the file they were fitted on and how."""
    doc = {"parameters": parameters.model_dump(), "fitted_on": fitted_on, "fit": fit}
    return json.dumps(doc, indent=2) + "\n"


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


def machine_drag_curve(vehicle: Vehicle) -> tuple[float, float, float]:
    """Rule 2: the drag force (N) at the wheels of the vehicle's case-study machines spinning
    at no torque, fitted as A + B v + C v^2 (N, N s/m, N s^2/m^2) over `DRAG_FIT_KMH`."""
    cs = vehicle.case_study
    motor_map = vehicle.central_map
    machines = 2 if cs.topology == "DM-DA" else 1
    peak_nm = motor_map.peak_torque_nm * (cs.machine_kw / machines) / motor_map.rated_power_kw
    speed = np.linspace(*DRAG_FIT_KMH, 61) / 3.6
    omega = speed / vehicle.body.wheel_radius_m * cs.gear_ratio
    loss_w = np.array(
        [
            machines * machine_loss_w(motor_map.loss, 0.0, w, peak_nm, motor_map.max_speed_rad_s)
            for w in omega
        ]
    )
    c, b, a = np.polyfit(speed, loss_w / speed, 2)
    return float(a), float(b), float(c)


def vehicle_from_test_car(
    car: pd.Series,
    parameters: FleetParameters,
    base: Vehicle | None = None,
    correct_drag: bool = True,
) -> Vehicle:
    """The vehicle of one configuration (a row of `TestCarList.configurations`), by the rules
    of this module, with the fleet `parameters`; `base` (default: the LEAF baseline) gives
    the cells, gearbox efficiency and simulation settings. `correct_drag` False keeps EPA's
    curve whole (rule 2 off)."""
    base = base or load_vehicle()
    ratio, _ = gear_ratio(car)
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
    }
    name = f"{car['make']} {car['model']} ({car['test_vehicle_id']}, {car['configuration']})"
    raw = base.model_copy(update={"name": name}).with_changes(**sections)
    if not correct_drag:
        return raw
    a, b, c = machine_drag_curve(raw)
    road = {
        "a_n": max(target["a_n"] - a, 0.0),
        "b_n_per_mps": target["b_n_per_mps"] - b,
        "c_n_per_mps2": max(target["c_n_per_mps2"] - c, 0.0),
    }
    return raw.with_changes(body={"coast_down": road})
