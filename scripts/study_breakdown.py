"""Where `evpt study paper` spends its time: the run's wall and CPU seconds, and those of the
optimisations (with their engine calls and checkpoint writes), the sweeps and the report.

    python scripts/study_breakdown.py OUT      # runs `evpt study paper --out OUT --overwrite`

It wraps the workflow's functions with timers (no profiler), so it runs on any tree of this
layout: with a tree's own Python it times that tree (used for issue 11 item 5, before/after).
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections import defaultdict

import evpowertrain.optimisation.checkpoint as checkpoint
import evpowertrain.optimisation.problem as problem
import evpowertrain.workflow as workflow
from evpowertrain.cli import run

spent: dict[str, float] = defaultdict(float)
calls: dict[str, int] = defaultdict(int)
optimising = [False]


def timed(name: str, fn, only_optimising: bool = False):
    """`fn` adding its seconds to `spent[name]` (with `only_optimising`: inside the
    optimisations only, so that the sweeps' engine calls are not counted)."""

    def wrapper(*args, **kwargs):
        if only_optimising and not optimising[0]:
            return fn(*args, **kwargs)
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[name] += time.perf_counter() - start
            calls[name] += 1

    return wrapper


def flagged(fn):
    def wrapper(*args, **kwargs):
        optimising[0] = True
        try:
            return fn(*args, **kwargs)
        finally:
            optimising[0] = False

    return wrapper


def main(out: str) -> None:
    workflow.run_optimisations = timed("optimisations", flagged(workflow.run_optimisations))
    workflow.sweep_check = timed("sweeps", workflow.sweep_check)
    workflow.write_report = timed("report", workflow.write_report)
    checkpoint.write = timed("checkpoint writes", checkpoint.write)
    engine = "optimiser engine calls"
    problem.metrics = timed(engine, problem.metrics, only_optimising=True)
    try:
        import evpowertrain.optimisation.lockstep as lockstep
    except ImportError:  # a tree from before the lockstep runs
        pass
    else:
        lockstep.metrics = timed(engine, lockstep.metrics, only_optimising=True)
    start, cpu = time.perf_counter(), os.times()
    code = run(["study", "paper", "--out", out, "--overwrite"])
    after = os.times()
    parts = {k: {"seconds": round(v, 2), "calls": calls[k]} for k, v in spent.items()}
    print(
        json.dumps(
            {
                "exit": code,
                "wall_s": round(time.perf_counter() - start, 2),
                "cpu_user_s": round(after.user - cpu.user, 2),
                "cpu_sys_s": round(after.system - cpu.system, 2),
                **parts,
            }
        )
    )


if __name__ == "__main__":
    main(sys.argv[1])
