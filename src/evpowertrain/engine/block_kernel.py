"""The block kernel: the cycle kernel's physics (cycle_kernel.py) for a block of `LANES` designs
side by side, so that the CPU's vector units take several designs at once.

The reference kernel runs one design's steps one after another: each step waits on the last
(state of charge, open-circuit voltage, square root, divide) and on branches that go either way
(traction or braking, a limit reached or not). Here the steps are the outer loop and the block's
designs the inner one: a design's step depends only on its own last step, so the inner loops
have no chain from one design to the next and LLVM vectorises them. To let it:

- per-design numbers and state live in lane arrays on the stack (lanes.py), which LLVM knows
  alias nothing, and per-step cycle numbers are read once per step, outside the inner loops;
- branches on a design's state are written as both sides computed and one chosen (selects);
- table look-ups use unsigned indices (numba adds negative-index code for signed ones) and
  take no array through a helper (helpers take and return numbers only);
- a failure is noted in lane arrays, one per place it can happen, and recorded (`_fail`, in
  the reference's order) by plain code after the step, which runs only if some design of the
  block failed there;
- work no design of the block needs is skipped for the whole block: the rear axle of a block
  with no rear machine, the torque split of a block with one driven axle or in braking, the
  overspeed and adhesion checks where no design needs them.

Every operation is the reference's, in the reference's order (no fast-math, no reciprocals
for divisions), so results are the reference's to the bit; the tests hold them to it on random
designs of every topology and every packaged cycle. A block past the last design is filled
with copies of the last design, whose results are not written. No trace: a trace comes from
the reference kernel.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from evpowertrain.engine.columns import (
    ADHESION,
    AXLES_TORQUE,
    BATTERY_POWER,
    DEPLETED,
    E_AERO,
    E_AUX,
    E_BATTERY,
    E_CELLS,
    E_FRICTION,
    E_GEARBOX,
    E_KINETIC,
    E_MACHINE,
    E_POTENTIAL,
    E_ROLLING,
    E_TERMINAL,
    OK,
    OVERCHARGED,
    SOC_END,
    SPEED,
    TORQUE,
)
from evpowertrain.engine.cycle_kernel import _fail
from evpowertrain.engine.lanes import LANES, axle_lanes, int_axle_lanes, int_lanes, lanes
from evpowertrain.model.motor_map import loss_in_cell_w
from evpowertrain.model.torque_split import GOLDEN


@njit(parallel=True, cache=True, error_model="numpy")
def simulate_blocks(designs, maps, battery, split, steps, out):
    """Every design over the cycle `steps`, a block of `LANES` designs at a time, blocks in
    parallel: fills out.values, out.status and out.fail_step (not out.trace)."""
    n = designs.mass_kg.shape[0]
    for b in prange((n + LANES - 1) // LANES):
        simulate_block(b * LANES, designs, maps, battery, split, steps, out)


@njit(cache=True)
def _cell(x, top):
    """Cell index and fraction of grid coordinate x clamped to [0, top] (top >= 1 an integer
    as a float): the reference's min(max(x, 0), top), min(int(x), top - 1), x - index."""
    x = min(max(x, 0.0), top)
    i = min(np.uint64(x), np.uint64(top - 1.0))
    return i, x - i


@njit(cache=True)
def _bilinear(fx, fy, v00, v01, v10, v11):
    """The bilinear interpolation of `loss_at_grid` from its four grid values."""
    return (1.0 - fx) * ((1.0 - fy) * v00 + fy * v01) + fx * ((1.0 - fy) * v10 + fy * v11)


@njit(cache=True)
def _machine_torque(per_machine_wheel_nm, ratio, efficiency):
    """Eq. (5) as gearbox.machine_torque_nm, written as one select."""
    up = per_machine_wheel_nm / (ratio * efficiency)
    down = per_machine_wheel_nm * efficiency / ratio
    return up if per_machine_wheel_nm >= 0.0 else down


@njit(cache=True)
def _wheel_torque(machine_nm, ratio, efficiency):
    """Inverse of eq. (5) as gearbox.wheel_torque_from_machine_nm, written as one select."""
    up = machine_nm * ratio * efficiency
    down = machine_nm * ratio / efficiency
    return up if machine_nm >= 0.0 else down


@njit(cache=True, error_model="numpy")
def simulate_block(first, designs, maps, battery, split, steps, out):
    """Designs first .. first + LANES - 1 (those that exist) over the cycle `steps`."""
    n = designs.mass_kg.shape[0]
    count = min(LANES, n - first)
    g = designs.gravity
    v_mean, accel, dt = steps.mean_speed_mps, steps.accel_mps2, steps.dt_s
    cos_t, sin_t, v_peak = steps.cos_slope, steps.sin_slope, steps.peak_speed_mps
    # The tables, flat: loss grids (maps x speeds x torques), envelopes (motoring maps, then
    # generating maps, x speeds), the cell OCV table, and each map's loss at zero torque
    # along its speed rows (the reference's bilinear look-up there, its inner terms done).
    loss_grids = maps.loss_maps
    n_maps, n_speed, n_torque = loss_grids.shape
    loss = loss_grids.reshape(loss_grids.size)
    n_env = maps.envelope_motoring.shape[1]
    envelope = np.concatenate(
        (
            maps.envelope_motoring.reshape(n_maps * n_env),
            maps.envelope_generating.reshape(n_maps * n_env),
        )
    )
    top_u, top_e, top_y = n_speed - 1.0, n_env - 1.0, n_torque - 1.0
    half = 0.5 * (n_torque - 1)
    zero_col, zero_fy = _cell(half, top_y)
    # Indices are unsigned, and so is every number added to one (numba makes a float of a
    # signed and an unsigned integer).
    one, zero, nt = np.uint64(1), np.uint64(0), np.uint64(n_torque)
    generating = np.uint64(n_maps * n_env)
    idle = np.empty(n_maps * n_speed)
    for q in range(n_maps * n_speed):
        at = np.uint64(q * n_torque) + zero_col
        idle[q] = (1.0 - zero_fy) * loss[at] + zero_fy * loss[at + one]
    ocv_table = battery.ocv_table
    n_ocv = ocv_table.size - 1

    # Per design (lane): body, battery, and reciprocals (a multiply for a divide).
    mass, radius, per_radius, a_n, b_n, c_n = lanes(), lanes(), lanes(), lanes(), lanes(), lanes()
    aux, brake, regen_full, standstill = lanes(), lanes(), lanes(), lanes()
    adhesion, mu, front_static, transfer = lanes(), lanes(), lanes(), lanes()
    may_overspeed, both = lanes(), lanes()
    cells_series, r_bat, quarter_per_r, per_charge = lanes(), lanes(), lanes(), lanes()
    # Per axle and design: machines (0: not driven), gear, machine size, table offsets, and
    # the factors eq. (4)-(7) and the map look-ups multiply by.
    machines, per_machine, gear, eff, peak, w_max = (
        axle_lanes(), axle_lanes(), axle_lanes(), axle_lanes(), axle_lanes(), axle_lanes(),
    )  # fmt: skip
    up_factor, down_factor, wheel_up, wheel_down = (
        axle_lanes(),
        axle_lanes(),
        axle_lanes(),
        axle_lanes(),
    )
    to_row, to_envelope, to_column, loss_scale = (
        axle_lanes(),
        axle_lanes(),
        axle_lanes(),
        axle_lanes(),
    )
    loss_at, env_at, idle_at = axle_lanes(), axle_lanes(), axle_lanes()
    any_axle = np.zeros(2, dtype=np.bool_)
    any_both = any_adhesion = any_overspeed = any_fade = False
    for j in range(LANES):
        d = first + min(j, count - 1)
        mass[j] = designs.mass_kg[d]
        radius[j] = designs.wheel_radius_m[d]
        per_radius[j] = 1.0 / radius[j]
        a_n[j] = designs.road_load_a_n[d]
        b_n[j] = designs.road_load_b_n_per_mps[d]
        c_n[j] = designs.road_load_c_n_per_mps2[d]
        aux[j] = designs.auxiliary_w[d]
        brake[j] = designs.brake_front_share[d]
        regen_full[j] = designs.regen_full_speed_mps[d]
        adhesion[j] = 1.0 if designs.adhesion_limited[d] else 0.0
        mu[j] = designs.friction_coefficient[d]
        front_static[j] = designs.front_static_load_share[d]
        transfer[j] = designs.cg_height_m[d] / designs.wheelbase_m[d]
        cells_series[j] = battery.cells_series[d]
        r_bat[j] = battery.resistance_ohm[d]
        quarter_per_r[j] = 0.25 / r_bat[j]
        per_charge[j] = 1.0 / battery.capacity_c[d]
        standstill[j] = 0.0
        over = False
        w_top = steps.top_speed_mps / radius[j]
        for a in range(2):
            at = a * LANES + j
            kind = designs.map_id[d, a]
            count_a = designs.machines[d, a]
            ratio, eta = designs.gear_ratio[d, a], designs.gear_efficiency[d, a]
            tp, top = designs.peak_torque_nm[d, a], designs.max_speed_rad_s[d, a]
            machines[at] = count_a
            per_machine[at] = 1.0 / count_a if count_a > 0 else 0.0
            gear[at], eff[at], peak[at], w_max[at] = ratio, eta, tp, top
            up_factor[at] = 1.0 / (ratio * eta)  # eq. (5), driving
            down_factor[at] = eta / ratio  # eq. (5), regenerating
            wheel_up[at] = ratio * eta
            wheel_down[at] = ratio / eta
            to_row[at] = top_u / top
            to_envelope[at] = top_e / top
            to_column[at] = half / tp
            loss_scale[at] = count_a * tp * top
            loss_at[at] = kind * n_speed * n_torque
            env_at[at] = kind * n_env
            idle_at[at] = kind * n_speed
            if count_a > 0:
                any_axle[a] = True
                standstill[j] += count_a * loss_in_cell_w(loss_grids[kind], 0, 0.0, 0.0, tp, top)
                over = over or w_top * ratio > top * (1.0 + 1e-12)
        may_overspeed[j] = 1.0 if over else 0.0
        both[j] = 1.0 if machines[j] > 0 and machines[LANES + j] > 0 else 0.0
        if j < count:
            any_both = any_both or both[j] > 0.0
            any_adhesion = any_adhesion or adhesion[j] > 0.0
            any_overspeed = any_overspeed or over
            any_fade = any_fade or regen_full[j] > 0.0

    # State: state of charge and the energy accumulators (J).
    soc = lanes()
    e_kinetic, e_potential, e_rolling, e_aero = lanes(), lanes(), lanes(), lanes()
    e_gear, e_machine, e_friction = lanes(), lanes(), lanes()
    e_cells, e_terminal, e_battery, e_aux = lanes(), lanes(), lanes(), lanes()
    for j in range(LANES):
        soc[j] = battery.initial_soc[first + min(j, count - 1)]
        e_kinetic[j] = e_potential[j] = e_rolling[j] = e_aero[j] = 0.0
        e_gear[j] = e_machine[j] = e_friction[j] = 0.0
        e_cells[j] = e_terminal[j] = e_battery[j] = e_aux[j] = 0.0
    # A step's quantities.
    w_wheel, t_wheel, electric, share, fade = lanes(), lanes(), lanes(), lanes(), lanes()
    grip, grip_up, grip_down, axle_torque = axle_lanes(), axle_lanes(), axle_lanes(), axle_lanes()
    torque, machine_loss, cell_fx, idle_row = axle_lanes(), axle_lanes(), axle_lanes(), axle_lanes()
    need_split = lanes()
    for j in range(2 * LANES):
        grip[j] = grip_up[j] = grip_down[j] = 0.0
    for j in range(LANES):
        fade[j] = 1.0
    # Failures of a step, where they can happen: code (OK: none), value and limit.
    speed_code, speed_value = int_axle_lanes(), axle_lanes()
    split_code, split_value, split_limit = int_lanes(), lanes(), lanes()
    axle_code, axle_value, axle_limit = int_axle_lanes(), axle_lanes(), axle_lanes()
    battery_code, battery_value, battery_limit = int_lanes(), lanes(), lanes()
    charge_code, charge_value, charge_limit = int_lanes(), lanes(), lanes()
    for j in range(2 * LANES):
        speed_code[j] = axle_code[j] = OK
    for j in range(LANES):
        split_code[j] = battery_code[j] = charge_code[j] = OK
    # The torque split's search, eq. (20).
    split_steps, split_refine = split.split_steps, split.split_refine
    tries = split_steps + (split_refine + 1 if split_refine >= 1 else 0)
    row, frac, cap, lim = axle_lanes(), axle_lanes(), axle_lanes(), axle_lanes()
    slope, shaft_per_share = axle_lanes(), axle_lanes()
    split_ok, split_flat, split_lo, split_hi = lanes(), lanes(), lanes(), lanes()
    best_share, best_power = lanes(), lanes()
    sa, sc, x1, x2, p1, p2, left = lanes(), lanes(), lanes(), lanes(), lanes(), lanes(), lanes()
    x, power = lanes(), lanes()

    for k in range(v_mean.shape[0]):
        step = dt[k]
        v = v_mean[k]
        acc = accel[k]
        failed = False
        if v <= 0.0 and acc == 0.0:  # at a standstill: the machines' loss at rest
            for j in range(LANES):
                electric[j] = standstill[j]
                e_machine[j] += standstill[j] * step
        else:
            ct, st = cos_t[k], sin_t[k]
            moving = v > 0.0
            # Road load, eq. (1)-(3), with grade.
            for j in range(LANES):
                m = mass[j]
                rolling = a_n[j] * ct + b_n[j] * v
                aero = c_n[j] * v * v
                climb = m * g * st
                if not moving:
                    rolling = aero = climb = 0.0
                inertia = m * acc
                force = inertia + rolling + aero + climb
                e_kinetic[j] += inertia * v * step
                e_potential[j] += climb * v * step
                e_rolling[j] += rolling * v * step
                e_aero[j] += aero * v * step
                w_wheel[j] = v / radius[j]  # (the split search takes it to the bit)
                t_wheel[j] = force * radius[j]
            if any_overspeed:  # eq. (4) at the step's top speed
                vp = v_peak[k]
                hits = 0
                for a in range(2):
                    for j in range(LANES):
                        at = a * LANES + j
                        speed = vp * per_radius[j] * gear[at]
                        over = (
                            may_overspeed[j] > 0.0
                            and machines[at] > 0.0
                            and speed > w_max[at] * (1.0 + 1e-12)
                        )
                        speed_code[at] = SPEED if over else OK
                        speed_value[at] = speed
                        hits += over
                failed = failed or hits > 0
            if any_adhesion:  # each axle's grip (wheel torque, N m), model/adhesion.py
                along = acc + g * st
                for j in range(LANES):
                    m = mass[j]
                    static = m * g * ct
                    shift = m * along * transfer[j]
                    load_f = max(static * front_static[j] - shift, 0.0)
                    load_r = max(static * (1.0 - front_static[j]) + shift, 0.0)
                    on = adhesion[j] > 0.0
                    grip[j] = mu[j] * load_f * radius[j] if on else 0.0
                    grip[LANES + j] = mu[j] * load_r * radius[j] if on else 0.0
                for at in range(2 * LANES):  # the machine torque at the grip, eq. (5)
                    grip_up[at] = grip[at] * per_machine[at] * up_factor[at]
                    grip_down[at] = -grip[at] * per_machine[at] * down_factor[at]
            if any_fade:  # regeneration fades out towards standstill
                for j in range(LANES):
                    fade[j] = v / regen_full[j] if v < regen_full[j] else 1.0
            # Wheel torque of each axle: eq. (20) where both axles drive, (21) in braking.
            splits = 0
            for j in range(LANES):
                t = t_wheel[j]
                need = both[j] > 0.0 and t > 0.0
                need_split[j] = 1.0 if need else 0.0
                splits += need
                s = 1.0 if machines[j] > 0.0 else 0.0
                share[j] = brake[j] if both[j] > 0.0 and t < 0.0 else s
            if splits > 0:  # eq. (20), as torque_split.best_front_share, lane by lane, with
                # the reference's arithmetic: its argmin must not flip on a rounding
                for a in range(2):
                    for j in range(LANES):
                        at = a * LANES + j
                        t = t_wheel[j]
                        speed = w_wheel[j] * gear[at]
                        top = w_max[at]
                        ei, ef = _cell(max(speed, 0.0) / top * top_e, top_e)
                        e0 = np.uint64(env_at[at]) + ei
                        env = ((1.0 - ef) * envelope[e0] + ef * envelope[e0 + one]) * peak[at]
                        env = 0.0 if speed > top else env
                        cap[at] = machines[at] * env * gear[at] * eff[at]  # axle_capacity_nm
                        grip_cap = min(cap[at], grip[at])
                        lim[at] = grip_cap if adhesion[j] > 0.0 else cap[at]
                        i, fx = _cell(min(speed, top) / top * top_u, top_u)
                        row[at] = i
                        frac[at] = fx
                        slope[at] = t / (machines[at] * gear[at] * eff[at]) / peak[at] * half
                        shaft_per_share[at] = t * w_wheel[j] / eff[at]
                hits = 0
                for j in range(LANES):
                    t = t_wheel[j]
                    lo = max(0.0, 1.0 - lim[LANES + j] / t)
                    hi = min(1.0, lim[j] / t)
                    ok = lo <= hi
                    split_ok[j] = 1.0 if ok else 0.0
                    split_flat[j] = 0.0 if hi - lo > 1e-12 else 1.0
                    split_lo[j] = lo
                    split_hi[j] = hi
                    best_share[j] = lo
                    best_power[j] = 1e300
                    over = need_split[j] > 0.0 and not ok
                    both_lim = lim[j] + lim[LANES + j]
                    both_cap = cap[j] + cap[LANES + j]
                    tyres = both_lim < both_cap
                    split_code[j] = (ADHESION if tyres else AXLES_TORQUE) if over else OK
                    split_value[j] = t_wheel[j]
                    split_limit[j] = both_lim if tyres else both_cap
                    hits += over
                failed = failed or hits > 0
                # Evenly spaced shares, then golden-section steps around the best of them; a
                # lane with no room to search (hi - lo <= 1e-12) tries lo only.
                for q in range(tries):
                    if q < split_steps:
                        for j in range(LANES):
                            lo = split_lo[j]
                            xq = lo + (split_hi[j] - lo) * q / (split_steps - 1)
                            x[j] = lo if split_flat[j] > 0.0 else xq
                    elif q == split_steps:
                        for j in range(LANES):
                            lo, hi = split_lo[j], split_hi[j]
                            spacing = (hi - lo) / (split_steps - 1)
                            sa[j] = max(lo, best_share[j] - spacing)
                            sc[j] = min(hi, best_share[j] + spacing)
                            x1[j] = sc[j] - GOLDEN * (sc[j] - sa[j])
                            x[j] = lo if split_flat[j] > 0.0 else x1[j]
                    elif q == split_steps + 1:
                        for j in range(LANES):
                            x2[j] = sa[j] + GOLDEN * (sc[j] - sa[j])
                            x[j] = split_lo[j] if split_flat[j] > 0.0 else x2[j]
                    else:
                        for j in range(LANES):
                            go_left = p1[j] < p2[j]
                            left[j] = 1.0 if go_left else 0.0
                            a_, c_ = sa[j], sc[j]
                            c_ = x2[j] if go_left else c_
                            a_ = a_ if go_left else x1[j]
                            new_x1 = c_ - GOLDEN * (c_ - a_) if go_left else x2[j]
                            new_x2 = x1[j] if go_left else a_ + GOLDEN * (c_ - a_)
                            p2[j] = p1[j] if go_left else p2[j]
                            p1[j] = p1[j] if go_left else p2[j]
                            sa[j], sc[j], x1[j], x2[j] = a_, c_, new_x1, new_x2
                            xq = new_x1 if go_left else new_x2
                            x[j] = split_lo[j] if split_flat[j] > 0.0 else xq
                    for j in range(LANES):  # the input power of both axles there
                        total = 0.0
                        for a in range(2):
                            at = a * LANES + j
                            part = x[j] if a == 0 else 1.0 - x[j]
                            ci, cf = _cell(half + slope[at] * part, top_y)
                            base = np.uint64(loss_at[at]) + np.uint64(row[at]) * nt + ci
                            grid = _bilinear(
                                frac[at], cf, loss[base], loss[base + one],
                                loss[base + nt], loss[base + nt + one],
                            )  # fmt: skip
                            total += shaft_per_share[at] * part + grid * loss_scale[at]
                        power[j] = total
                    if q < split_steps:
                        for j in range(LANES):
                            better = power[j] < best_power[j]
                            best_share[j] = x[j] if better else best_share[j]
                            best_power[j] = power[j] if better else best_power[j]
                    elif q == split_steps:
                        for j in range(LANES):
                            p1[j] = power[j]
                    elif q == split_steps + 1:
                        for j in range(LANES):
                            p2[j] = power[j]
                    else:
                        for j in range(LANES):
                            p1[j] = power[j] if left[j] > 0.0 else p1[j]
                            p2[j] = p2[j] if left[j] > 0.0 else power[j]
                for j in range(LANES):
                    s = best_share[j]
                    if tries > split_steps and split_flat[j] == 0.0:
                        s = x1[j] if p1[j] < best_power[j] else s
                        bp = p1[j] if p1[j] < best_power[j] else best_power[j]
                        s = x2[j] if p2[j] < bp else s
                    total = lim[j] + lim[LANES + j]  # no share fits: load both alike
                    fallback = lim[j] / total if total > 0.0 else 0.5
                    s = s if split_ok[j] > 0.0 else fallback
                    share[j] = s if need_split[j] > 0.0 else share[j]
            for j in range(LANES):
                axle_torque[j] = share[j] * t_wheel[j]
                axle_torque[LANES + j] = (1.0 - share[j]) * t_wheel[j]
            # Each driven axle's machines, eq. (4)-(7), (21): the torque and its loss ...
            coasts = 0
            hits = 0
            for a in range(2):
                if not any_axle[a]:
                    continue  # (an axle with no machine carries no torque: share 0 or 1)
                for j in range(LANES):
                    at = a * LANES + j
                    tw = axle_torque[at]
                    speed = w_wheel[j] * gear[at]
                    top = w_max[at]
                    i, fx = _cell(min(speed, top) * to_row[at], top_u)
                    per = tw * per_machine[at]
                    traction = tw >= 0.0
                    needed = per * (up_factor[at] if per >= 0.0 else down_factor[at])
                    # The envelope: motoring in traction, generating in braking.
                    ei, ef = _cell(max(speed, 0.0) * to_envelope[at], top_e)
                    e0 = np.uint64(env_at[at]) + ei + (zero if traction else generating)
                    env = ((1.0 - ef) * envelope[e0] + ef * envelope[e0 + one]) * peak[at]
                    env = 0.0 if speed > top else env
                    grip_a = grip[at]
                    adh = adhesion[j] > 0.0
                    # Traction: the tyres, then the machines' envelope.
                    slip = adh and tw > grip_a * (1.0 + 1e-9)
                    tyres = slip and grip_up[at] <= env
                    over = not tyres and needed > env * (1.0 + 1e-9)
                    drive = grip_up[at] if tyres else (env if over else needed)
                    # Braking: the tyres, the fade towards standstill, the envelope.
                    regen = grip_down[at] if adh and tw < -grip_a else needed
                    regen = max(regen * fade[j], env)
                    t_m = drive if traction else regen
                    ci, cf = _cell(t_m * to_column[at] + half, top_y)
                    base = np.uint64(loss_at[at]) + i * nt + ci
                    grid = _bilinear(
                        fx, cf, loss[base], loss[base + one],
                        loss[base + nt], loss[base + nt + one],
                    )  # fmt: skip
                    torque[at] = t_m
                    machine_loss[at] = grid * loss_scale[at]
                    cell_fx[at] = fx
                    idle_row[at] = idle_at[at] + i
                    drawn = machines[at] * t_m * speed + machine_loss[at]
                    coasts += not traction and drawn > 0.0
                    fail = TORQUE if over else OK
                    fail = ADHESION if tyres else fail
                    fail = fail if traction and machines[at] > 0.0 else OK
                    axle_code[at] = fail
                    axle_value[at] = tw if tyres else needed
                    axle_limit[at] = grip_a if tyres else env
                    hits += fail != OK
            failed = failed or hits > 0
            if coasts > 0:  # ... braking that would draw power: spinning idle, if that costs less
                for a in range(2):
                    for j in range(LANES):
                        at = a * LANES + j
                        fx = cell_fx[at]
                        r0 = np.uint64(idle_row[at])
                        idle_loss = ((1.0 - fx) * idle[r0] + fx * idle[r0 + one]) * loss_scale[at]
                        drawn = machines[at] * torque[at] * w_wheel[j] * gear[at] + machine_loss[at]
                        coast = axle_torque[at] < 0.0 and drawn > 0.0 and drawn > idle_loss
                        torque[at] = 0.0 if coast else torque[at]
                        machine_loss[at] = idle_loss if coast else machine_loss[at]
            # ... and what it draws, eq. (6), and loses in the gearbox and the friction brakes.
            for j in range(LANES):
                electric[j] = 0.0
            for a in range(2):
                if not any_axle[a]:
                    continue
                for j in range(LANES):
                    at = a * LANES + j
                    tw = axle_torque[at]
                    w = w_wheel[j]
                    shaft_torque = machines[at] * torque[at]
                    at_wheel = shaft_torque * (
                        wheel_up[at] if shaft_torque >= 0.0 else wheel_down[at]
                    )
                    friction = 0.0 if tw >= 0.0 else max(0.0, (at_wheel - tw) * w)
                    shaft = shaft_torque * w * gear[at]
                    driven = machines[at] > 0.0
                    electric[j] += shaft + machine_loss[at] if driven else 0.0
                    e_machine[j] += machine_loss[at] * step if driven else 0.0
                    e_gear[j] += (shaft - at_wheel * w) * step if driven else 0.0
                    e_friction[j] += friction * step if driven else 0.0
        # Battery, eq. (8)-(13).
        hits = 0
        for j in range(LANES):
            p_bat = electric[j] + aux[j]
            r = r_bat[j]
            x_soc = min(max(soc[j], 0.0), 1.0) * n_ocv
            i = min(np.uint64(x_soc), np.uint64(n_ocv - 1))
            ocv = (ocv_table[i] + (x_soc - i) * (ocv_table[i + one] - ocv_table[i])) * cells_series[
                j
            ]
            most = ocv * ocv * quarter_per_r[j]
            short = ocv * ocv - 4.0 * p_bat * r < 0.0
            battery_code[j] = BATTERY_POWER if short else OK
            battery_value[j] = p_bat
            battery_limit[j] = most
            p_bat = most if short else p_bat
            current = 2.0 * p_bat / (ocv + math.sqrt(ocv * ocv - 4.0 * p_bat * r))
            e_cells[j] += ocv * current * step
            e_terminal[j] += p_bat * step
            e_battery[j] += current * current * r * step
            e_aux[j] += aux[j] * step
            left_soc = soc[j] - current * (step * per_charge[j])
            soc[j] = left_soc
            empty, full = left_soc < 0.0, left_soc > 1.0
            charge_code[j] = DEPLETED if empty else (OVERCHARGED if full else OK)
            charge_value[j] = -left_soc if empty else left_soc
            charge_limit[j] = 0.0 if empty else 1.0
            hits += short or empty or full
        if failed or hits > 0:  # record this step's failures, in the reference's order
            for j in range(count):
                d = first + j
                for a in range(2):
                    at = a * LANES + j
                    if speed_code[at] != OK:
                        _fail(out, d, k, SPEED, speed_value[at], w_max[at])
                        speed_code[at] = OK
                if split_code[j] != OK:
                    tyres = split_code[j] == ADHESION  # a force (N), else a wheel torque
                    scale = per_radius[j] if tyres else 1.0
                    _fail(out, d, k, split_code[j], split_value[j] * scale, split_limit[j] * scale)
                    split_code[j] = OK
                for a in range(2):
                    at = a * LANES + j
                    if axle_code[at] != OK:
                        tyres = axle_code[at] == ADHESION
                        scale = per_radius[j] if tyres else 1.0
                        _fail(
                            out, d, k, axle_code[at], axle_value[at] * scale, axle_limit[at] * scale
                        )
                        axle_code[at] = OK
                if battery_code[j] != OK:
                    _fail(out, d, k, BATTERY_POWER, battery_value[j], battery_limit[j])
                    battery_code[j] = OK
                if charge_code[j] != OK:
                    _fail(out, d, k, charge_code[j], charge_value[j], charge_limit[j])
                    charge_code[j] = OK
    values = out.values
    for j in range(count):
        d = first + j
        values[d, E_CELLS] = e_cells[j]
        values[d, E_TERMINAL] = e_terminal[j]
        values[d, E_KINETIC] = e_kinetic[j]
        values[d, E_POTENTIAL] = e_potential[j]
        values[d, E_ROLLING] = e_rolling[j]
        values[d, E_AERO] = e_aero[j]
        values[d, E_GEARBOX] = e_gear[j]
        values[d, E_MACHINE] = e_machine[j]
        values[d, E_BATTERY] = e_battery[j]
        values[d, E_FRICTION] = e_friction[j]
        values[d, E_AUX] = e_aux[j]
        values[d, SOC_END] = soc[j]
