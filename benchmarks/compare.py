"""Throughput of two source trees side by side: an old one against this one, in one run.

    python benchmarks/compare.py /path/to/old/tree [--rounds 5] [--designs 2000] [--seconds 3]

Each tree's own `benchmarks/throughput.py --json --no-fastsim` (with `--no-sweep` where the
tree's benchmark has it: the headline figures only) runs in a subprocess with that
tree's Python (`OLD/.venv/bin/python` unless `--old-python` says otherwise; this one's is the
running interpreter), so each benchmark imports its own tree's modules. The two alternate,
old-new then new-old (so that neither always runs first), for `--rounds` rounds; the table
gives the per-topology median design evaluations per second of each, their ratio new/old, and
the median of the rounds' own new/old ratios ("per round"), with the CPU steal and load average
of each run (a shared virtual machine is slower while the hypervisor or other users take time
away: compare medians of interleaved rounds, not single runs).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def load_average() -> float | None:
    """The 1-minute load average (runnable processes), or None off Linux."""
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except OSError:
        return None


def run_tree(
    python: str, tree: Path, designs: int, seconds: float, threads: int | None = None
) -> dict:
    """One `throughput.py --json --no-fastsim` run of `tree` with `python` (on `threads` numba
    threads, or all): its JSON object, with the load average when it started."""
    load = load_average()
    script = tree / "benchmarks" / "throughput.py"
    env = dict(os.environ)
    if threads:
        env["NUMBA_NUM_THREADS"] = str(threads)
    args = ["--json", "--no-fastsim", "--designs", str(designs), "--seconds", str(seconds)]
    if "--no-sweep" in script.read_text():  # a tree whose benchmark also sweeps batch sizes
        args.append("--no-sweep")
    done = subprocess.run(
        [python, str(script), *args], capture_output=True, text=True, cwd=tree, env=env
    )
    if done.returncode != 0:
        raise SystemExit(f"{script} failed ({done.returncode}):\n{done.stderr}")
    return {**json.loads(done.stdout), "load_before": load}


def compare(runs: dict[str, list[dict]]) -> dict:
    """Median rates of each tree over its runs, their ratio new/old, and the median of the
    rounds' own ratios (each round's two runs are neighbours in time, so a slow drift of the
    machine's load cancels in them)."""
    rows = {}
    presets = list(runs["old"][0]["designs_per_s"])
    metrics = [(p, lambda r, p=p: r["designs_per_s"][p]) for p in presets] + [
        ("steps/s (UDDS)", lambda r: r["steps_per_s"]),
        ("steps/s, 1 thread", lambda r: r["steps_per_s_one_thread"]),
    ]
    for name, get in metrics:
        old = statistics.median(get(r) for r in runs["old"])
        new = statistics.median(get(r) for r in runs["new"])
        paired = statistics.median(
            get(n) / get(o) for o, n in zip(runs["old"], runs["new"], strict=True)
        )
        rows[name] = {"old": old, "new": new, "ratio": new / old, "paired_ratio": paired}
    steal = {tree: [r.get("cpu_steal_share") for r in rs] for tree, rs in runs.items()}
    load = {tree: [r["load_before"] for r in rs] for tree, rs in runs.items()}
    return {"rows": rows, "cpu_steal_share": steal, "load_before": load}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("old", type=Path, help="the old source tree (with benchmarks/)")
    parser.add_argument("--old-python", help="its Python (default OLD/.venv/bin/python)")
    parser.add_argument("--rounds", type=int, default=5, help="old/new pairs")
    parser.add_argument("--designs", type=int, default=2000, help="designs per batch")
    parser.add_argument("--seconds", type=float, default=3.0, help="minimum timed seconds")
    parser.add_argument("--threads", type=int, help="numba threads of both (default: all)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    old_tree = args.old.resolve()
    old_python = args.old_python or str(old_tree / ".venv" / "bin" / "python")
    trees = {"old": (old_python, old_tree), "new": (sys.executable, HERE)}
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    for i in range(args.rounds):
        for tree in ("old", "new") if i % 2 == 0 else ("new", "old"):
            python, root = trees[tree]
            runs[tree].append(run_tree(python, root, args.designs, args.seconds, args.threads))
            last = runs[tree][-1]
            print(
                f"round {i + 1} {tree}: {last['designs_per_s']}, steal "
                f"{last.get('cpu_steal_share')}, load {last['load_before']}",
                file=sys.stderr,
            )
    result = compare(runs)
    result.update(
        rounds=args.rounds,
        designs=args.designs,
        seconds=args.seconds,
        threads=args.threads,
    )
    result["trees"] = {tree: str(root) for tree, (_, root) in trees.items()}
    if args.json:
        print(json.dumps(result))
        return 0
    threads = f", {args.threads} numba thread(s)" if args.threads else ""
    print(f"median of {args.rounds} interleaved rounds (batches of {args.designs}{threads}):")
    header = f"{'':18s} {'old /s':>12s} {'new /s':>12s} {'new/old':>8s} {'per round':>10s}"
    print(header)
    for name, row in result["rows"].items():
        print(
            f"{name:18s} {row['old']:>12,.0f} {row['new']:>12,.0f} {row['ratio']:>8.3f} "
            f"{row['paired_ratio']:>10.3f}"
        )
    for tree, steal in result["cpu_steal_share"].items():
        shares = ", ".join("-" if s is None else f"{100 * s:.0f} %" for s in steal)
        loads = ", ".join("-" if x is None else f"{x:.2f}" for x in result["load_before"][tree])
        print(f"{tree} runs: CPU steal {shares}; load average at start {loads}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
