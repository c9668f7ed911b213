"""Throughput of the batch evaluator: both cycle kernels, one and two threads, over batch
sizes, beside FASTSim 3.1 in the same run.

    python benchmarks/throughput.py [--designs 2000] [--batch-sizes 64,256,1000,4000,16000,100000]
        [--threads 1,2] [--seconds 1] [--cpu NAME] [--json] [--figure PATH] [--no-fastsim]

A design evaluation is CADC + NEDC + the 0-100 km/h run of one design of the packaged LEAF
(machine power, gear ratio and battery drawn around the case study, fixed seed; see
`design_batch`), the first (compiling) call untimed. It is measured two ways:

* as the optimiser gets it, `optimisation.objectives.metrics` (the engine and array
  arithmetic only, no table, no strings), for every topology, both cycle kernels ("block",
  the default, and "reference", the per-design kernel), each thread count of `--threads` and
  each batch size of `--batch-sizes` plus `--designs`: `sweep`;
* as `evaluate`'s result table (with its failure reasons), at `--designs` only: `table`.

The kernels (cycle and 0-100 km/h) are chosen with `metrics`' and `evaluate`'s `kernel=`; a
wrapper around `engine.run_cycle` checks that each call is made with it and times each CADC
call, which gives `ns_per_step_cadc`, the cycle kernel alone (`engine.run_cycle` on CADC)
in ns per design per CADC step (3143 steps). The two kernels' calls alternate at each point,
until each has run `--seconds` (at least one call), so that both see the same machine;
`ratios` is block over reference in evaluations/s at each point.

`acceptance` collects issue 11's targets at the `--designs` batch: the SM-SA and DM-DA
block/reference ratios at two threads, their evaluations/s (the table, as the targets were set)
and SM-SA's ns per CADC step on one thread, each with its target and whether it is met;
`acceptance_issue_14` issue 14's (SM-SA's table evaluations/s on two threads, its ns per CADC
step on one), the same way. `headline` gathers, per topology at `--designs`, what a reader
compares between machines: the table's evaluations/s (block kernel, two threads), the
optimiser's on one thread, ns per CADC design-step of both kernels on one thread, and the
block/reference ratios on one and two threads; the plain-text report prints it first.

`--cpu NAME` measures code compiled for another CPU on this one: it runs the benchmark with
NUMBA_CPU_NAME=NAME and NUMBA_CPU_FEATURES= (empty: the named CPU's own instruction sets; with
NUMBA_CPU_NAME alone numba keeps the host's, e.g. AVX-512 code tuned for Zen 3), as
engine/codegen.py explains. `cpu.target` says what the code was compiled for (`cpu`, where its
`features` come from) and what a loop over lanes compiles to there (`vector_registers`,
`gathers`), beside the processor it ran on (`model`, `llvm_cpu`, `simd_flags`).

Legacy keys, as before: `designs_per_s` (the table with the default kernel, all threads, at
`--designs`), `steps_per_s` and `steps_per_s_one_thread` (the SM-SA batch over UDDS through
`engine.run_cycle`, counting the cycle's time points per design as FASTSim counts them). FASTSim
(`pip install fastsim==3.1.0`, or the `bench` extra) simulates its packaged 2016 Nissan Leaf
over UDDS in the same process, first (see fastsim_udds.py); it runs one vehicle on one thread,
so `ratio_one_thread_to_fastsim` is the like-for-like figure. `cpu` gives the processor's model
and its SIMD flags from /proc/cpuinfo, and `cpu_steal_share` the share of CPU time the
hypervisor took away during the run (from /proc/stat): on a shared virtual machine the figures
are only comparable between runs with little steal. `--figure` draws the sweep
(plot_throughput.py, which also redraws it from a saved `--json` output).

The reference kernel makes the default sweep long (a DM-DA call on 100,000 designs takes about
110 s on one thread); `--batch-sizes` and `--seconds` shorten it, and `--no-sweep` leaves the
headline figures alone.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numba
import numpy as np

import evpowertrain as evpt
from evpowertrain import engine
from evpowertrain.engine import codegen
from evpowertrain.evaluation import engine_inputs
from evpowertrain.model.design import DesignBatch
from evpowertrain.optimisation import objectives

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


DEFAULT_BATCH_SIZES = (64, 256, 1000, 4000, 16000, 100_000)
KERNELS = ("block", "reference")
# CPU flags that say which vector instructions the cores have (x86; others report none).
SIMD_FLAGS = (
    "sse2",
    "sse4_1",
    "sse4_2",
    "avx",
    "avx2",
    "fma",
    "f16c",
    "avx512f",
    "avx512dq",
    "avx512cd",
    "avx512bw",
    "avx512vl",
    "avx512ifma",
    "avx512vbmi",
    "avx512_vnni",
    "avx512_bf16",
    "avx512_fp16",
    "amx_tile",
)
# Issue 11's acceptance targets: (key, comparison, target).
TARGETS = (
    ("sm_sa_ratio_2t", ">=", 4.0),
    ("dm_da_ratio_2t", ">=", 5.0),
    ("sm_sa_evals_per_s", ">=", 20_000.0),
    ("dm_da_evals_per_s", ">=", 6_000.0),
    ("sm_sa_ns_per_step_1t_cadc", "<=", 15.0),
)


# Issue 14's acceptance targets (AVX2 without fast gathers: Zen 3, or --cpu znver3).
TARGETS_ISSUE_14 = (
    ("sm_sa_evals_per_s", ">=", 20_000.0),
    ("sm_sa_ns_per_step_1t_cadc", "<=", 18.0),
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


class KernelChoice:
    """Times the `engine.run_cycle` calls over `timed_cycle` (seconds and design-steps) made
    while `use(kernel)` is open, by the evaluation asked for that kernel, and checks that each
    call is made with it."""

    def __init__(self, timed_cycle):
        self.original = engine.run_cycle
        self.timed_cycle = timed_cycle
        self.calls = 0
        self.cycle_seconds = 0.0
        self.cycle_design_steps = 0

    @contextlib.contextmanager
    def use(self, chosen: str):
        original = self.original

        @functools.wraps(original)
        def run_cycle(inputs, cycle, kernel="block"):
            if kernel != chosen:
                raise RuntimeError(f"asked for kernel {kernel!r} while measuring {chosen!r}")
            self.calls += 1
            if cycle is not self.timed_cycle:
                return original(inputs, cycle, kernel=chosen)
            start = time.perf_counter()
            run = original(inputs, cycle, kernel=chosen)
            self.cycle_seconds += time.perf_counter() - start
            self.cycle_design_steps += len(inputs) * (cycle.time_s.size - 1)
            return run

        engine.run_cycle = run_cycle
        try:
            yield
        finally:
            engine.run_cycle = original

    def take(self) -> tuple[int, float, int]:
        """(calls, CADC seconds, CADC design-steps) since the last take, and reset them."""
        out = (self.calls, self.cycle_seconds, self.cycle_design_steps)
        self.calls, self.cycle_seconds, self.cycle_design_steps = 0, 0.0, 0
        return out


def warm_up(call, choice: KernelChoice) -> None:
    """`call()` once with each kernel, untimed (it compiles), and check that it goes through
    `engine.run_cycle`, where the kernel is chosen."""
    for kernel in KERNELS:
        with choice.use(kernel):
            call(kernel)
        if choice.take()[0] == 0:
            raise RuntimeError("the evaluation did not go through engine.run_cycle")


def side_by_side(call, choice: KernelChoice, min_seconds: float) -> dict[str, dict]:
    """`call()` with each kernel in turn, alternating, until each has run for min_seconds (at
    least one call each; `warm_up` first, on a small batch). Per kernel: calls, seconds, and
    the CADC calls' seconds and design-steps."""
    spent = {k: {"calls": 0, "seconds": 0.0, "cycle_seconds": 0.0, "steps": 0} for k in KERNELS}
    order = list(KERNELS)
    while any(s["calls"] < 1 or s["seconds"] < min_seconds for s in spent.values()):
        for kernel in order:
            with choice.use(kernel):
                start = time.perf_counter()
                call(kernel)
                seconds = time.perf_counter() - start
            _, cycle_seconds, steps = choice.take()
            row = spent[kernel]
            row["calls"] += 1
            row["seconds"] += seconds
            row["cycle_seconds"] += cycle_seconds
            row["steps"] += steps
        order.reverse()  # neither kernel always runs first
    return spent


def cpu_times() -> tuple[float, float] | None:
    """(all, steal) CPU jiffies from /proc/stat, or None off Linux. Steal is time the
    hypervisor gave this virtual machine's CPUs to someone else."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    except OSError:
        return None
    values = [float(v) for v in fields]
    return sum(values[:8]), values[7] if len(values) > 7 else 0.0


def cpu_description() -> dict:
    """The processor's model and SIMD flags (/proc/cpuinfo, Linux) and LLVM's name for it."""
    model, flags = platform.processor() or platform.machine(), set()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and model in ("", platform.machine()):
                model = value.strip()
            elif key.strip() in ("flags", "Features") and not flags:
                flags = set(value.split())
    try:
        import llvmlite.binding as llvm

        llvm_cpu = llvm.get_host_cpu_name()
    except (ImportError, AttributeError):  # pragma: no cover - llvmlite comes with numba
        llvm_cpu = None
    return {
        "model": model,
        "simd_flags": [f for f in SIMD_FLAGS if f in flags],
        "simd_flags_missing": [f for f in SIMD_FLAGS if f not in flags],
        "llvm_cpu": llvm_cpu,
        "target": codegen.target(),
    }


def _get(node, *keys):
    """node[keys[0]][keys[1]]..., or None where a key is missing."""
    for key in keys:
        if not isinstance(node, dict) or key not in node:
            return None
        node = node[key]
    return node


def headline(result: dict) -> dict:
    """Per topology at the `--designs` batch: the table's evaluations/s (block kernel, two
    threads), the optimiser's evaluations/s (block, one thread), ns per CADC design-step (block
    and reference, one thread) and the block/reference ratios (one and two threads); None
    where this run did not measure one."""
    n = str(result["batch_designs"])
    out = {}
    for preset, by_kernel in result["sweep"].items():
        out[preset] = {
            "table_evals_per_s_2t": _get(result, "table", preset, "block", "2"),
            "evals_per_s_1t": _get(by_kernel, "block", "1", n, "evals_per_s"),
            "ns_per_step_1t_cadc": _get(by_kernel, "block", "1", n, "ns_per_step_cadc"),
            "reference_ns_per_step_1t_cadc": _get(
                by_kernel, "reference", "1", n, "ns_per_step_cadc"
            ),
            "ratio_1t": _get(result, "ratios", preset, "1", n),
            "ratio_2t": _get(result, "ratios", preset, "2", n),
        }
    return out


def _judged(values: dict, targets) -> dict:
    out = {}
    for key, sense, target in targets:
        value = values[key]
        met = None if value is None else (value >= target if sense == ">=" else value <= target)
        out[key] = {"value": value, "target": f"{sense} {target:g}", "met": met}
    return out


def acceptance_issue_14(result: dict) -> dict:
    """Issue 14's targets from this run's figures at the `--designs` batch, as `acceptance`;
    they are set for code compiled for AVX2 without fast gathers (`cpu` says for what)."""
    n = str(result["batch_designs"])
    values = {
        "sm_sa_evals_per_s": _get(result, "table", "SM-SA", "block", "2"),
        "sm_sa_ns_per_step_1t_cadc": _get(
            result, "sweep", "SM-SA", "block", "1", n, "ns_per_step_cadc"
        ),
    }
    out = {"batch_designs": result["batch_designs"], "kernel": "block"}
    out["cpu"] = result["cpu"]["target"]["cpu"]
    out.update(_judged(values, TARGETS_ISSUE_14))
    return out


def acceptance(result: dict) -> dict:
    """Issue 11's targets from this run's figures at the `--designs` batch, with whether met
    (None where this run did not measure a figure, e.g. two threads on a one-core machine)."""
    n = str(result["batch_designs"])

    values = {
        "sm_sa_ratio_2t": _get(result, "ratios", "SM-SA", "2", n),
        "dm_da_ratio_2t": _get(result, "ratios", "DM-DA", "2", n),
        "sm_sa_evals_per_s": _get(result, "table", "SM-SA", "block", "2"),
        "dm_da_evals_per_s": _get(result, "table", "DM-DA", "block", "2"),
        "sm_sa_ns_per_step_1t_cadc": _get(
            result, "sweep", "SM-SA", "block", "1", n, "ns_per_step_cadc"
        ),
    }
    out = {"batch_designs": result["batch_designs"], "kernel": "block"}
    out.update(_judged(values, TARGETS))
    return out


def measure(
    n_designs: int,
    min_seconds: float,
    with_fastsim: bool,
    batch_sizes: tuple[int, ...] = DEFAULT_BATCH_SIZES,
    thread_counts: tuple[int, ...] = (1, 2),
    progress=None,
) -> dict:
    before = cpu_times()
    # FASTSim first, on a quiet machine, before numba's worker threads exist.
    fastsim = None
    if with_fastsim:
        from fastsim_udds import fastsim_udds_steps_per_s

        fastsim = fastsim_udds_steps_per_s(min_seconds)
    vehicle = evpt.load_vehicle()
    cadc, nedc, udds = (evpt.load_cycle(c) for c in ("cadc", "nedc", "udds"))
    threads = numba.get_num_threads()
    sizes = sorted({*batch_sizes, n_designs}) if thread_counts else []
    choice = KernelChoice(cadc)
    result: dict = {"designs_per_s": {}}
    sweep: dict = {}
    table: dict = {}
    ratios: dict = {}
    feasible_share = {}
    try:
        for preset in evpt.PRESETS:
            sweep[preset] = {k: {} for k in KERNELS}
            table[preset] = {k: {} for k in KERNELS}
            ratios[preset] = {}
            small = design_batch(vehicle, preset, 8)
            warm_up(lambda k, b=small: objectives.metrics(vehicle, b, cadc, nedc, kernel=k), choice)
            warm_up(lambda k, b=small: evpt.evaluate(vehicle, b, cadc, nedc, kernel=k), choice)
            for t in thread_counts:
                numba.set_num_threads(t)
                ratios[preset][str(t)] = {}
                for k in KERNELS:
                    sweep[preset][k][str(t)] = {}
                for n in sizes:
                    if progress:
                        progress(f"{preset} {t} thread(s) {n} designs")
                    batch = design_batch(vehicle, preset, n)
                    spent = side_by_side(
                        lambda k, b=batch: objectives.metrics(vehicle, b, cadc, nedc, kernel=k),
                        choice,
                        min_seconds,
                    )
                    for k, row in spent.items():
                        sweep[preset][k][str(t)][str(n)] = {
                            "evals_per_s": round(n * row["calls"] / row["seconds"], 1),
                            "ns_per_step_cadc": round(1e9 * row["cycle_seconds"] / row["steps"], 2),
                            "calls": row["calls"],
                            "seconds": round(row["seconds"], 3),
                        }
                    new, ref = (sweep[preset][k][str(t)][str(n)]["evals_per_s"] for k in KERNELS)
                    ratios[preset][str(t)][str(n)] = round(new / ref, 3)
                batch = design_batch(vehicle, preset, n_designs)
                spent = side_by_side(
                    lambda k, b=batch: evpt.evaluate(vehicle, b, cadc, nedc, kernel=k),
                    choice,
                    min_seconds,
                )
                for k, row in spent.items():
                    table[preset][k][str(t)] = round(n_designs * row["calls"] / row["seconds"], 1)
            numba.set_num_threads(threads)
            batch = design_batch(vehicle, preset, n_designs)
            calls, seconds = timed(
                lambda b=batch: evpt.evaluate(vehicle, b, cadc, nedc), min_seconds
            )
            result["designs_per_s"][preset] = round(n_designs * calls / seconds)
            feasible_share[preset] = float(
                evpt.evaluate(vehicle, batch, cadc, nedc)["feasible"].mean()
            )
    finally:
        numba.set_num_threads(threads)

    inputs = engine_inputs(vehicle, design_batch(vehicle, "SM-SA", n_designs))
    points = udds.time_s.size
    calls, seconds = timed(lambda: engine.run_cycle(inputs, udds), min_seconds)
    result["steps_per_s"] = round(n_designs * points * calls / seconds)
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
    result["batch_sizes"] = sizes
    result["thread_counts"] = list(thread_counts)
    result["kernels"] = list(KERNELS)
    result["cadc_steps"] = cadc.time_s.size - 1
    result["seconds_per_point"] = min_seconds
    result["sweep"] = sweep
    result["table"] = table
    result["ratios"] = ratios
    result["ratio_medians"] = {
        preset: {t: round(statistics.median(by_n.values()), 3) for t, by_n in by_t.items()}
        for preset, by_t in ratios.items()
    }
    result["feasible_share"] = feasible_share
    result["cpu"] = cpu_description()
    result["headline"] = headline(result)
    result["acceptance"] = acceptance(result)
    result["acceptance_issue_14"] = acceptance_issue_14(result)
    result["machine"] = {
        "cpus": os.cpu_count(),
        "numba_threads": threads,
        "python": platform.python_version(),
        "numba": numba.__version__,
        "numpy": np.__version__,
        "evpowertrain": evpt.__version__,
        "processor": platform.machine(),
    }
    return result


def int_list(text: str) -> tuple[int, ...]:
    """'64,256,1000' -> (64, 256, 1000); each a whole number >= 1."""
    try:
        values = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a comma-separated list of whole numbers"
        ) from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: give whole numbers >= 1, e.g. 64,1000")
    return values


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--designs", type=int, default=2000, help="designs per headline batch")
    parser.add_argument(
        "--batch-sizes",
        type=int_list,
        default=DEFAULT_BATCH_SIZES,
        help="comma-separated batch sizes of the sweep (default 64,256,1000,4000,16000,100000)",
    )
    parser.add_argument(
        "--threads",
        type=int_list,
        help="numba thread counts of the sweep (default 1,2, or 1 where numba has one)",
    )
    parser.add_argument(
        "--seconds", type=float, default=1.0, help="minimum timed seconds per kernel and point"
    )
    parser.add_argument(
        "--cpu",
        metavar="NAME",
        help="compile for this CPU (LLVM's name, e.g. znver3) with its own instruction sets: "
        "NUMBA_CPU_NAME=NAME NUMBA_CPU_FEATURES= (the run starts again with them set)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--figure", type=Path, help="draw the sweep into this PNG or SVG")
    parser.add_argument("--no-fastsim", action="store_true", help="skip the FASTSim reference")
    parser.add_argument(
        "--no-sweep",
        action="store_true",
        help="only the legacy figures (the table's designs/s, steps/s, FASTSim): no kernels "
        "side by side, no batch sizes, no threads (what compare.py runs)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    args = parser.parse_args(argv)
    if args.cpu and (
        os.environ.get("NUMBA_CPU_NAME") != args.cpu or os.environ.get("NUMBA_CPU_FEATURES") != ""
    ):  # numba reads them once, on import: start again with them set
        env = {**os.environ, "NUMBA_CPU_NAME": args.cpu, "NUMBA_CPU_FEATURES": ""}
        given = sys.argv[1:] if argv is None else argv
        os.execve(sys.executable, [sys.executable, str(Path(__file__).resolve()), *given], env)
    if args.designs < 1 or args.seconds <= 0:
        parser.error("--designs must be >= 1 and --seconds > 0")
    most = numba.config.NUMBA_NUM_THREADS
    if args.threads is None:
        args.threads = tuple(t for t in (1, 2) if t <= most)
    if args.no_sweep:
        if args.figure:
            parser.error("--figure draws the sweep: leave out --no-sweep")
        args.batch_sizes, args.threads = (), ()
    elif max(args.threads) > most:
        parser.error(
            f"--threads {','.join(map(str, args.threads))}: numba has {most} thread(s) here "
            f"(NUMBA_NUM_THREADS); give counts <= {most}"
        )
    if args.figure and args.figure.suffix.lower() not in (".png", ".svg", ".pdf"):
        parser.error(f"--figure {args.figure}: give a .png, .svg or .pdf path")

    def progress(text: str) -> None:
        print(f"[{time.strftime('%H:%M:%S')}] {text}", file=sys.stderr, flush=True)

    try:
        result = measure(
            args.designs,
            args.seconds,
            not args.no_fastsim,
            args.batch_sizes,
            args.threads,
            None if args.quiet else progress,
        )
    except ImportError as exc:
        print(f"error: {exc} (or pass --no-fastsim)", file=sys.stderr)
        return 2
    if args.figure:
        from plot_throughput import plot

        plot(result, args.figure)
    if args.json:
        print(json.dumps(result))
        return 0
    report(result)
    return 0


def _number(value, digits: int = 0) -> str:
    return "-" if value is None else f"{value:,.{digits}f}"


def report(result: dict) -> None:
    """The run in words and tables, on stdout."""
    n = result["batch_designs"]
    cpu = result["cpu"]
    target = cpu["target"]
    print(
        f"CPU: {cpu['model']} ({cpu['llvm_cpu']}); code compiled for {target['cpu']} "
        f"(instruction sets: {target['features']}), loops over lanes in "
        f"{target['vector_registers']}, look-ups {'' if target['gathers'] else 'not '}gathered"
    )
    if os.environ.get("NUMBA_CPU_NAME") and os.environ.get("NUMBA_CPU_FEATURES") is None:
        print(
            "  (NUMBA_CPU_NAME without NUMBA_CPU_FEATURES: the host's instruction sets with "
            "that CPU's tuning; --cpu NAME gives the CPU's own)"
        )
    print(
        f"headline, batches of {n}: designs/s (the table, block kernel, 2 threads), "
        "optimiser's designs/s and ns per CADC design-step (1 thread, block / reference), "
        "block/reference ratio (1 and 2 threads):"
    )
    for preset, row in result["headline"].items():
        print(
            f"  {preset:7s} {_number(row['table_evals_per_s_2t']):>8s} /s (2t)  "
            f"{_number(row['evals_per_s_1t']):>8s} /s (1t)  "
            f"{_number(row['ns_per_step_1t_cadc'], 2)} / "
            f"{_number(row['reference_ns_per_step_1t_cadc'], 2)} ns/step (1t)  "
            f"ratio {_number(row['ratio_1t'], 2)} (1t) {_number(row['ratio_2t'], 2)} (2t)"
        )
    print(f"design evaluations per second (CADC + NEDC + 0-100, the table, batches of {n}):")
    for preset, rate in result["designs_per_s"].items():
        print(f"  {preset:7s} {rate:>10,}")
    print("the optimiser's evaluations/s (objectives.metrics), block / reference (ratio):")
    for preset, by_kernel in result["sweep"].items():
        for t in map(str, result["thread_counts"]):
            cells = []
            for size in map(str, result["batch_sizes"]):
                new, ref = (by_kernel[k][t][size]["evals_per_s"] for k in KERNELS)
                cells.append(f"{size}: {new:,.0f}/{ref:,.0f} ({new / ref:.2f})")
            print(f"  {preset:7s} {t} thread(s)  " + "  ".join(cells))
    print("ns per design-step, CADC, block / reference:")
    for preset, by_kernel in result["sweep"].items():
        for t in map(str, result["thread_counts"]):
            new, ref = (by_kernel[k][t][str(n)]["ns_per_step_cadc"] for k in KERNELS)
            print(f"  {preset:7s} {t} thread(s)  {new:.1f} / {ref:.1f} (batches of {n})")
    print(
        f"vehicle-cycle steps per second (UDDS): {result['steps_per_s']:,} on "
        f"{result['machine']['numba_threads']} threads, "
        f"{result['steps_per_s_one_thread']:,} on one"
    )
    print(f"SIMD flags of the CPU it ran on: {' '.join(cpu['simd_flags'])}")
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
    for title, key in (("issue 11", "acceptance"), ("issue 14", "acceptance_issue_14")):
        print(f"acceptance ({title}):")
        for name, row in result[key].items():
            if isinstance(row, dict):
                print(f"  {name:27s} {row['value']!s:>12} {row['target']:>10s}  met: {row['met']}")


if __name__ == "__main__":
    raise SystemExit(main())
