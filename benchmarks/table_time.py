"""Time of `evaluate`'s result table beside the engine's, for one batch per preset topology.

    python benchmarks/table_time.py [--designs 2000] [--repeats 15] [--json]

For each preset, a batch of `--designs` designs (the benchmark's, see throughput.py) is run
through the engine once (CADC, NEDC, 0-100 km/h); then `metrics_table`, which builds the tidy
table from those runs, is timed with the failure reasons (`reasons=True`, what `evaluate` does
by default) and without them, and the engine calls themselves are timed. Each figure is the
fastest of `--repeats` calls (the least disturbed by other work on the machine). With a tree
whose `metrics_table` takes no `reasons` (before issue 11 item 4) only the first is measured.
"""

from __future__ import annotations

import argparse
import inspect
import json
import sys
import time
from pathlib import Path

import evpowertrain as evpt
from evpowertrain import engine, evaluation

sys.path.insert(0, str(Path(__file__).parent))
from throughput import design_batch  # noqa: E402


def fastest(call, repeats: int) -> float:
    """The least wall time of `repeats` calls (after one untimed call), in seconds."""
    call()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return best


def measure(designs: int, repeats: int) -> dict:
    vehicle = evpt.load_vehicle()
    cadc, nedc = evpt.load_cycle("cadc"), evpt.load_cycle("nedc")
    has_switch = "reasons" in inspect.signature(evaluation.metrics_table).parameters
    rows = {}
    for preset in evpt.PRESETS:
        batch = design_batch(vehicle, preset, designs)
        inputs = evaluation.engine_inputs(vehicle, batch)

        def runs(inputs=inputs):
            return (
                engine.run_cycle(inputs, cadc),
                engine.run_cycle(inputs, nedc),
                *engine.accel_time(inputs),
            )

        done = runs()
        row = {
            "engine_ms": 1e3 * fastest(runs, max(3, repeats // 5)),
            "table_ms": 1e3
            * fastest(
                lambda b=batch, i=inputs, d=done: evaluation.metrics_table(vehicle, b, i, *d),
                repeats,
            ),
        }
        if has_switch:
            row["table_without_reasons_ms"] = 1e3 * fastest(
                lambda b=batch, i=inputs, d=done: evaluation.metrics_table(
                    vehicle, b, i, *d, reasons=False
                ),
                repeats,
            )
        main, ranged, status, _ = done[0], done[1], done[3], done[4]
        feasible = (main.status == engine.OK) & (ranged.status == engine.OK) & (status == engine.OK)
        row["infeasible_share"] = float(1.0 - feasible.mean())
        rows[preset] = {k: round(v, 3) for k, v in row.items()}
    return {"designs": designs, "repeats": repeats, "rows": rows}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--designs", type=int, default=2000, help="designs per batch")
    parser.add_argument("--repeats", type=int, default=15, help="timed calls per figure")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    if args.designs < 1 or args.repeats < 1:
        parser.error("--designs and --repeats must be >= 1")
    result = measure(args.designs, args.repeats)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"fastest of {args.repeats} calls, batches of {args.designs} designs (ms):")
    print(f"  {'preset':7s} {'engine':>9s} {'table':>8s} {'no reasons':>11s} {'infeasible':>10s}")
    for preset, row in result["rows"].items():
        without = row.get("table_without_reasons_ms")
        print(
            f"  {preset:7s} {row['engine_ms']:9.1f} {row['table_ms']:8.2f} "
            f"{'-' if without is None else f'{without:.2f}':>11s} "
            f"{100 * row['infeasible_share']:9.0f} %"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
