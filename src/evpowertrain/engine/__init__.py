"""The batch engine: many designs over one cycle, compiled with numba.

`run_cycle(inputs, cycle)` is a pure function of arrays: `EngineInputs` holds only numpy arrays
and numbers (picklable, no global state), so a population, a sweep chunk or a Dask task can hand
it any number of designs. Designs run in parallel over the machine's cores.

Each design is simulated backward-facing (the vehicle follows the cycle exactly) step by step:
road load, eq. (1)-(3); gearbox, eq. (4)-(5); machines from their maps, eq. (6)-(7); the
traction torque split, eq. (16)-(20), and braking split, eq. (21); battery, eq. (8)-(13). A
step that the design cannot follow marks it infeasible with the reason and the step, and the
simulation goes on with the limit applied so that the size of the shortfall is known.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit, prange

from evpowertrain.model.battery import (
    pack_ocv_uniform_v,
    power_discriminant,
    soc_after,
    terminal_current_a,
)
from evpowertrain.model.cycles import Cycle
from evpowertrain.model.gearbox import (
    machine_speed_rad_s,
    machine_torque_nm,
    wheel_torque_from_machine_nm,
)
from evpowertrain.model.motor_map import envelope_torque_nm, loss_in_cell_w, speed_cell
from evpowertrain.model.road_load import road_load_on_slope_n, wheel_speed_rad_s, wheel_torque_nm
from evpowertrain.model.torque_split import axle_capacity_nm, best_front_share

# Status codes (first failure of a design on a cycle).
OK, TORQUE, SPEED, BATTERY_POWER, DEPLETED, OVERCHARGED, AXLES_TORQUE = range(7)
STATUS_NAMES = (
    "ok",
    "torque",
    "speed",
    "battery power",
    "depleted",
    "overcharged",
    "torque of both axles",
)

# Columns of the per-design result of `run_cycle` (energies in J).
RESULT_COLUMNS = (
    "cells_j",
    "terminal_j",
    "kinetic_j",
    "potential_j",
    "rolling_j",
    "aero_j",
    "gearbox_j",
    "machine_j",
    "battery_j",
    "friction_j",
    "auxiliary_j",
    "soc_end",
    "violation",
    "fail_value",
    "fail_limit",
)
(
    E_CELLS,
    E_TERMINAL,
    E_KINETIC,
    E_POTENTIAL,
    E_ROLLING,
    E_AERO,
    E_GEARBOX,
    E_MACHINE,
    E_BATTERY,
    E_FRICTION,
    E_AUX,
    SOC_END,
    VIOLATION,
    FAIL_VALUE,
    FAIL_LIMIT,
) = range(15)

# Columns of a single-design trace (per step; axle 0 = front, 1 = rear).
TRACE_COLUMNS = (
    "force_n",
    "wheel_torque_nm",
    "wheel_power_w",
    "front_machine_speed_rad_s",
    "front_machine_torque_nm",
    "front_machine_loss_w",
    "front_electric_power_w",
    "front_gearbox_loss_w",
    "front_friction_brake_w",
    "rear_machine_speed_rad_s",
    "rear_machine_torque_nm",
    "rear_machine_loss_w",
    "rear_electric_power_w",
    "rear_gearbox_loss_w",
    "rear_friction_brake_w",
    "front_share",
    "battery_power_w",
    "battery_current_a",
    "ocv_v",
    "terminal_v",
    "soc",
    "battery_loss_w",
    "status",
)
_AXLE_TRACE = 3  # first front-axle column; the rear axle's start 6 later
_T_SHARE = 15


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

    def subset(self, designs) -> EngineInputs:
        """The same inputs for some designs only (an index array or list)."""
        idx = np.asarray(designs)
        return replace(
            self, **{f: np.ascontiguousarray(getattr(self, f)[idx]) for f in PER_DESIGN_FIELDS}
        )

    def _args(self) -> tuple:
        return (
            self.mass_kg,
            self.crr,
            self.cda_m2,
            self.wheel_radius_m,
            self.auxiliary_w,
            self.air_density,
            self.gravity,
            self.machines,
            self.gear_ratio,
            self.gear_efficiency,
            self.peak_torque_nm,
            self.max_speed_rad_s,
            self.map_id,
            self.brake_front_share,
            self.loss_maps,
            self.envelope_motoring,
            self.envelope_generating,
            self.cells_series,
            self.capacity_c,
            self.resistance_ohm,
            self.initial_soc,
            self.ocv_table,
            self.split_steps,
            self.split_refine,
        )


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


@dataclass(frozen=True, eq=False)
class CycleRun:
    """Result of `run_cycle`: `values` (n, len(RESULT_COLUMNS)), `status` (n,) and the first
    failing step `fail_step` (n,), -1 where none."""

    cycle: Cycle
    values: np.ndarray
    status: np.ndarray
    fail_step: np.ndarray

    def column(self, name: str) -> np.ndarray:
        return self.values[:, RESULT_COLUMNS.index(name)]


def _cycle_args(cycle: Cycle) -> tuple:
    v_mean, accel, dt, grade = cycle.steps()
    v_peak = np.maximum(cycle.speed_mps[1:], cycle.speed_mps[:-1])
    theta = np.arctan(grade)
    return (
        np.ascontiguousarray(v_mean),
        np.ascontiguousarray(accel),
        np.ascontiguousarray(dt),
        np.cos(theta),
        np.sin(theta),
        v_peak,
    )


def run_cycle(inputs: EngineInputs, cycle: Cycle) -> CycleRun:
    """Simulate every design of `inputs` over `cycle`."""
    n = len(inputs)
    values = np.zeros((n, len(RESULT_COLUMNS)))
    status = np.zeros(n, dtype=np.int64)
    fail_step = np.full(n, -1, dtype=np.int64)
    _simulate_batch(*inputs._args(), *_cycle_args(cycle), values, status, fail_step)
    return CycleRun(cycle, values, status, fail_step)


def trace_cycle(inputs: EngineInputs, design: int, cycle: Cycle) -> tuple[np.ndarray, CycleRun]:
    """Simulate one design with a full per-step trace (steps x len(TRACE_COLUMNS))."""
    one = inputs.subset([design])
    trace = np.zeros((cycle.time_s.size - 1, len(TRACE_COLUMNS)))
    values = np.zeros((1, len(RESULT_COLUMNS)))
    status = np.zeros(1, dtype=np.int64)
    fail_step = np.full(1, -1, dtype=np.int64)
    v_max = float(cycle.speed_mps.max())
    _simulate_design(0, *one._args(), *_cycle_args(cycle), v_max, values, status, fail_step, trace)
    return trace, CycleRun(cycle, values, status, fail_step)


def accel_time(inputs: EngineInputs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (30) for every design: (time to the target speed s, status, speed reached m/s).

    Status is OK, or SPEED / TORQUE where the target cannot be reached (time is inf).
    """
    n = len(inputs)
    time_s = np.zeros(n)
    status = np.zeros(n, dtype=np.int64)
    reached = np.zeros(n)
    _accel_batch(
        inputs.mass_kg,
        inputs.crr,
        inputs.cda_m2,
        inputs.wheel_radius_m,
        inputs.air_density,
        inputs.gravity,
        inputs.machines,
        inputs.gear_ratio,
        inputs.gear_efficiency,
        inputs.peak_torque_nm,
        inputs.max_speed_rad_s,
        inputs.map_id,
        inputs.envelope_motoring,
        inputs.accel_target_mps,
        inputs.accel_steps,
        time_s,
        status,
        reached,
    )
    return time_s, status, reached


@njit(cache=True)
def _overspeed(speed_rad_s, max_speed_rad_s):
    """A machine speed above its limit (by more than rounding)."""
    return speed_rad_s > max_speed_rad_s * (1.0 + 1e-12)


@njit(cache=True)
def _fail(d, k, code, value, limit, status, fail_step, values):
    """Record the first failure of design d (at step k) and track the largest violation."""
    excess = (value - limit) / limit if limit > 0.0 else 1.0
    if status[d] == OK:
        status[d] = code
        fail_step[d] = k
        values[d, FAIL_VALUE] = value
        values[d, FAIL_LIMIT] = limit
    if excess > values[d, VIOLATION]:
        values[d, VIOLATION] = excess
    return code


@njit(parallel=True, cache=True, error_model="numpy")
def _simulate_batch(
    mass,
    crr,
    cda,
    radius,
    aux,
    rho,
    g,
    machines,
    ratio,
    eta,
    t_peak,
    w_max,
    map_id,
    brake_share,
    loss_maps,
    env_mot,
    env_gen,
    n_series,
    capacity,
    r_pack,
    soc0,
    ocv_table,
    split_steps,
    split_refine,
    v_mean,
    accel,
    dt,
    cos_t,
    sin_t,
    v_peak,
    values,
    status,
    fail_step,
):
    trace = np.zeros((0, len(TRACE_COLUMNS)))
    v_max = v_peak.max() if v_peak.size else 0.0
    for d in prange(mass.shape[0]):
        _simulate_design(
            d,
            mass,
            crr,
            cda,
            radius,
            aux,
            rho,
            g,
            machines,
            ratio,
            eta,
            t_peak,
            w_max,
            map_id,
            brake_share,
            loss_maps,
            env_mot,
            env_gen,
            n_series,
            capacity,
            r_pack,
            soc0,
            ocv_table,
            split_steps,
            split_refine,
            v_mean,
            accel,
            dt,
            cos_t,
            sin_t,
            v_peak,
            v_max,
            values,
            status,
            fail_step,
            trace,
        )


@njit(cache=True, error_model="numpy")
def _simulate_design(
    d,
    mass,
    crr,
    cda,
    radius,
    aux,
    rho,
    g,
    machines,
    ratio,
    eta,
    t_peak,
    w_max,
    map_id,
    brake_share,
    loss_maps,
    env_mot,
    env_gen,
    n_series,
    capacity,
    r_pack,
    soc0,
    ocv_table,
    split_steps,
    split_refine,
    v_mean,
    accel,
    dt,
    cos_t,
    sin_t,
    v_peak,
    v_max,
    values,
    status,
    fail_step,
    trace,
):
    """One design over one cycle; fills values[d], status[d], fail_step[d] (and `trace` if it
    has rows)."""
    m = mass[d]
    r = radius[d]
    record = trace.shape[0] > 0
    n_f, n_r = machines[d, 0], machines[d, 1]
    g_f, g_r = ratio[d, 0], ratio[d, 1]
    e_f, e_r = eta[d, 0], eta[d, 1]
    tp_f, tp_r = t_peak[d, 0], t_peak[d, 1]
    wm_f, wm_r = w_max[d, 0], w_max[d, 1]
    loss_f, loss_r = loss_maps[map_id[d, 0]], loss_maps[map_id[d, 1]]
    mot_f, mot_r = env_mot[map_id[d, 0]], env_mot[map_id[d, 1]]
    gen_f, gen_r = env_gen[map_id[d, 0]], env_gen[map_id[d, 1]]
    driven_f = n_f > 0
    driven_r = n_r > 0
    both = driven_f and driven_r
    soc = soc0[d]
    cells_series, r_bat, charge = n_series[d], r_pack[d], capacity[d]
    aux_w = aux[d]
    # Energy accumulators (J), kept local and stored once at the end.
    e_kinetic = e_potential = e_rolling = e_aero = 0.0
    e_gear = e_machine = e_friction = e_cells = e_terminal = e_battery = e_aux = 0.0
    axle_torque = np.zeros(2)
    # At a standstill (no speed, no acceleration) the machines give no torque at no speed:
    # their input is the loss map's value there, the same at every such step.
    standstill_w = 0.0
    if driven_f:
        standstill_w += n_f * loss_in_cell_w(loss_f, 0, 0.0, 0.0, tp_f, wm_f)
    if driven_r:
        standstill_w += n_r * loss_in_cell_w(loss_r, 0, 0.0, 0.0, tp_r, wm_r)
    # Only a design whose machines exceed their speed limit somewhere needs the per-step check.
    w_top = wheel_speed_rad_s(v_max, r)
    may_overspeed = (driven_f and _overspeed(w_top * g_f, wm_f)) or (
        driven_r and _overspeed(w_top * g_r, wm_r)
    )
    for k in range(v_mean.shape[0]):
        step = dt[k]
        step_code = OK  # the last failure found at this step (for the trace)
        if v_mean[k] <= 0.0 and accel[k] == 0.0 and not record:
            electric = standstill_w
            e_machine += standstill_w * step
        else:
            v = v_mean[k]
            rolling, aero, climb = road_load_on_slope_n(
                m, v, cos_t[k], sin_t[k], crr[d], cda[d], rho, g
            )
            if v <= 0.0:
                rolling = aero = climb = 0.0
            inertia = m * accel[k]
            force = inertia + rolling + aero + climb  # eq. (3), with grade
            e_kinetic += inertia * v * step
            e_potential += climb * v * step
            e_rolling += rolling * v * step
            e_aero += aero * v * step
            w_wheel = wheel_speed_rad_s(v, r)  # eq. (1)
            t_wheel = wheel_torque_nm(force, r)  # eq. (2)
            if may_overspeed:  # eq. (4) at the step's top speed
                w_peak = wheel_speed_rad_s(v_peak[k], r)
                if driven_f and _overspeed(w_peak * g_f, wm_f):
                    step_code = _fail(d, k, SPEED, w_peak * g_f, wm_f, status, fail_step, values)
                if driven_r and _overspeed(w_peak * g_r, wm_r):
                    step_code = _fail(d, k, SPEED, w_peak * g_r, wm_r, status, fail_step, values)

            # Wheel torque of each axle.
            share = 1.0 if driven_f else 0.0
            if t_wheel > 0.0 and both:
                cap_f = axle_capacity_nm(w_wheel, n_f, g_f, e_f, tp_f, wm_f, mot_f)
                cap_r = axle_capacity_nm(w_wheel, n_r, g_r, e_r, tp_r, wm_r, mot_r)
                share, _, feasible = best_front_share(
                    t_wheel,
                    w_wheel,
                    cap_f,
                    cap_r,
                    split_steps,
                    split_refine,
                    n_f,
                    g_f,
                    e_f,
                    tp_f,
                    wm_f,
                    loss_f,
                    n_r,
                    g_r,
                    e_r,
                    tp_r,
                    wm_r,
                    loss_r,
                )  # eq. (20)
                if not feasible:
                    step_code = _fail(
                        d, k, AXLES_TORQUE, t_wheel, cap_f + cap_r, status, fail_step, values
                    )
            elif t_wheel < 0.0 and both:
                share = brake_share[d]  # eq. (21)
            axle_torque[0] = share * t_wheel
            axle_torque[1] = (1.0 - share) * t_wheel

            electric = 0.0
            for a in range(2):
                n = n_f if a == 0 else n_r
                tw = axle_torque[a]
                if n == 0:
                    if tw < 0.0:
                        e_friction += -tw * w_wheel * step
                    continue
                loss_map = loss_f if a == 0 else loss_r
                peak_t = tp_f if a == 0 else tp_r
                limit_w = wm_f if a == 0 else wm_r
                gear = g_f if a == 0 else g_r
                eff = e_f if a == 0 else e_r
                speed = machine_speed_rad_s(w_wheel, gear)  # eq. (4)
                row, frac = speed_cell(loss_map, min(speed, limit_w), limit_w)
                torque = machine_torque_nm(tw / n, gear, eff)  # eq. (5)
                friction = 0.0
                if tw >= 0.0:
                    limit = envelope_torque_nm(mot_f if a == 0 else mot_r, speed, peak_t, limit_w)
                    if torque > limit * (1.0 + 1e-9):
                        step_code = _fail(d, k, TORQUE, torque, limit, status, fail_step, values)
                        torque = limit
                    loss = n * loss_in_cell_w(loss_map, row, frac, torque, peak_t, limit_w)
                else:
                    limit = envelope_torque_nm(gen_f if a == 0 else gen_r, speed, peak_t, limit_w)
                    torque = max(torque, limit)  # the rest goes to the friction brakes
                    loss = n * loss_in_cell_w(loss_map, row, frac, torque, peak_t, limit_w)
                    if n * torque * speed + loss > 0.0:  # draws power while braking: would
                        idle = n * loss_in_cell_w(loss_map, row, frac, 0.0, peak_t, limit_w)
                        if n * torque * speed + loss > idle:  # spinning idle cost less?
                            torque = 0.0
                            loss = idle
                    # Braking torque the machines do not take (>= 0 up to rounding, clamped).
                    friction = max(
                        0.0,
                        (wheel_torque_from_machine_nm(n * torque, gear, eff) - tw) * w_wheel,
                    )
                shaft = n * torque * speed
                wheel = wheel_torque_from_machine_nm(n * torque, gear, eff) * w_wheel
                gear_loss = shaft - wheel
                power = shaft + loss  # eq. (6)
                electric += power
                e_machine += loss * step
                e_gear += gear_loss * step
                e_friction += friction * step
                if record:
                    c = _AXLE_TRACE + 6 * a
                    trace[k, c] = speed
                    trace[k, c + 1] = torque
                    trace[k, c + 2] = loss
                    trace[k, c + 3] = power
                    trace[k, c + 4] = gear_loss
                    trace[k, c + 5] = friction

        # Battery, eq. (8)-(13).
        p_bat = electric + aux_w
        ocv = pack_ocv_uniform_v(soc, ocv_table, cells_series)
        disc = power_discriminant(p_bat, ocv, r_bat)
        if disc < 0.0:
            step_code = _fail(
                d, k, BATTERY_POWER, p_bat, ocv * ocv / (4.0 * r_bat), status, fail_step, values
            )
            p_bat = ocv * ocv / (4.0 * r_bat)
        current = terminal_current_a(p_bat, ocv, r_bat)
        e_cells += ocv * current * step
        e_terminal += p_bat * step
        e_battery += current * current * r_bat * step
        e_aux += aux_w * step
        soc = soc_after(soc, current, step, charge)
        if soc < 0.0:
            step_code = _fail(d, k, DEPLETED, -soc, 0.0, status, fail_step, values)
        elif soc > 1.0:
            step_code = _fail(d, k, OVERCHARGED, soc, 1.0, status, fail_step, values)
        if record:
            trace[k, 0] = force
            trace[k, 1] = t_wheel
            trace[k, 2] = force * v
            trace[k, _T_SHARE] = share
            trace[k, 16] = p_bat
            trace[k, 17] = current
            trace[k, 18] = ocv
            trace[k, 19] = ocv - current * r_bat
            trace[k, 20] = soc
            trace[k, 21] = current * current * r_bat
            trace[k, 22] = step_code
    values[d, E_CELLS] = e_cells
    values[d, E_TERMINAL] = e_terminal
    values[d, E_KINETIC] = e_kinetic
    values[d, E_POTENTIAL] = e_potential
    values[d, E_ROLLING] = e_rolling
    values[d, E_AERO] = e_aero
    values[d, E_GEARBOX] = e_gear
    values[d, E_MACHINE] = e_machine
    values[d, E_BATTERY] = e_battery
    values[d, E_FRICTION] = e_friction
    values[d, E_AUX] = e_aux
    values[d, SOC_END] = soc


@njit(parallel=True, cache=True)
def _accel_batch(
    mass,
    crr,
    cda,
    radius,
    rho,
    g,
    machines,
    ratio,
    eta,
    t_peak,
    w_max,
    map_id,
    env_mot,
    target,
    steps,
    time_s,
    status,
    reached,
):
    """Eq. (27)-(30): T = integral from 0 to V of M / f_w(v) dv, trapezoid rule over `steps`
    intervals, with f_w the machines' envelope at the wheels less rolling and air drag."""
    for d in prange(mass.shape[0]):
        total = 0.0
        previous = 0.0
        status[d] = OK
        for i in range(steps + 1):
            v = target * i / steps
            w_wheel = v / radius[d]
            force = -(mass[d] * g * crr[d] + 0.5 * rho * cda[d] * v * v)
            for a in range(2):
                if machines[d, a] > 0:
                    if _overspeed(w_wheel * ratio[d, a], w_max[d, a]):
                        status[d] = SPEED
                    force += (
                        axle_capacity_nm(
                            w_wheel,
                            machines[d, a],
                            ratio[d, a],
                            eta[d, a],
                            t_peak[d, a],
                            w_max[d, a],
                            env_mot[map_id[d, a]],
                        )
                        / radius[d]
                    )
            if status[d] == OK and force <= 0.0:
                status[d] = TORQUE
            if status[d] != OK:
                time_s[d] = math.inf
                reached[d] = v
                break
            integrand = mass[d] / force  # eq. (28)
            if i > 0:
                total += 0.5 * (integrand + previous) * (target / steps)
            previous = integrand
        if status[d] == OK:
            time_s[d] = total
            reached[d] = target
