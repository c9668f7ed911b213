"""Certify a saved paper run's fronts against ever finer grids (optimisation/certify.py).

    python scripts/certify_paper.py RESULTS_DIR [--workers N] [--levels L] [--band B]

reads RESULTS_DIR/fronts.csv (from `evpt study paper --out RESULTS_DIR`) and writes
RESULTS_DIR/certify_check.csv (one row per case, topology and level) and
RESULTS_DIR/certify_front.csv (the finest level's fronts), printing the time taken.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import pandas as pd


def main(argv: list[str] | None = None) -> int:
    from evpowertrain.errors import EvptError
    from evpowertrain.optimisation import certify
    from evpowertrain.optimisation.study import load_study
    from evpowertrain.parallel import open_executor, place

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, help="a folder of `evpt study paper --out`")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (1: here)")
    parser.add_argument(
        "--levels", type=int, default=None, help="grid levels, >= 2 (default: by topology)"
    )
    parser.add_argument("--band", type=float, default=certify.BAND, help="near-front band")
    parser.add_argument("--case", action="append", default=None, help="only this case")
    parser.add_argument("--topology", action="append", default=None, help="only this one")
    args = parser.parse_args(argv)
    try:
        fronts_csv = args.results / "fronts.csv"
        if not fronts_csv.is_file():
            raise EvptError(f"{fronts_csv} is not a file: run `evpt study paper --out DIR` first")
        fronts = pd.read_csv(fronts_csv)
        study = load_study("paper")
        started = time.perf_counter()

        def progress(label: str, level: int, done: int, total: int) -> None:
            if done == total:
                took = time.perf_counter() - started
                print(f"  {label} level {level}: {total:,} designs ({took:.0f} s)", flush=True)

        with open_executor(place(workers=args.workers)) as executor:
            front, check = certify.certify(
                study,
                fronts,
                executor,
                levels=args.levels,
                band=args.band,
                cases=args.case,
                topologies=args.topology,
                on_progress=progress,
            )
    except EvptError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    check.to_csv(args.results / "certify_check.csv", index=False)
    front.to_csv(args.results / "certify_front.csv", index=False)
    took = time.perf_counter() - started
    shown = check[
        ["case", "topology", "level", "method", "evaluated", "hv_reference", "difference"]
        + ["grid_error", "grid_error_extrapolated", "seconds"]
    ]
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(shown.to_string(index=False))
    print(f"certified {len(check)} levels in {took:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
