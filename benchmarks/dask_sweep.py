"""Sweeps on Dask against a serial run, side by side in one run on this machine.

    python benchmarks/dask_sweep.py                  # 2 million and 20 million SM-SA designs
    python benchmarks/dask_sweep.py --small          # a quick look (200,000 and 2 million)

Each measurement runs in a fresh process (so that its peak RSS is its own), of the paper
study's unladen SM-SA problem over a uniform grid of N^3 designs (`sweep.sweep_in_chunks`):

- serial: in one process on one engine thread (NUMBA_NUM_THREADS=1), no cluster;
- in-process: in one process on all the machine's engine threads (numba's), no cluster;
- cluster: a local Dask cluster of 2 worker processes, one engine thread each.

It prints, for each: wall time, designs/s, the client's peak RSS (MB), and for the cluster the
speed-up over serial and the overhead per chunk ((cluster wall time x workers - serial time) /
chunks: what a chunk costs beyond its designs' engine time). The 20-million cluster run is for
the client's memory, which must not grow with the grid.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time


def _cpu() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or "unknown"


def measure(points: int, mode: str, chunk_size: int) -> dict:
    """One measurement, in this process (the child's work)."""
    import resource

    import numpy as np

    from evpowertrain.evaluation import warm_engine
    from evpowertrain.optimisation.run import problem_for
    from evpowertrain.optimisation.study import load_study
    from evpowertrain.optimisation.sweep import grid_axes, grid_size, sweep_in_chunks
    from evpowertrain.parallel import Place, open_executor

    study = load_study("paper")
    problem = problem_for(study, study.cases[0], "SM-SA")
    axes = grid_axes(problem.space, points, limit=None)
    warm_engine()
    where = Place(workers=2) if mode == "cluster" else Place(workers=1)
    started = time.perf_counter()
    with open_executor(where, setup=warm_engine) as executor:
        up = time.perf_counter()
        result = sweep_in_chunks(problem, axes, executor, chunk_size)
        done = time.perf_counter()
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {
        "mode": mode,
        "designs": grid_size(axes),
        "chunks": -(-grid_size(axes) // chunk_size),
        "start_s": up - started,
        "sweep_s": done - up,
        "rate": grid_size(axes) / (done - up),
        "client_peak_rss_mb": rss_mb,
        "front": len(result.x),
        "front_sum": float(np.sum(result.f)),
    }


def child(points: int, mode: str, chunk_size: int) -> dict:
    env = dict(os.environ)
    if mode == "serial":
        env["NUMBA_NUM_THREADS"] = "1"
    out = subprocess.run(
        [sys.executable, __file__, "--child", mode, str(points), str(chunk_size)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--small", action="store_true", help="200,000 and 2 million designs")
    parser.add_argument("--chunk-size", type=int, default=100_000)
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        mode, points, chunk = args.child
        print(json.dumps(measure(int(points), mode, int(chunk))))
        return
    small, large = (59, 127) if args.small else (127, 272)  # N^3: ~0.2/2 or ~2/20 million
    print(f"CPU: {_cpu()}, {os.cpu_count()} logical CPUs; chunk size {args.chunk_size:,}")
    rows = [child(small, mode, args.chunk_size) for mode in ("serial", "in-process", "cluster")]
    rows.append(child(large, "cluster", args.chunk_size))
    serial = rows[0]
    same = all(
        r["front"] == serial["front"] and r["front_sum"] == serial["front_sum"] for r in rows[1:3]
    )
    print(f"same front serial / in-process / cluster: {same}")
    print(
        f"{'mode':<11} {'designs':>11} {'chunks':>6} {'start s':>8} {'sweep s':>8} "
        f"{'designs/s':>10} {'speed-up':>8} {'chunk ms':>8} {'client RSS MB':>13}"
    )
    for r in rows:
        speedup = overhead = ""
        if r["mode"] == "cluster" and r["designs"] == serial["designs"]:
            speedup = f"{serial['sweep_s'] / r['sweep_s']:.2f}"
            per_chunk = (r["sweep_s"] * 2 - serial["sweep_s"]) / r["chunks"]
            overhead = f"{1000 * per_chunk:.0f}"
        print(
            f"{r['mode']:<11} {r['designs']:>11,} {r['chunks']:>6} {r['start_s']:>8.2f} "
            f"{r['sweep_s']:>8.1f} {r['rate']:>10,.0f} {speedup:>8} {overhead:>8} "
            f"{r['client_peak_rss_mb']:>13.0f}"
        )


if __name__ == "__main__":
    main()
