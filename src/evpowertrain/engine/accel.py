"""The 0-100 km/h run, eq. (27)-(30): T = integral from 0 to V of M / f_w(v) dv; where adhesion
is on, f_w is what the tyres transmit (model/adhesion.py).

Two kernels compute the same results: "block" (accel_block.py, the default: blocks of designs
side by side, in the CPU's vector units) and "reference" (here: one design at a time, the form
the equations are written in). The tests hold them to each other."""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from evpowertrain.engine.accel_block import accel_blocks
from evpowertrain.engine.columns import ADHESION, OK, SPEED, TORQUE
from evpowertrain.engine.cycle_kernel import overspeed
from evpowertrain.engine.inputs import EngineInputs
from evpowertrain.engine.records import accel_outputs, axle_machines, pack
from evpowertrain.errors import invalid
from evpowertrain.model.adhesion import traction_net_force_n
from evpowertrain.model.torque_split import axle_capacity_nm

KERNELS = ("block", "reference")


def accel_time(
    inputs: EngineInputs, kernel: str = "block"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (30) for every design with `kernel` (one of `KERNELS`): (time to the target speed
    s, status, speed reached m/s).

    Status is OK, or SPEED / TORQUE / ADHESION where the target cannot be reached (time is
    inf).
    """
    if kernel not in KERNELS:
        raise invalid("kernel", kernel, " or ".join(repr(k) for k in KERNELS))
    out = accel_outputs(len(inputs))
    records = pack(inputs)
    run = accel_blocks if kernel == "block" else accel_batch
    run(records.designs, records.maps, records.accel, out)
    return out.time_s, out.status, out.reached_mps


@njit(parallel=True, cache=True)
def accel_batch(designs, maps, accel, out):
    """Eq. (30) for every design, in parallel; fills `out`."""
    for d in prange(designs.mass_kg.shape[0]):
        accel_design(d, designs, maps, accel, out)


@njit(cache=True)
def accel_design(d, designs, maps, accel, out):
    """Eq. (27)-(30) for design d: T = integral from 0 to V of M / f_w(v) dv, trapezoid rule
    over `accel.accel_steps` intervals, with f_w the machines' envelope at the wheels
    less rolling and air drag; fills out.time_s[d], out.status[d], out.reached_mps[d].

    Where the design is `adhesion_limited`, each driven axle gives at most mu times its
    normal load under the weight transfer of the acceleration itself, solved exactly at each
    speed (`traction_net_force_n`); aerodynamic lift is ignored."""
    g = designs.gravity
    target, steps = accel.accel_target_mps, accel.accel_steps
    time_s, status, reached = out.time_s, out.status, out.reached_mps
    mass, radius = designs.mass_kg[d], designs.wheel_radius_m[d]
    a_n, b_n = designs.road_load_a_n[d], designs.road_load_b_n_per_mps[d]
    c_n = designs.road_load_c_n_per_mps2[d]
    front, rear = axle_machines(designs, maps, d, 0), axle_machines(designs, maps, d, 1)
    adhesion = designs.adhesion_limited[d]
    friction, front_share = designs.friction_coefficient[d], designs.front_static_load_share[d]
    transfer = designs.cg_height_m[d] / designs.wheelbase_m[d]
    total = 0.0
    previous = 0.0
    status[d] = OK
    for i in range(steps + 1):
        v = target * i / steps
        w_wheel = v / radius
        resistance = a_n + b_n * v + c_n * v * v  # the road-load curve (model/road_load.py)
        force = -resistance
        push_f = push_r = 0.0  # the machines' force at the wheels, per axle
        # Front, then rear, written out: a record picked at run time (`front if a == 0 else
        # rear`) or handed on through a helper costs numba reference counting at every step.
        if front.machines > 0:
            if overspeed(w_wheel * front.ratio, front.max_speed_rad_s):
                status[d] = SPEED
            push_f = axle_capacity_nm(w_wheel, front) / radius
            force += push_f
        if rear.machines > 0:
            if overspeed(w_wheel * rear.ratio, rear.max_speed_rad_s):
                status[d] = SPEED
            push_r = axle_capacity_nm(w_wheel, rear) / radius
            force += push_r
        machines_move = force > 0.0
        if adhesion:
            force = traction_net_force_n(
                force, push_f, push_r, resistance, mass * g, friction, front_share, transfer
            )
        if status[d] == OK and force <= 0.0:
            status[d] = TORQUE if not machines_move else ADHESION
        if status[d] != OK:
            time_s[d] = math.inf
            reached[d] = v
            break
        integrand = mass / force  # eq. (28)
        if i > 0:
            total += 0.5 * (integrand + previous) * (target / steps)
        previous = integrand
    if status[d] == OK:
        time_s[d] = total
        reached[d] = target
