"""Accuracy and cost of the torque-split search of eq. (20) against its exact optimum.

    python benchmarks/split_accuracy.py [--map leaf_em57 --map leaf_80kw_pmsm] [--json PATH]

At a traction step of a design with two driven axles the machines' speeds are fixed, so each
axle's input power (shaft power plus the bilinear map's loss) is linear in its torque between
the loss grid's torque nodes. The total power over the front share s is then piecewise linear,
with breakpoints where the front or the rear machine's torque crosses a torque node, and at
the feasible interval's ends: the least power over those breakpoints is the exact optimum
(`exact_front_share`, here, independent of `best_front_share`).

For designs of DM-DA and IWM-DA of the packaged LEAF (total machine power x front share of
it, `--totals` and `--front-shares`) over every packaged cycle, each traction step with both
axles driven (wheel torque > 0, a feasible share interval) is solved by the exact optimum and
by `best_front_share` with each candidate `SplitSearch(steps, refine)`. Reported per
candidate and map:

- cycle energy excess: the search's traction input energy (power x step length, summed over
  those steps) over the exact optimum's on the same steps, in % of the latter; the worst and
  the mean over designs x cycles. The same steps of one simulation (the default search's), not
  a re-simulation with each search: the battery model and everything else are left out.
- worst step: the largest excess at one step, in % of that step's optimum power.
- ns per call of `best_front_share` (a numba loop over one design's steps, repeated).

and per map the share of steps where the power is not convex over its breakpoints, and where
it has more than one local minimum. The search's power is evaluated with the same per-axle
function as the optimum (`axle_traction_power_w`); the largest difference between it and the
search's own `_split_power` at the breakpoints is reported as a check.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit

import evpowertrain as evpt
from evpowertrain.engine import trace_cycle
from evpowertrain.engine.columns import T_WHEEL_TORQUE
from evpowertrain.engine.records import axle_machines, pack
from evpowertrain.evaluation import as_batch, engine_inputs
from evpowertrain.model.torque_split import (
    SplitSearch,
    _split_coefficients,
    _split_power,
    axle_capacity_nm,
    axle_traction_power_w,
    best_front_share,
)

TOPOLOGIES = ("DM-DA", "IWM-DA")
TOTALS_KW = (80.0, 120.0, 160.0, 240.0)
FRONT_SHARES = (0.25, 0.5, 0.75)
#: (split_steps, split_refine); the first is the vehicle's default.
CANDIDATES = (
    (5, 6),
    (3, 0),
    (3, 1),
    (3, 2),
    (4, 1),
    (4, 2),
    (5, 0),
    (5, 2),
    (7, 0),
    (9, 0),
)
CYCLE_LIMIT_PCT = 0.1  # cycle energy within 0.1 % of the exact optimum's
STEP_LIMIT_PCT = 1.0  # no step more than 1 % above its optimum


def evaluations(steps: int, refine: int) -> int:
    """Power evaluations of `best_front_share`: `steps` shares, then 2 + (refine - 1)."""
    return steps + (refine + 1 if refine >= 1 else 0)


@njit(cache=True)
def _axle_breakpoints(wheel_torque, lo, hi, axle, front):
    """Shares in (lo, hi) where one machine of `axle` reaches a torque node of its loss grid
    (front: s T_w on the axle; rear: (1 - s) T_w)."""
    n_t = axle.loss.shape[1]
    # Machine torque per unit of the axle's wheel torque, eq. (5) driving.
    per_wheel = 1.0 / (axle.machines * axle.ratio * axle.efficiency)
    out = np.empty(n_t)
    count = 0
    for j in range(n_t):
        node = axle.peak_torque_nm * (-1.0 + 2.0 * j / (n_t - 1))  # machine torque
        axle_share = node / per_wheel / wheel_torque
        share = axle_share if front else 1.0 - axle_share
        if lo < share < hi:
            out[count] = share
            count += 1
    return out[:count]


@njit(cache=True)
def _pair_power(share, wheel_torque, wheel_speed, front, rear):
    return axle_traction_power_w(share * wheel_torque, wheel_speed, front) + (
        axle_traction_power_w((1.0 - share) * wheel_torque, wheel_speed, rear)
    )


@njit(cache=True)
def exact_front_share(wheel_torque, wheel_speed, cap_front, cap_rear, front, rear):
    """The exact optimum of eq. (20) at one traction step: the least power over the
    breakpoints of the piecewise-linear power(s) on the feasible interval [lo, hi].

    Returns (share, power W, not convex, more than one local minimum, largest |difference|
    between `axle_traction_power_w` and `_split_power` at the breakpoints, W); share NaN where
    no share is feasible."""
    lo = max(0.0, 1.0 - cap_rear / wheel_torque)
    hi = min(1.0, cap_front / wheel_torque)
    if lo > hi:
        return math.nan, math.nan, False, False, 0.0
    bf = _axle_breakpoints(wheel_torque, lo, hi, front, True)
    br = _axle_breakpoints(wheel_torque, lo, hi, rear, False)
    shares = np.empty(bf.size + br.size + 2)
    shares[0], shares[1] = lo, hi
    shares[2 : 2 + bf.size] = bf
    shares[2 + bf.size :] = br
    shares = np.sort(shares)
    power = np.empty(shares.size)
    coef_f = _split_coefficients(wheel_torque, wheel_speed, front)
    coef_r = _split_coefficients(wheel_torque, wheel_speed, rear)
    agree = 0.0
    best = 0
    for k in range(shares.size):
        power[k] = _pair_power(shares[k], wheel_torque, wheel_speed, front, rear)
        agree = max(agree, abs(power[k] - _split_power(shares[k], coef_f, coef_r)))
        if power[k] < power[best]:
            best = k
    # Convexity over the breakpoints: no point above the chord of its neighbours.
    tol = 1e-9 * np.abs(power).max()
    not_convex = False
    minima = 0
    last = -1.0  # the last distinct share, to skip coincident breakpoints
    for k in range(shares.size):
        if k > 0 and k < shares.size - 1:
            s0, s1, s2 = shares[k - 1], shares[k], shares[k + 1]
            if s2 - s0 > 1e-14:
                chord = ((s2 - s1) * power[k - 1] + (s1 - s0) * power[k + 1]) / (s2 - s0)
                if power[k] > chord + tol:
                    not_convex = True
        if shares[k] - last <= 1e-14 and k > 0:
            continue
        last = shares[k]
        left = power[k - 1] if k > 0 else math.inf
        right = power[k + 1] if k < shares.size - 1 else math.inf
        if power[k] < left - tol and power[k] < right - tol:
            minima += 1
    return shares[best], power[best], not_convex, minima > 1, agree


@njit(cache=True)
def measure_steps(wheel_torque, wheel_speed, front, rear, cand_steps, cand_refine):
    """Per step: the exact optimum's power and the candidates' (both from
    `axle_traction_power_w`); and whether the power is convex, has one minimum; NaN rows
    where no share is feasible."""
    n, c = wheel_torque.size, cand_steps.size
    optimum = np.full(n, math.nan)
    found = np.full((n, c), math.nan)
    not_convex = np.zeros(n, dtype=np.bool_)
    multi_min = np.zeros(n, dtype=np.bool_)
    agree = 0.0
    for k in range(n):
        t_w, w_w = wheel_torque[k], wheel_speed[k]
        cap_f = axle_capacity_nm(w_w, front)
        cap_r = axle_capacity_nm(w_w, rear)
        share, power, bent, multi, diff = exact_front_share(t_w, w_w, cap_f, cap_r, front, rear)
        if math.isnan(share):
            continue
        optimum[k], not_convex[k], multi_min[k] = power, bent, multi
        agree = max(agree, diff)
        for q in range(c):
            search = SplitSearch(cand_steps[q], cand_refine[q])
            s, _, _ = best_front_share(t_w, w_w, cap_f, cap_r, search, front, rear)
            found[k, q] = _pair_power(s, t_w, w_w, front, rear)
    return optimum, found, not_convex, multi_min, agree


@njit(cache=True)
def _time_search(wheel_torque, wheel_speed, caps_f, caps_r, search, front, rear, repeats):
    total = 0.0
    for _ in range(repeats):
        for k in range(wheel_torque.size):
            s, p, _ = best_front_share(
                wheel_torque[k], wheel_speed[k], caps_f[k], caps_r[k], search, front, rear
            )
            total += s + 1e-9 * p
    return total


@njit(cache=True)
def _time_exact(wheel_torque, wheel_speed, caps_f, caps_r, front, rear, repeats):
    total = 0.0
    for _ in range(repeats):
        for k in range(wheel_torque.size):
            s, p, _, _, _ = exact_front_share(
                wheel_torque[k], wheel_speed[k], caps_f[k], caps_r[k], front, rear
            )
            total += s + 1e-9 * p
    return total


def traction_steps(inputs, records, d: int, cycle):
    """Wheel torque (N m), wheel speed (rad/s) and length (s) of the traction steps of design
    d over `cycle`, as the cycle kernel computes them (its trace)."""
    trace, _ = trace_cycle(inputs, d, cycle)
    v_mean, _, dt, _ = cycle.steps()
    t_w = trace[:, T_WHEEL_TORQUE]
    w_w = v_mean / float(records.designs.wheel_radius_m[d])
    keep = t_w > 0.0
    return (np.ascontiguousarray(a[keep]) for a in (t_w, w_w, dt))


def design_list(vehicle, totals, front_shares):
    designs, labels = [], []
    for topo_name in TOPOLOGIES:
        topo = evpt.topology(topo_name)
        for total in totals:
            for fs in front_shares:
                designs.append(
                    evpt.default_design(
                        vehicle,
                        topo,
                        total_kw=total,
                        front_kw=total * fs / topo.front.machines,
                        rear_kw=total * (1.0 - fs) / topo.rear.machines,
                    )
                )
                labels.append({"topology": topo_name, "total_kw": total, "front_share": fs})
    return designs, labels


def time_per_call(t_w, w_w, front, rear, search: SplitSearch | None, seconds: float) -> float:
    """ns per call of `best_front_share` with `search` (None: `exact_front_share`), best of
    three runs of at least `seconds` / 3 each."""
    caps_f = np.array([axle_capacity_nm(w, front) for w in w_w])
    caps_r = np.array([axle_capacity_nm(w, rear) for w in w_w])

    def run(repeats: int) -> float:
        start = time.perf_counter()
        if search is None:
            _time_exact(t_w, w_w, caps_f, caps_r, front, rear, repeats)
        else:
            _time_search(t_w, w_w, caps_f, caps_r, search, front, rear, repeats)
        return time.perf_counter() - start

    run(1)  # compile
    repeats = 1
    while run(repeats) < seconds / 3.0 / 4.0:
        repeats *= 2
    repeats *= 4
    best = min(run(repeats) for _ in range(3))
    return 1e9 * best / (repeats * t_w.size)


def measure_map(map_name: str | None, totals, front_shares, seconds: float) -> dict:
    vehicle = evpt.load_vehicle()
    if map_name is not None and map_name != vehicle.machine.map_file.removesuffix(".json"):
        vehicle = vehicle.with_changes(machine={"map_file": map_name})
    name = vehicle.machine.map_file.removesuffix(".json")
    designs, labels = design_list(vehicle, totals, front_shares)
    batch = as_batch(designs)
    inputs = engine_inputs(vehicle, batch)
    records = pack(inputs)
    cand_steps = np.array([c[0] for c in CANDIDATES], dtype=np.int64)
    cand_refine = np.array([c[1] for c in CANDIDATES], dtype=np.int64)
    cycles = [evpt.load_cycle(c) for c in evpt.cycle_names()]
    runs = []
    counts = {"steps": 0, "not_convex": 0, "multi_minimum": 0, "infeasible": 0}
    agree = 0.0
    timing_steps = None
    for d, label in enumerate(labels):
        front = axle_machines(records.designs, records.maps, d, 0)
        rear = axle_machines(records.designs, records.maps, d, 1)
        for cycle in cycles:
            t_w, w_w, dt = traction_steps(inputs, records, d, cycle)
            optimum, found, bent, multi, diff = measure_steps(
                t_w, w_w, front, rear, cand_steps, cand_refine
            )
            ok = ~np.isnan(optimum)
            agree = max(agree, diff)
            counts["steps"] += int(ok.sum())
            counts["infeasible"] += int((~ok).sum())
            counts["not_convex"] += int(bent[ok].sum())
            counts["multi_minimum"] += int(multi[ok].sum())
            e_opt = float((optimum[ok] * dt[ok]).sum())
            excess = found[ok] - optimum[ok, None]  # W, >= 0 up to rounding
            rel_step = 100.0 * excess / optimum[ok, None]
            runs.append(
                {
                    **label,
                    "cycle": cycle.name,
                    "steps": int(ok.sum()),
                    "optimum_traction_j": e_opt,
                    "cycle_excess_pct": (
                        100.0 * (excess * dt[ok, None]).sum(axis=0) / e_opt
                    ).tolist(),
                    "worst_step_pct": rel_step.max(axis=0, initial=0.0).tolist(),
                    "least_excess_w": excess.min(axis=0, initial=0.0).tolist(),
                }
            )
            preferred = label == {"topology": "DM-DA", "total_kw": 120.0, "front_share": 0.5}
            if cycle.name.lower().startswith("wltc") and (timing_steps is None or preferred):
                timing_steps = (t_w[ok], w_w[ok], front, rear, label, cycle.name)
    summary = []
    for q, (steps, refine) in enumerate(CANDIDATES):
        cycle_pct = np.array([r["cycle_excess_pct"][q] for r in runs])
        step_pct = np.array([r["worst_step_pct"][q] for r in runs])
        least = min(r["least_excess_w"][q] for r in runs)
        summary.append(
            {
                "split_steps": steps,
                "split_refine": refine,
                "evaluations": evaluations(steps, refine),
                "cycle_excess_pct_worst": float(cycle_pct.max()),
                "cycle_excess_pct_mean": float(cycle_pct.mean()),
                "worst_step_pct": float(step_pct.max()),
                "least_step_excess_w": float(least),
                "meets": bool(
                    cycle_pct.max() <= CYCLE_LIMIT_PCT and step_pct.max() <= STEP_LIMIT_PCT
                ),
            }
        )
    timing = None
    if timing_steps is not None:
        t_w, w_w, front, rear, label, cycle_name = timing_steps
        for row, (steps, refine) in zip(summary, CANDIDATES, strict=True):
            row["ns_per_call"] = time_per_call(
                t_w, w_w, front, rear, SplitSearch(steps, refine), seconds
            )
        timing = {
            "design": label,
            "cycle": cycle_name,
            "steps": int(t_w.size),
            "exact_ns_per_call": time_per_call(t_w, w_w, front, rear, None, seconds),
        }
    meeting = [row for row in summary if row["meets"]]
    cheapest = min(meeting, key=lambda r: (r["evaluations"], r["split_steps"]), default=None)
    return {
        "map": name,
        "map_title": vehicle.central_map.name,
        "designs": len(labels),
        "cycles": [c.name for c in cycles],
        "steps": counts["steps"],
        "steps_without_feasible_share": counts["infeasible"],
        "not_convex_share": counts["not_convex"] / max(counts["steps"], 1),
        "multi_minimum_share": counts["multi_minimum"] / max(counts["steps"], 1),
        "power_functions_max_difference_w": agree,
        "candidates": summary,
        "cheapest_meeting": None
        if cheapest is None
        else [cheapest["split_steps"], cheapest["split_refine"]],
        "timing": timing,
        "runs": runs,
    }


def machine_info() -> dict:
    model = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "nproc": os.cpu_count(),
        "cpu_model": model or platform.processor() or platform.machine(),
        "numba_threads": numba.get_num_threads(),
        "python": platform.python_version(),
        "numba": numba.__version__,
        "evpowertrain": evpt.__version__,
    }


def print_map(result: dict) -> None:
    print(
        f"\nmap {result['map']} ({result['map_title']}): {result['designs']} designs x "
        f"{len(result['cycles'])} cycles, {result['steps']:,} traction steps with both axles "
        f"driven ({result['steps_without_feasible_share']} more without a feasible share)"
    )
    print(
        f"  power not convex over its breakpoints: {100 * result['not_convex_share']:.2f} % of "
        f"steps; more than one local minimum: {100 * result['multi_minimum_share']:.2f} %"
    )
    print(
        f"  axle_traction_power_w vs _split_power at the breakpoints: largest difference "
        f"{result['power_functions_max_difference_w']:.2e} W"
    )
    timing = result["timing"]
    if timing:
        print(
            f"  timing on {timing['design']['topology']} {timing['design']['total_kw']:g} kW, "
            f"front {timing['design']['front_share']:g}, {timing['cycle']} "
            f"({timing['steps']} steps); exact optimum {timing['exact_ns_per_call']:.0f} ns/call"
        )
    print(
        "  | steps | refine | evaluations | cycle excess, worst % | mean % | worst step % "
        "| ns/call | meets |"
    )
    print("  | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    for row in result["candidates"]:
        ns = row.get("ns_per_call")
        print(
            f"  | {row['split_steps']} | {row['split_refine']} | {row['evaluations']} | "
            f"{row['cycle_excess_pct_worst']:.4f} | {row['cycle_excess_pct_mean']:.4f} | "
            f"{row['worst_step_pct']:.3f} | {'' if ns is None else f'{ns:.0f}'} | "
            f"{'yes' if row['meets'] else 'no'} |"
        )
    cheapest = result["cheapest_meeting"]
    print(
        f"  cheapest meeting cycle <= {CYCLE_LIMIT_PCT} % and step <= {STEP_LIMIT_PCT} %: "
        + ("none" if cheapest is None else f"({cheapest[0]}, {cheapest[1]})")
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--map",
        action="append",
        dest="maps",
        metavar="NAME",
        help="central machine map (packaged name); repeat for more; default: the vehicle's",
    )
    parser.add_argument("--totals", type=float, nargs="+", default=list(TOTALS_KW))
    parser.add_argument("--front-shares", type=float, nargs="+", default=list(FRONT_SHARES))
    parser.add_argument("--seconds", type=float, default=0.6, help="timing per candidate (s)")
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    args = parser.parse_args(argv)
    if args.seconds <= 0 or any(not 0.0 < s < 1.0 for s in args.front_shares):
        parser.error("--seconds must be > 0 and --front-shares within (0, 1)")
    machine = machine_info()
    print(
        f"machine: {machine['nproc']} CPUs ({machine['cpu_model']}), numba {machine['numba']}, "
        f"python {machine['python']}"
    )
    print(
        f"designs: {', '.join(TOPOLOGIES)} x total {args.totals} kW x front share "
        f"{args.front_shares}; excess over the exact optimum, on the same steps"
    )
    results = []
    for name in args.maps or [None]:
        result = measure_map(name, args.totals, args.front_shares, args.seconds)
        print_map(result)
        results.append(result)
    if args.json:
        doc = {
            "machine": machine,
            "limits_pct": {"cycle": CYCLE_LIMIT_PCT, "step": STEP_LIMIT_PCT},
            "candidates": [list(c) for c in CANDIDATES],
            "maps": results,
        }
        Path(args.json).write_text(json.dumps(doc, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
