"""Speed of the reference kernels (one design at a time: traces, tests, designs with gears) and
of the 0-100 km/h kernels, on one numba thread, for the tree it is run from.

    python benchmarks/reference_kernels.py [--designs 400] [--rounds 5]

Prints, for SM-SA and DM-DA (the case study's sizes): the cycle reference kernel's ns per
design and CADC step, and the 0-100 km/h run's ms per 2000 designs on the reference and the
block kernel; each the best of `--rounds`. It uses only what the code before issue 20 has too
(`run_cycle`, `accel_time`, `default_design`), so an old tree runs it as it is:
`PYTHONPATH=OLD/src python benchmarks/reference_kernels.py`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numba

import evpowertrain as evpt
from evpowertrain import engine
from evpowertrain.evaluation import engine_inputs

sys.path.insert(0, str(Path(__file__).parent))
from table_time import fastest  # noqa: E402  (the least time of repeated calls)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--designs", type=int, default=400, help="designs in the cycle batch")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    numba.set_num_threads(1)
    leaf = evpt.load_vehicle()
    cycle = evpt.load_cycle("cadc")
    steps = cycle.time_s.size - 1
    for topology in ("SM-SA", "DM-DA"):
        design = evpt.default_design(leaf, topology)
        batch = engine_inputs(leaf, evpt.DesignBatch.from_designs([design] * args.designs))
        seconds = fastest(
            lambda b=batch: engine.run_cycle(b, cycle, kernel="reference"), args.rounds
        )
        per_step = seconds / (args.designs * steps) * 1e9
        accel = engine_inputs(leaf, evpt.DesignBatch.from_designs([design] * 2000))
        times = {
            kernel: fastest(lambda a=accel, k=kernel: engine.accel_time(a, kernel=k), args.rounds)
            * 1e3
            for kernel in ("reference", "block")
        }
        print(
            f"{topology}: cycle reference {per_step:.1f} ns a design-step; 0-100 km/h "
            f"reference {times['reference']:.2f} ms, block {times['block']:.2f} ms / 2000 designs"
        )


if __name__ == "__main__":
    main()
