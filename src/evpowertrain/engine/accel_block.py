"""The 0-100 km/h run, eq. (27)-(30), for blocks of `LANES` designs side by side: speed points
in the outer loop, the block's designs (lanes) in the inner one, so that the inner loop runs in
the CPU's vector units. The same arithmetic as the reference kernel (accel.py, `accel_design`),
operation for operation, so the results agree to the bit.

What keeps the inner loop vectorisable in numba: per-lane state in stack arrays (lanes.py: LLVM
can prove they alias nothing, which it cannot for heap scratch arrays), branches written as
selects (`&`, `|`, conditional expressions; a per-lane `done` mask instead of `break`),
unsigned table indices (no negative-index wraparound code), no array handed to a helper inside
the loop (reference counting), and division by zero giving inf (`error_model="numpy"`) rather
than a checked exception.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from evpowertrain.engine.columns import ADHESION, OK, SPEED, TORQUE
from evpowertrain.engine.cycle_kernel import overspeed
from evpowertrain.engine.lanes import LANES, bool_lanes, int_lanes, lanes, uint_lanes


@njit(cache=True)
def _cell(x, top_cell):
    """The envelope interval (unsigned) of grid coordinate x: min(int(x), top_cell) for x >= 0,
    and in range whatever x is (0 below, top_cell for NaN), so that a lane whose result is
    discarded never reads outside the table."""
    x = x if x < top_cell else top_cell
    x = x if x > 0.0 else 0.0
    return np.uint64(np.int64(x))


@njit(parallel=True, cache=True)
def accel_blocks(designs, maps, accel, out):
    """Eq. (30) for every design, a block of LANES designs per task; fills `out`."""
    n = designs.mass_kg.shape[0]
    for b in prange((n + LANES - 1) // LANES):
        accel_block(b * LANES, designs, maps, accel, out)


@njit(cache=True, error_model="numpy")
def accel_block(start, designs, maps, accel, out):
    """Eq. (27)-(30) for designs start .. start + LANES - 1 (those that exist): the reference
    kernel's trapezoid rule and failure tests (`accel.accel_design`), lane by lane; fills
    out.time_s, out.status, out.reached_mps (s, code, m/s) of those designs."""
    n = min(LANES, designs.mass_kg.shape[0] - start)
    g = designs.gravity
    target, steps = accel.accel_target_mps, accel.accel_steps
    dv = target / steps
    env = maps.envelope_motoring
    cells = env.shape[1] - 1  # envelope intervals
    top_cell = float(cells - 1)  # the last interval's lower end
    one = np.uint64(1)

    # Per-lane constants.
    mass = lanes()
    radius = lanes()
    road_a = lanes()
    road_b = lanes()
    road_c = lanes()
    adhesion = bool_lanes()
    grip_f = lanes()  # mu m g s_f (N)
    grip_r = lanes()  # mu m g (1 - s_f) (N)
    lift_f = lanes()  # 1 + mu h / L
    lift_r = lanes()  # 1 - mu h / L
    # Per axle: front, rear.
    driven_f = bool_lanes()
    driven_r = bool_lanes()
    machines_f = lanes()
    machines_r = lanes()
    ratio_f = lanes()
    ratio_r = lanes()
    eta_f = lanes()
    eta_r = lanes()
    peak_f = lanes()
    peak_r = lanes()
    top_f = lanes()  # speed limit (rad/s)
    top_r = lanes()
    kind_f = uint_lanes()  # map row
    kind_r = uint_lanes()
    # Per-lane state.
    done = bool_lanes()  # failed, or a padding lane past the batch
    status = int_lanes()
    reached = lanes()
    total = lanes()
    previous = lanes()
    # Per-lane values of one speed point.
    push_f = lanes()  # the machines' force at the wheels (N)
    push_r = lanes()
    fast_f = bool_lanes()  # over the speed limit
    fast_r = bool_lanes()
    resistance = lanes()  # road load (N)
    force = lanes()  # net accelerating force (N)
    moves = bool_lanes()  # the machines alone beat the road load

    for j in range(LANES):
        d = start + (j if j < n else 0)  # padding lanes copy the block's first design
        mass[j] = designs.mass_kg[d]
        radius[j] = designs.wheel_radius_m[d]
        road_a[j] = designs.road_load_a_n[d]
        road_b[j] = designs.road_load_b_n_per_mps[d]
        road_c[j] = designs.road_load_c_n_per_mps2[d]
        adhesion[j] = designs.adhesion_limited[d]
        friction, share = designs.friction_coefficient[d], designs.front_static_load_share[d]
        k = friction * (designs.cg_height_m[d] / designs.wheelbase_m[d])
        weight = mass[j] * g
        grip_f[j] = friction * weight * share
        grip_r[j] = friction * weight * (1.0 - share)
        lift_f[j] = 1.0 + k
        lift_r[j] = 1.0 - k
        driven_f[j] = designs.machines[d, 0] > 0
        driven_r[j] = designs.machines[d, 1] > 0
        machines_f[j] = designs.machines[d, 0]
        machines_r[j] = designs.machines[d, 1]
        ratio_f[j] = designs.gear_ratio[d, 0]
        ratio_r[j] = designs.gear_ratio[d, 1]
        eta_f[j] = designs.gear_efficiency[d, 0]
        eta_r[j] = designs.gear_efficiency[d, 1]
        peak_f[j] = designs.peak_torque_nm[d, 0]
        peak_r[j] = designs.peak_torque_nm[d, 1]
        top_f[j] = designs.max_speed_rad_s[d, 0]
        top_r[j] = designs.max_speed_rad_s[d, 1]
        kind_f[j] = np.uint64(designs.map_id[d, 0])
        kind_r[j] = np.uint64(designs.map_id[d, 1])
        done[j] = j >= n
        status[j] = OK
        reached[j] = 0.0
        total[j] = 0.0
        previous[j] = 0.0
        push_f[j] = push_r[j] = 0.0
        fast_f[j] = fast_r[j] = False
    any_f = any_r = any_adhesion = False
    for j in range(n):
        any_f |= driven_f[j]
        any_r |= driven_r[j]
        any_adhesion |= adhesion[j]

    for i in range(steps + 1):
        v = target * i / steps
        later = i > 0
        # Each axle's force at the wheels (N), where any design of the block drives it:
        # eq. (4), the envelope at the machine speed (`envelope_torque_nm`), the axle's wheel
        # torque (`axle_capacity_nm`).
        if any_f:
            for j in range(LANES):
                speed = v / radius[j] * ratio_f[j]
                x = (0.0 if speed < 0.0 else speed) / top_f[j] * cells
                cell = _cell(x, top_cell)
                f = x - cell
                lo, hi = env[kind_f[j], cell], env[kind_f[j], cell + one]
                limit = 0.0 if speed > top_f[j] else ((1.0 - f) * lo + f * hi) * peak_f[j]
                cap = machines_f[j] * limit * ratio_f[j] * eta_f[j]
                push_f[j] = cap / radius[j] if driven_f[j] else 0.0
                fast_f[j] = driven_f[j] & overspeed(speed, top_f[j])
        if any_r:
            for j in range(LANES):
                speed = v / radius[j] * ratio_r[j]
                x = (0.0 if speed < 0.0 else speed) / top_r[j] * cells
                cell = _cell(x, top_cell)
                f = x - cell
                lo, hi = env[kind_r[j], cell], env[kind_r[j], cell + one]
                limit = 0.0 if speed > top_r[j] else ((1.0 - f) * lo + f * hi) * peak_r[j]
                cap = machines_r[j] * limit * ratio_r[j] * eta_r[j]
                push_r[j] = cap / radius[j] if driven_r[j] else 0.0
                fast_r[j] = driven_r[j] & overspeed(speed, top_r[j])
        for j in range(LANES):
            resistance[j] = road_a[j] + road_b[j] * v + road_c[j] * v * v
            net = -resistance[j]
            net = net + push_f[j] if driven_f[j] else net
            net = net + push_r[j] if driven_r[j] else net
            force[j] = net
            moves[j] = net > 0.0
        if any_adhesion:  # `traction_net_force_n`, its cases as selects
            for j in range(LANES):
                pf, pr, r = push_f[j], push_r[j], resistance[j]
                best = force[j]
                cand = (grip_f[j] + pr - r) / lift_f[j]
                best = min(best, cand) if pf > 0.0 else best
                cand = (pf + grip_r[j] - r) / lift_r[j]
                best = min(best, cand) if pr > 0.0 else best
                cand = grip_f[j] + grip_r[j] - r
                best = min(best, cand) if (pf > 0.0) & (pr > 0.0) else best
                force[j] = best if adhesion[j] else force[j]
        alive = 0
        for j in range(LANES):
            code = SPEED if fast_f[j] | fast_r[j] else OK
            stalled = (code == OK) & (force[j] <= 0.0)
            code = (ADHESION if moves[j] else TORQUE) if stalled else code
            integrand = mass[j] / force[j]  # eq. (28)
            live = not done[j]
            fails = live & (code != OK)
            going = live & (code == OK)
            status[j] = code if fails else status[j]
            reached[j] = v if fails else reached[j]
            step = 0.5 * (integrand + previous[j]) * dv
            total[j] = total[j] + step if going & later else total[j]
            previous[j] = integrand if going else previous[j]
            done[j] = done[j] | fails
            alive += going
        if alive == 0:
            break

    for j in range(n):
        d = start + j
        out.status[d] = status[j]
        out.time_s[d] = math.inf if done[j] else total[j]
        out.reached_mps[d] = reached[j] if done[j] else target
