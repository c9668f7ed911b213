"""Throughput of the batch evaluator, beside FASTSim 3.1 in the same run.

    python benchmarks/throughput.py [--designs 2000] [--seconds 3] [--json]

Design evaluations per second: for each preset topology, a batch of `--designs` designs
(machine power, gear ratio and battery drawn around the case study, fixed seed) is handed to
`evpowertrain.evaluation` with the packaged LEAF vehicle; one evaluation is CADC + NEDC + the
0-100 km/h run + mass, cost and the result table, exactly what an optimiser gets. Batches
repeat until `--seconds` have passed; the first (compiling) call is not timed.

Vehicle-cycle steps per second: the SM-SA batch over UDDS through the engine alone
(`engine.run_cycle`), counting the cycle's time points per design as FASTSim counts them, on
all cores and on one thread. FASTSim (`pip install fastsim==3.1.0`, or the `bench` extra)
simulates its packaged 2016 Nissan Leaf over UDDS in the same process; see fastsim_udds.py.
FASTSim runs one vehicle on one thread, so `ratio_one_thread_to_fastsim` is the
like-for-like figure and `ratio_to_fastsim` what a user of this machine gets. On Linux,
`cpu_steal_share` is the share of CPU time the hypervisor took away during the run: on a
shared virtual machine the figures are only comparable between runs with little steal.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numba
import numpy as np

import evpowertrain as evpt
from evpowertrain import engine
from evpowertrain.evaluation import engine_inputs
from evpowertrain.model.design import DesignBatch

sys.path.insert(0, str(Path(__file__).parent))


def design_batch(vehicle, preset: str, n: int, seed: int = 1) -> DesignBatch:
    """n designs of `preset` spread around the case study (total 50-120 kW)."""
    rng = np.random.default_rng(seed)
    topo = evpt.topology(preset)
    cs = vehicle.case_study
    total = rng.uniform(50.0, 120.0, n)
    both = topo.front != evpt.AxleDrive.NONE and topo.rear != evpt.AxleDrive.NONE
    front_share = rng.uniform(0.3, 0.7, n) if both else float(topo.front != evpt.AxleDrive.NONE)
    per_front = total * front_share / max(topo.front.machines, 1)
    per_rear = total * (1.0 - front_share) / max(topo.rear.machines, 1)
    return DesignBatch.for_topology(
        topo,
        front_kw=per_front,
        rear_kw=per_rear,
        front_ratio=rng.uniform(6.0, 9.5, n),
        rear_ratio=rng.uniform(6.0, 9.5, n),
        cells_series=cs.cells_series,
        cells_parallel=rng.uniform(1.5, 3.0, n),
    )


def timed(call, min_seconds: float) -> tuple[int, float]:
    """Call repeatedly (after one untimed warm-up) for at least min_seconds: (calls, seconds)."""
    call()
    calls, start = 0, time.perf_counter()
    while True:
        call()
        calls += 1
        seconds = time.perf_counter() - start
        if calls >= 3 and seconds >= min_seconds:
            return calls, seconds


def cpu_times() -> tuple[float, float] | None:
    """(all, steal) CPU jiffies from /proc/stat, or None off Linux. Steal is time the
    hypervisor gave this virtual machine's CPUs to someone else."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    except OSError:
        return None
    values = [float(v) for v in fields]
    return sum(values[:8]), values[7] if len(values) > 7 else 0.0


def measure(n_designs: int, min_seconds: float, with_fastsim: bool) -> dict:
    before = cpu_times()
    # FASTSim first, on a quiet machine, before numba's worker threads exist.
    fastsim = None
    if with_fastsim:
        from fastsim_udds import fastsim_udds_steps_per_s

        fastsim = fastsim_udds_steps_per_s(min_seconds)
    vehicle = evpt.load_vehicle()
    cadc, nedc, udds = (evpt.load_cycle(c) for c in ("cadc", "nedc", "udds"))
    result: dict = {"designs_per_s": {}}
    feasible_share = {}
    for preset in evpt.PRESETS:
        batch = design_batch(vehicle, preset, n_designs)
        calls, seconds = timed(lambda b=batch: evpt.evaluate(vehicle, b, cadc, nedc), min_seconds)
        result["designs_per_s"][preset] = round(n_designs * calls / seconds)
        feasible_share[preset] = float(evpt.evaluate(vehicle, batch, cadc, nedc)["feasible"].mean())

    inputs = engine_inputs(vehicle, design_batch(vehicle, "SM-SA", n_designs))
    points = udds.time_s.size
    calls, seconds = timed(lambda: engine.run_cycle(inputs, udds), min_seconds)
    result["steps_per_s"] = round(n_designs * points * calls / seconds)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    calls, seconds = timed(lambda: engine.run_cycle(inputs, udds), min_seconds)
    numba.set_num_threads(threads)
    result["steps_per_s_one_thread"] = round(n_designs * points * calls / seconds)

    result["fastsim_steps_per_s"] = None
    result["ratio_to_fastsim"] = None
    if fastsim:
        result["fastsim_steps_per_s"] = round(fastsim["steps_per_s"])
        result["ratio_to_fastsim"] = round(result["steps_per_s"] / fastsim["steps_per_s"], 1)
        result["ratio_one_thread_to_fastsim"] = round(
            result["steps_per_s_one_thread"] / fastsim["steps_per_s"], 1
        )
        result["fastsim"] = {
            k: fastsim[k] for k in ("fastsim_version", "vehicle", "cycle", "steps")
        }
    after = cpu_times()
    if before and after and after[0] > before[0]:
        result["cpu_steal_share"] = round((after[1] - before[1]) / (after[0] - before[0]), 3)
    result["batch_designs"] = n_designs
    result["feasible_share"] = feasible_share
    result["machine"] = {
        "cpus": os.cpu_count(),
        "numba_threads": threads,
        "python": platform.python_version(),
        "numba": numba.__version__,
        "evpowertrain": evpt.__version__,
        "processor": platform.machine(),
    }
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--designs", type=int, default=2000, help="designs per batch")
    parser.add_argument("--seconds", type=float, default=3.0, help="minimum timed seconds")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--no-fastsim", action="store_true", help="skip the FASTSim reference")
    args = parser.parse_args(argv)
    if args.designs < 1 or args.seconds <= 0:
        parser.error("--designs must be >= 1 and --seconds > 0")
    try:
        result = measure(args.designs, args.seconds, not args.no_fastsim)
    except ImportError as exc:
        print(f"error: {exc} (or pass --no-fastsim)", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"design evaluations per second (CADC + NEDC + 0-100, batches of {args.designs}):")
    for preset, rate in result["designs_per_s"].items():
        print(f"  {preset:7s} {rate:>10,}")
    print(
        f"vehicle-cycle steps per second (UDDS): {result['steps_per_s']:,} on "
        f"{result['machine']['numba_threads']} threads, "
        f"{result['steps_per_s_one_thread']:,} on one"
    )
    if "cpu_steal_share" in result:
        print(
            f"CPU time taken by the hypervisor during the run (steal): "
            f"{100 * result['cpu_steal_share']:.0f} %"
        )
    if result["fastsim_steps_per_s"]:
        print(
            f"FASTSim {result['fastsim']['fastsim_version']} (UDDS, one vehicle): "
            f"{result['fastsim_steps_per_s']:,} steps/s; ratio {result['ratio_to_fastsim']} "
            f"(one thread: {result['ratio_one_thread_to_fastsim']})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
