"""Running a study: one case and topology through NSGA-II (`optimise_topology`) or a dense
grid (`sweep_topology`), and every payload case x every topology (`run_optimisations`), as
the rows of the tables a user reads (fronts.csv, hypervolume.csv, sweep_front.csv).

Per case and topology the optimiser checkpoints to `DIR/checkpoints/<case>__<topology>.ckpt`
when given a folder (every `[algorithm] checkpoint_every` generations and after the last);
`resume=True` carries on from those files, after `check_checkpoints` has found nothing else
in that folder. Outputs are written from the
Pareto sets only, so the report and figures can be made again from the saved CSVs.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from evpowertrain.errors import EvptError
from evpowertrain.evaluation import evaluate
from evpowertrain.model.topology import topology as find_topology
from evpowertrain.model.vehicle import Vehicle
from evpowertrain.optimisation import checkpoint as saved
from evpowertrain.optimisation.design_space import DesignSpace
from evpowertrain.optimisation.fingerprint import fingerprint  # re-exported: run.fingerprint
from evpowertrain.optimisation.lockstep import run_together
from evpowertrain.optimisation.nsga2 import Progress, Result, Run, check_checkpoint
from evpowertrain.optimisation.objectives import METRICS, metric
from evpowertrain.optimisation.problem import Bound, SizingProblem
from evpowertrain.optimisation.study import Case, Study
from evpowertrain.optimisation.sweep import (
    CHUNK,
    MAX_GRID,
    ChunkResult,
    SweepResult,
    compare,
    grid_axes,
    sweep,
    sweep_in_chunks,
)
from evpowertrain.parallel import Executor, Place

# Design columns of fronts.csv (NaN where a topology has no such variable).
DESIGN_COLUMNS = ("front_kw", "front_ratio", "rear_kw", "rear_ratio", "battery_kwh")


def problem_for(
    study: Study,
    case: Case,
    topo: str,
    extra: list[Bound] | None = None,
    *,
    vehicle: Vehicle | None = None,
) -> SizingProblem:
    """The pymoo problem of one case and topology of `study` (with `extra` constraints), over
    `vehicle` if given (the case's vehicle, shared by several problems), else the case's."""
    limits = [Bound(c.metric, c.min, c.max) for c in study.constraints] + list(extra or [])
    return SizingProblem(
        study.vehicle_for(case) if vehicle is None else vehicle,
        study.space(topo),
        study.objectives,
        limits,
        study.cycles["energy"],
        study.cycles["range"],
        study.follow,
    )


def front_table(study: Study, case: Case, space: DesignSpace, x: np.ndarray) -> pd.DataFrame:
    """The designs in rows `x` as `fronts.csv` rows: case, topology, every design variable,
    the full `evaluate` table (energy, range, 0-100, mass, cost, feasibility) and `on_bound`
    (the variables at a bound of the design space)."""
    vehicle = study.vehicle_for(case)
    range_col = METRICS["range"].column(study.range_cycle)
    lead = ["case", "payload_kg", "topology", *DESIGN_COLUMNS]
    if space.battery == "cells":
        lead.append("cells")
    lead += [
        *(METRICS[m].column(study.range_cycle) for m in ("energy", "accel", "cost")),
        range_col,
    ]
    lead += ["mass_kg", "feasible", "on_bound"]
    if len(x) == 0:
        return pd.DataFrame(columns=lead)
    table = evaluate(vehicle, space.to_batch(x), study.cycles["energy"], study.cycles["range"])
    table.insert(0, "case", case.name)
    table.insert(1, "payload_kg", case.payload_kg)
    if space.battery == "cells":
        table["cells"] = np.round(space.column(x, "cells")).astype(np.int64)
    table["on_bound"] = space.on_bound(x)
    return table[lead + [c for c in table.columns if c not in lead]]


def checkpoint_path(out: Path, case: Case, topo: str) -> Path:
    """Where the run of `case` and `topo` checkpoints (topology names may hold '/')."""
    safe = re.sub(r"[^A-Za-z0-9_\-]+", "-", topo)
    return out / "checkpoints" / f"{case.name}__{safe}{saved.SUFFIX}"


# A temporary file `files.atomic_path` made for a checkpoint and a kill left behind.
_LEFT_BY_A_KILL = re.compile(r"\.[A-Za-z0-9_\-]+\.ckpt\.[A-Za-z0-9_]+\.tmp")


def check_checkpoints(out: Path) -> None:
    """Refuse to resume from `out/checkpoints/` if it holds anything but checkpoint files
    (and the temporary files of checkpoints a kill cut short): nothing else there is opened,
    so a file planted there is never run or read."""
    folder = out / "checkpoints"
    if not folder.exists():
        return
    for entry in sorted(folder.iterdir()):
        ours = saved.NAME.fullmatch(entry.name) or _LEFT_BY_A_KILL.fullmatch(entry.name)
        if not ours or entry.is_symlink() or not entry.is_file():
            raise EvptError(
                f"checkpoint folder {folder}: {entry.name} is not a checkpoint evpowertrain "
                "writes (not opened); remove it or run without --resume"
            )


def hv_scale(study: Study) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(ideal, nadir) of the hypervolume from the study, minimised (range negated); None where
    the study leaves them to the first generation."""
    hv = study.hypervolume
    if not (hv.ideal and hv.nadir):
        return None, None
    sign = np.array([-1.0 if METRICS[o].maximise else 1.0 for o in study.objectives])
    ideal_by = {metric(k).name: v for k, v in hv.ideal.items()}
    nadir_by = {metric(k).name: v for k, v in hv.nadir.items()}
    ideal = np.array([ideal_by[o] for o in study.objectives]) * sign
    nadir = np.array([nadir_by[o] for o in study.objectives]) * sign
    return np.minimum(ideal, nadir), np.maximum(ideal, nadir)


@dataclass(frozen=True)
class TopologyRun:
    """NSGA-II over one case and topology of a study: its Pareto set as `fronts.csv` rows
    (`pareto`: design variables, the `evaluate` table, `on_bound`), its hypervolume per
    generation as `hypervolume.csv` rows (`history`), the optimiser's own result (`result`:
    designs `x`, minimised objectives `f`) and, when no design is feasible, the message naming
    the constraints the closest design still violates (`no_feasible`, else "")."""

    case: str
    topology: str
    pareto: pd.DataFrame
    history: pd.DataFrame
    result: Result
    no_feasible: str = ""


def optimise_topology(
    study: Study,
    topology: str,
    case: Case | str | None = None,
    *,
    population: int | None = None,
    generations: int | None = None,
    seed: int | None = None,
    out: Path | None = None,
    resume: bool = False,
    on_generation: Callable[[Progress], None] | None = None,
) -> TopologyRun:
    """Run NSGA-II over one `topology` and `case` (a case or its name; None: the study's
    first) of `study`, with the study's algorithm settings unless `population`, `generations`
    or `seed` is given. Writes nothing unless `out` is given: then it checkpoints to
    `out/checkpoints/<case>__<topology>.ckpt` every `[algorithm] checkpoint_every`
    generations and after the last, and with `resume` carries on from that file."""
    study = study.with_algorithm(population, generations, seed)
    chosen = _case(study, case)
    if resume and out is not None:
        check_checkpoints(Path(out))
    run = _start(study, chosen, find_topology(topology).name, out, resume, on_generation)
    while not run.done:
        infills = run.ask()
        run.evaluate(infills)
        run.tell(infills)
    return _finished(study, chosen, run)


def _start(
    study: Study,
    case: Case,
    topo: str,
    out: Path | None,
    resume: bool,
    on_generation: Callable[[Progress], None] | None,
    vehicle: Vehicle | None = None,
    restored: saved.Checkpoint | None = None,
    write_checkpoint: Callable[[Path, saved.Checkpoint], None] = saved.write,
) -> Run:
    """The NSGA-II run of `case` and `topo` set up (or resumed from its checkpoint: `restored`
    when `check_checkpoint` has read and checked it already, else read here), over `vehicle`
    (default: the case's) so that runs of one case can share it."""
    ideal, nadir = hv_scale(study)
    return Run(
        problem_for(study, case, topo, vehicle=vehicle),
        study.algorithm.population,
        study.algorithm.generations,
        study.seed,
        checkpoint=checkpoint_path(Path(out), case, topo) if out is not None else None,
        checkpoint_every=study.algorithm.checkpoint_every,
        resume=resume,
        fingerprint=fingerprint(study, case, topo),
        ideal=ideal,
        nadir=nadir,
        on_generation=on_generation,
        restored=restored,
        write_checkpoint=write_checkpoint,
    )


def _finished(study: Study, case: Case, run: Run) -> TopologyRun:
    """The rows a user reads of a finished `run` of `case`."""
    problem, result = run.problem, run.result()
    topo = problem.space.topology.name
    history = pd.DataFrame([vars(p) for p in result.history])
    history.insert(0, "topology", topo)
    history.insert(0, "case", case.name)
    return TopologyRun(
        case.name,
        topo,
        front_table(study, case, problem.space, result.x),
        history,
        result,
        no_feasible_message(problem, result) if len(result.x) == 0 else "",
    )


def _case(study: Study, case: Case | str | None) -> Case:
    """A case of `study`: given, named, or (None) the first."""
    if case is None:
        return study.cases[0]
    return study.case(case.name if isinstance(case, Case) else case)


def run_optimisations(
    study: Study,
    out: Path,
    *,
    resume: bool = False,
    on_generation: Callable[[str, str, Progress], None] | None = None,
    executor: Executor | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, str]]:
    """NSGA-II for every case x topology, checkpointing under `out`: the runs of one case step
    in lockstep (`lockstep.run_together`), the designs of its topologies evaluated in one engine
    call each generation. With an `executor` (`parallel.open_executor`), its tasks are the
    cases, each case's topologies split into as many groups as keep the executor's slots busy
    (`task_groups`); progress and checkpoints come back to this process, which writes them.
    Each run's front is the one `optimise_topology` makes, wherever it runs. Returns (Pareto
    sets, hypervolume history, no-feasible messages by "case topology")."""
    restored = _checked_checkpoints(study, out) if resume else {}
    groups = task_groups(study, executor.slots if executor is not None else 1)
    if executor is None or not executor.distributed:
        by_group = [
            _optimise_case(
                study, study.case(c), out, resume, on_generation, restored.get(c, {}), topos
            )
            for c, topos in groups
        ]
    else:

        def on_message(kind: str, *item) -> None:
            if kind == "generation" and on_generation is not None:
                case, topo, progress = item
                on_generation(case, topo, Progress(**progress))
            elif kind == "checkpoint":
                path, data = item
                saved.write_encoded(Path(path), data)

        channel = executor.channel(on_message)
        jobs = [
            (c, topos, {t: restored[c][t] for t in topos if t in restored.get(c, {})})
            for c, topos in groups
        ]
        by_group = executor.map(
            _optimise_group_task,
            jobs,
            executor.share(study),
            str(Path(out).absolute()),
            resume,
            on_generation is not None,
            channel,
        )
    runs = [run for group in by_group for run in group]
    return (
        pd.concat([r.pareto for r in runs], ignore_index=True),
        pd.concat([r.history for r in runs], ignore_index=True),
        {f"{r.case} {r.topology}": r.no_feasible for r in runs if r.no_feasible},
    )


def task_groups(study: Study, slots: int) -> list[tuple[str, list[str]]]:
    """The tasks of a study's runs: (case, its topologies) in the study's order, each case's
    topologies split into ceil(slots / cases) groups (at most one a topology), so that a
    cluster of many workers gets more than one task a case. A group's runs step in lockstep."""
    per_case = max(1, min(len(study.topologies), -(-slots // max(len(study.cases), 1))))
    groups = []
    for case in study.cases:
        topos = list(study.topologies)
        size = -(-len(topos) // per_case)
        groups += [(case.name, topos[i : i + size]) for i in range(0, len(topos), size)]
    return groups


def _checked_checkpoints(study: Study, out: Path) -> dict[str, dict[str, saved.Checkpoint]]:
    """Every checkpoint a resume of `study` in `out` starts from, by case and topology, read
    and checked (`check_checkpoint`: its values, and its front and population evaluated
    again) before anything runs: a folder of another study, or a file damaged or forged, is
    refused now, not at its run's turn, and each run resumes from the very data checked."""
    check_checkpoints(out)
    ideal, nadir = hv_scale(study)
    checked: dict[str, dict[str, saved.Checkpoint]] = {}
    for case in study.cases:
        for topo in study.topologies:
            found = check_checkpoint(
                checkpoint_path(out, case, topo),
                fingerprint(study, case, topo),
                problem_for(study, case, topo),
                study.algorithm.population,
                study.algorithm.generations,
                ideal,
                nadir,
            )
            if found is not None:
                checked.setdefault(case.name, {})[topo] = found
    return checked


def _optimise_case(
    study: Study,
    case: Case,
    out: Path,
    resume: bool,
    on_generation: Callable[[str, str, Progress], None] | None,
    restored: dict[str, saved.Checkpoint] | None = None,
    topologies: list[str] | None = None,
    write_checkpoint: Callable[[Path, saved.Checkpoint], None] = saved.write,
) -> list[TopologyRun]:
    """The `topologies` of `case` (default: all), their runs in lockstep over one vehicle
    object (so that they share engine calls), resumed from the checkpoints in `restored` (by
    topology) if given."""
    vehicle = study.vehicle_for(case)
    restored = restored or {}
    started = [
        _start(
            study,
            case,
            topo,
            out,
            resume,
            _per_run(on_generation, case.name, topo),
            vehicle,
            restored.get(topo),
            write_checkpoint,
        )
        for topo in (study.topologies if topologies is None else topologies)
    ]
    run_together(started)
    return [_finished(study, case, run) for run in started]


def _optimise_group_task(
    case: str,
    topologies: list[str],
    restored: dict[str, saved.Checkpoint],
    study: Study,
    out: str,
    resume: bool,
    reporting: bool,
    channel,
) -> list[TopologyRun]:
    """A cluster task: `_optimise_case` for a group of one case's topologies, its progress
    (if `reporting`) and checkpoints sent to the client through `channel`, which checks each
    generation that the job is still wanted (`parallel.TaskCancelled` if not)."""

    def on_generation(case_name: str, topo: str, progress: Progress) -> None:
        if reporting:
            channel.send("generation", case_name, topo, _plain(vars(progress)))
        else:
            channel.send("alive")

    def write_checkpoint(path: Path, checkpoint: saved.Checkpoint) -> None:
        channel.send("checkpoint", str(path), saved.encode(checkpoint))

    return _optimise_case(
        study,
        study.case(case),
        Path(out),
        resume,
        on_generation,
        restored,
        topologies,
        write_checkpoint,
    )


def _plain(values: dict) -> dict:
    """Numbers as Python's own (they travel through the scheduler as msgpack)."""
    return {k: v.item() if isinstance(v, np.generic) else v for k, v in values.items()}


def _per_run(
    on_generation: Callable[[str, str, Progress], None] | None, case: str, topo: str
) -> Callable[[Progress], None] | None:
    """`on_generation` with the case and topology of one run bound, or None."""
    if on_generation is None:
        return None
    return lambda progress: on_generation(case, topo, progress)


def no_feasible_message(problem: SizingProblem, result: Result | SweepResult) -> str:
    """'no feasible design' with the constraints the closest design still violates."""
    if result.closest_x is None or result.closest_g is None:
        return "no feasible design"
    parts = [
        f"{label} by {g:.3g}"
        for label, g in zip(problem.constraint_labels, result.closest_g, strict=True)
        if g > 0
    ]
    x = ", ".join(
        f"{n}={v:.4g}" for n, v in zip(problem.space.names, result.closest_x, strict=True)
    )
    return f"no feasible design; the closest ({x}) violates " + ", ".join(parts)


@dataclass(frozen=True)
class TopologySweep:
    """The dense grid over one case and topology of a study: its Pareto set as
    `sweep_front.csv` rows (the columns of `fronts.csv`; `pareto`), the grid's own result
    (`result`: designs `x`, minimised objectives `f`, designs evaluated and feasible) and,
    when no design of the grid is feasible, the message naming the constraints the closest
    one still violates (`no_feasible`, else "")."""

    case: str
    topology: str
    pareto: pd.DataFrame
    result: SweepResult
    no_feasible: str = ""


def sweep_topology(
    study: Study,
    topology: str,
    case: Case | str | None = None,
    *,
    points: int | None = None,
    resolution: dict[str, float] | None = None,
    on_batch: Callable[[int, int], None] | None = None,
    executor: Executor | None = None,
    chunked: ChunkedSweep | None = None,
) -> TopologySweep:
    """Evaluate every design of the full-factorial grid over one `topology` and `case` (a
    case or its name; None: the study's first) of `study`: `points` per variable and steps by
    variable in `resolution` (unit of the variable; default: the study's `[sweep]`). Writes
    nothing. `on_batch(done, total)` is called after each batch of designs. With an
    `executor` on a cluster, or `chunked` settings (chunk size, finished chunks, sinks,
    `limit`), the grid goes in chunks (`sweep.sweep_in_chunks`): the same result."""
    chosen = _case(study, case)
    topo = find_topology(topology).name
    problem = problem_for(study, chosen, topo)
    points, resolution = study.sweep.grid_for(topo, points, resolution)
    if chunked is None and (executor is None or not executor.distributed):
        result = sweep(problem, points, resolution, on_batch=on_batch)
    else:
        settings = chunked or ChunkedSweep()
        axes = grid_axes(problem.space, points, resolution, limit=settings.limit)

        def on_chunk(chunk, done: int, total: int) -> None:
            if settings.on_chunk:
                settings.on_chunk(chunk, done, total)
            if on_batch:
                on_batch(done, total)

        result = sweep_in_chunks(
            problem,
            axes,
            executor or Executor(Place(workers=1)),
            settings.chunk_size,
            finished=settings.finished,
            sinks=settings.sinks,
            every=settings.every,
            on_chunk=on_chunk,
        )
    return TopologySweep(
        chosen.name,
        topo,
        front_table(study, chosen, problem.space, result.x),
        result,
        no_feasible_message(problem, result) if result.closest_x is not None else "",
    )


@dataclass(frozen=True)
class ChunkedSweep:
    """How a sweep goes in chunks (`sweep.sweep_in_chunks`): rows a chunk, the chunks done
    already (a resumed sweep's, by index), where finished chunks go besides the front (a
    journal, a store; `every`: with all their rows), what is called after each, and the
    largest grid accepted (None: any)."""

    chunk_size: int = CHUNK
    finished: dict[int, ChunkResult] | None = None
    sinks: tuple = ()
    every: bool = False
    on_chunk: Callable[[ChunkResult, int, int], None] | None = None
    limit: int | None = MAX_GRID


def sweep_check(
    study: Study,
    fronts: pd.DataFrame,
    on_batch: Callable[[str, int, int], None] | None = None,
    executor: Executor | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The study's `[sweep]` reference grids and the optimiser fronts' hypervolume against
    theirs (on the study's normalisation when it sets one, else on the two fronts'). Returns
    (sweep fronts, one check row per case and topology)."""
    rows, tables = [], []
    ideal, nadir = hv_scale(study)
    cases = study.sweep.cases or [study.cases[0].name]
    for case in (study.case(c) for c in cases):
        for topo in study.sweep.topologies:
            label = f"sweep {case.name} {topo}"
            swept = sweep_topology(
                study, topo, case, on_batch=_per_sweep(on_batch, label), executor=executor
            )
            table, result = swept.pareto, swept.result
            tables.append(table)
            mine = fronts[(fronts["case"] == case.name) & (fronts["topology"] == topo)]
            f_front = objective_matrix(study, mine)
            if len(f_front) == 0 or len(result.f) == 0:
                hv = {"hv_front": np.nan, "hv_reference": np.nan, "difference": np.nan}
            else:
                hv = compare(f_front, result.f, ideal, nadir)
            rows.append(
                {
                    "case": case.name,
                    "topology": topo,
                    "points_per_variable": study.sweep.points_for(topo),
                    "resolution": "; ".join(
                        f"{k}={v:g}" for k, v in (study.sweep.resolution_for(topo) or {}).items()
                    ),
                    "evaluated": result.evaluated,
                    "feasible": result.feasible,
                    "front_size": len(mine),
                    "sweep_front_size": len(result.f),
                    "hv_front": hv["hv_front"],
                    "hv_reference": hv["hv_reference"],
                    "difference": hv["difference"],
                    # The grid's front is a lower bound of the true front's hypervolume, so
                    # the optimiser passes when it is no more than 1 % below the grid's.
                    "within_1pct": bool(hv["difference"] >= -0.01),
                }
            )
    return pd.concat(tables, ignore_index=True), pd.DataFrame(rows)


def _per_sweep(
    on_batch: Callable[[str, int, int], None] | None, label: str
) -> Callable[[int, int], None] | None:
    """`on_batch` with the label of one sweep bound, or None."""
    if on_batch is None:
        return None
    return lambda done, total: on_batch(label, done, total)


def objective_matrix(study: Study, table: pd.DataFrame) -> np.ndarray:
    """Minimised objective rows (range negated) of a `fronts.csv`-style table."""
    cols = []
    for name in study.objectives:
        m = METRICS[name]
        values = table[m.column(study.range_cycle)].to_numpy(dtype=float)
        cols.append(-values if m.maximise else values)
    return np.stack(cols, axis=1) if cols else np.zeros((len(table), 0))
