"""The 0-100 km/h run: ns per design of the block kernel and the reference, side by side in one
run, at 1 and 2 threads, on batches of the packaged LEAF (median of repeats).

    .venv/bin/python benchmarks/accel_speed.py [--repeats 15] [--sizes 2000 20000]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numba

import evpowertrain as evpt
from evpowertrain import engine
from evpowertrain.evaluation import engine_inputs

sys.path.insert(0, str(Path(__file__).parent))
from throughput import design_batch  # noqa: E402


def ns_per_design(inputs: engine.EngineInputs, kernel: str, repeats: int) -> float:
    """Median wall time of `repeats` runs (after one warm-up) over the batch, ns per design."""
    engine.accel_time(inputs, kernel)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        engine.accel_time(inputs, kernel)
        times.append(time.perf_counter() - start)
    return statistics.median(times) / len(inputs) * 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--sizes", type=int, nargs="+", default=[2000, 20000])
    parser.add_argument("--presets", nargs="+", default=["SM-SA", "DM-DA"])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} CPUs")
    vehicle = evpt.load_vehicle()
    print(f"{'preset':7} {'designs':>7} {'threads':>7} {'block ns':>9} {'ref ns':>9} {'ratio':>6}")
    for preset in args.presets:
        for size in args.sizes:
            inputs = engine_inputs(vehicle, design_batch(vehicle, preset, size))
            for threads in args.threads:
                numba.set_num_threads(threads)
                # Interleaved so that both kernels see the same machine load.
                block, reference = [], []
                for _ in range(3):
                    block.append(ns_per_design(inputs, "block", args.repeats))
                    reference.append(ns_per_design(inputs, "reference", args.repeats))
                b, r = statistics.median(block), statistics.median(reference)
                print(f"{preset:7} {size:7d} {threads:7d} {b:9.1f} {r:9.1f} {r / b:6.2f}")


if __name__ == "__main__":
    main()
