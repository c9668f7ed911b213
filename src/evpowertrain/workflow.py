"""The whole workflow of a study: run its optimisations and reference sweeps, save the results
as tidy tables, and write the report with the study's own reference values (the paper's, for the
packaged paper study); or write the report again from saved results."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from evpowertrain import files as atomic
from evpowertrain import results
from evpowertrain.errors import EvptError, invalid
from evpowertrain.explorer import write_explorer
from evpowertrain.files import output_folder
from evpowertrain.machine_fit.fit import FitResult
from evpowertrain.model.topology import topology as find_topology
from evpowertrain.optimisation.nsga2 import Progress
from evpowertrain.optimisation.run import (
    hv_scale,
    objective_matrix,
    run_optimisations,
    sweep_check,
    sweep_topology,
)
from evpowertrain.optimisation.study import Case, Study
from evpowertrain.optimisation.sweep import SweepResult, compare, grid_axes, grid_size
from evpowertrain.outputs import SWEEP_STUDY_FILE
from evpowertrain.reporting.comparison import BaseRun, comparable
from evpowertrain.reporting.report import write_report
from evpowertrain.results import read_run
from evpowertrain.studies import report_extension


@dataclass
class StudyResult:
    """What a run wrote and how long it took: the Pareto sets of every case and topology
    (`pareto`, as in fronts.csv), the hypervolume per generation (`history`), the files written,
    the run time in seconds and the runs with no feasible design (`infeasible`)."""

    out: Path
    pareto: pd.DataFrame
    history: pd.DataFrame
    files: list[Path] = field(default_factory=list)
    seconds: float = 0.0
    infeasible: dict[str, str] = field(default_factory=dict)


def run_study(
    study: Study,
    out: Path | None = None,
    *,
    resume: bool = False,
    overwrite: bool = False,
    on_generation: Callable[[str, str, Progress], None] | None = None,
    on_stage: Callable[[str], None] | None = None,
    compare: str | Path | None = None,
    processes: int = 1,
) -> StudyResult:
    """Run `study` and write its results under `out` (default: the study's output folder);
    with `compare`, the results folder of another run, the report sets this run beside it.
    With `processes` > 1 the payload cases run in that many spawned processes (the same
    results; a script that calls this must then guard its top level with
    `if __name__ == "__main__":`, as spawned processes import it again).

    The folder is locked for the run (`files.folder_lock`). Without `resume` or `overwrite`, a
    folder holding a finished run (`finished_run`) or the checkpoints of an unfinished one is
    refused; `overwrite` removes the old checkpoints first and starts clean. The outputs are
    written only once the optimisations and sweeps are done, each atomically: a run that fails
    or is killed leaves every earlier output whole (the old file or the new one)."""
    start = time.perf_counter()
    extension = report_extension(study)  # an unknown report_reference fails before any work
    out = output_folder(study.output if out is None else out, field="--out")
    if resume and overwrite:
        raise EvptError("--resume and --overwrite do not go together: continue a run or replace it")
    base = None
    if compare is not None:  # a base run that cannot be compared fails before any work too
        if Path(compare).resolve() == out.resolve():
            raise EvptError(
                f"base results folder = '{compare}' is not allowed: a folder other than this "
                "run's output folder, which the run writes over"
            )
        base = base_run(study, compare)
    with atomic.folder_lock(out):
        atomic.remove_temporaries(out / CHECKPOINTS)
        if overwrite:
            remove_checkpoints(out)
        elif not resume:
            refuse_earlier_run(study, out)
        return _run_locked(
            study, out, start, resume, on_generation, on_stage, extension, base, processes
        )


def _run_locked(
    study: Study,
    out: Path,
    start: float,
    resume: bool,
    on_generation: Callable[[str, str, Progress], None] | None,
    on_stage: Callable[[str], None] | None,
    extension,
    base: BaseRun | None,
    processes: int,
) -> StudyResult:
    """The work of `run_study` in its locked folder `out`: every computation first, then the
    outputs."""
    fronts, history, infeasible = run_optimisations(
        study, out, resume=resume, on_generation=on_generation, processes=processes
    )
    check = sweep_fronts = None
    if study.sweep.topologies:
        if on_stage:
            on_stage("dense reference sweeps")
        sweep_fronts, check = sweep_check(
            study,
            fronts,
            on_batch=(lambda label, d, t: on_stage(f"{label}: {d:,}/{t:,} designs"))
            if on_stage
            else None,
        )
    if on_stage:
        on_stage("report and figures")
    files = [
        atomic.write_csv(out / results.PARETO_FILE, fronts, float_format="%.10g"),
        atomic.write_csv(out / results.HISTORY_FILE, history, float_format="%.10g"),
        atomic.write_text(out / results.STUDY_FILE, study.model_dump_json(indent=2)),
    ]
    if sweep_fronts is not None and check is not None:
        files += [
            atomic.write_csv(out / results.SWEEP_PARETO_FILE, sweep_fronts, float_format="%.10g"),
            atomic.write_csv(out / results.SWEEP_CHECK_FILE, check, float_format="%.6g"),
        ]
    atomic.write_text(out / results.NO_FEASIBLE_FILE, json.dumps(infeasible, indent=2))
    seconds = time.perf_counter() - start
    files += write_report(
        out,
        study,
        fronts,
        history,
        sweep_check=check,
        seconds=seconds,
        no_feasible=infeasible,
        extension=extension,
        compare=base,
    )
    if on_stage:
        on_stage("explorer page")
    files.append(write_explorer(out, locked=True))  # the run holds the folder's lock
    result = StudyResult(out, fronts, history, files, infeasible=infeasible)
    result.seconds = time.perf_counter() - start
    return result


#: The folder of a run's checkpoints, inside its output folder.
CHECKPOINTS = "checkpoints"

#: What makes a folder hold a finished run: the files a run writes together once its
#: optimisations are done (the report can be made again from them with `evpt report`).
FINISHED_FILES = results.REQUIRED_FILES


def finished_run(out: Path) -> str | None:
    """The name of the study whose finished run `out` holds (study.json, fronts.csv and
    hypervolume.csv all present; "?" if study.json cannot be read), else None."""
    if not all((out / name).is_file() for name in FINISHED_FILES):
        return None
    try:
        name = json.loads((out / results.STUDY_FILE).read_text(encoding="utf-8"))["name"]
    except (OSError, ValueError, KeyError, TypeError):
        return "?"
    return str(name)


def _checkpoint_files(out: Path) -> list[Path]:
    """Every file (or link) in `out`'s checkpoints folder: ours (`*.ckpt`), a killed write's
    temporary file, or anything else, which --resume would refuse and --overwrite removes."""
    folder = out / CHECKPOINTS
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.is_symlink() or p.is_file())


def refuse_earlier_run(study: Study, out: Path) -> None:
    """An error if `out` holds a finished run or the checkpoints of an unfinished one, which a
    fresh run (neither --resume nor --overwrite) would replace."""
    name = finished_run(out)
    if name is not None:
        raise EvptError(
            f"{out} holds a finished run of study '{name}'; "
            "use --resume to continue it or --overwrite to replace it"
        )
    if _checkpoint_files(out):
        raise EvptError(
            f"{out} holds the checkpoints of an unfinished run; "
            "use --resume to continue it or --overwrite to start again"
        )


def remove_checkpoints(out: Path) -> None:
    """Remove the checkpoints of an earlier run in `out` (for --overwrite); its outputs stay
    until the new run replaces them."""
    for path in _checkpoint_files(out):
        try:
            path.unlink(missing_ok=True)
        except OSError as exc:
            raise EvptError(f"cannot remove {path}: {exc.strerror or exc}") from None


def report_from(out: str | Path, compare: str | Path | None = None) -> list[Path]:
    """Write the report and figures again from the saved results of a run in `out`; with
    `compare`, the results folder of another run, set this run beside it."""
    run = read_run(out)
    extension = report_extension(run.study)
    base = base_run(run.study, compare) if compare is not None else None
    with atomic.folder_lock(run.out):  # not while a run writes into the same folder
        return write_report(
            run.out,
            run.study,
            run.pareto,
            run.history,
            sweep_check=run.sweep_check,
            no_feasible=run.no_feasible,
            extension=extension,
            compare=base,
        )


def base_run(study: Study, folder: str | Path) -> BaseRun:
    """The saved run in `folder` to compare a run of `study` with: an error naming the folder
    and the files it lacks if it is not a results folder, or what differs if the two runs do
    not compare (`comparison.comparable`)."""
    saved = read_run(folder, field="base results folder")
    base = BaseRun(saved.study, saved.pareto, str(folder))
    comparable(study, base)
    return base


@dataclass(frozen=True)
class MapFit:
    """What `fit_map` did: the fit, the map written and the report's files."""

    result: FitResult
    map_file: Path
    report_files: list[Path]


def fit_map(
    spec_file: str | Path,
    out: str | Path,
    report: str | Path | None = None,
    *,
    command: str = "",
    on_stage: Callable[[str], None] | None = None,
) -> MapFit:
    """Fit the loss model of the spec in `spec_file` to its data, write the fitted map to `out`
    (JSON) and, with `report`, the fit report into that folder. `command` is printed in the
    report (default: `evpt map fit SPEC --out OUT --report REPORT`)."""
    from evpowertrain.machine_fit.data import read_fit_data
    from evpowertrain.machine_fit.fit import fit_loss_model
    from evpowertrain.machine_fit.render import fitted_map
    from evpowertrain.machine_fit.spec import load_fit_spec
    from evpowertrain.model.motor_map import map_file_text, motor_map_from_dict
    from evpowertrain.reporting.fit_report import write_fit_report

    stage = on_stage or (lambda message: None)
    out = Path(out)
    if out.suffix.lower() != ".json" or out.is_dir() or not out.parent.is_dir():
        raise invalid("--out", str(out), "a .json file path in an existing folder")
    folder = output_folder(report, field="--report") if report is not None else None
    stage("reading the spec and data")
    spec = load_fit_spec(spec_file)
    data = read_fit_data(spec)
    stage(f"fitting {spec.name}")
    result = fit_loss_model(spec, data)
    doc = fitted_map(result, spec_file)
    motor_map_from_dict(doc, f"fitted map {out.name}")  # the map loads as every map file must
    stage(f"writing {out}")
    atomic.write_text(out, map_file_text(doc))
    files: list[Path] = []
    if folder is not None:
        stage(f"writing the report in {folder}")
        text = command or f"evpt map fit {spec_file} --out {out} --report {folder}"
        with atomic.folder_lock(folder):
            files = write_fit_report(result, folder, command=text).files
    return MapFit(result, out, files)


def study_topology(study: Study, name: str, field: str = "topology") -> str:
    """The name of topology `name` (any spelling `topology` accepts) if `study` optimises it;
    else an error naming `field`."""
    topo = find_topology(name).name
    if topo not in study.topologies:
        raise invalid(field, name, f"one of the study's {study.topologies}")
    return topo


@dataclass(frozen=True)
class SweepPlan:
    """A checked sweep of one case and topology of a study: the grid's `points` per variable
    and `resolution` (steps) as the sweep will use them, its size in `designs`, and the
    folder `out` that gets `sweep_front.csv`. Build it with `plan_sweep`."""

    study: Study
    case: Case
    topology: str
    points: int
    resolution: dict[str, float] | None
    designs: int
    out: Path

    @property
    def label(self) -> str:
        return f"sweep {self.case.name} {self.topology}"


def plan_sweep(
    study: Study,
    topology: str,
    *,
    case: str | None = None,
    points: int | None = None,
    resolution: dict[str, float] | None = None,
    out: str | Path | None = None,
) -> SweepPlan:
    """Check a sweep before it runs: `topology` is one of the study's, `case` one of its cases
    (default: the first), the grid of `points` per variable (default: the study's `[sweep]`)
    or `resolution` steps (default: the study's, for this topology) is not too large, and `out`
    (default: the study's output folder) is not a file."""
    topo = study_topology(study, topology)
    chosen = study.case(case) if case else study.cases[0]
    points, resolution = study.sweep.grid_for(topo, points, resolution)
    designs = grid_size(grid_axes(study.space(topo), points, resolution))
    folder = output_folder(study.output if out is None else out)
    return SweepPlan(study, chosen, topo, points, resolution, designs, folder)


@dataclass(frozen=True)
class HypervolumeComparison:
    """Hypervolumes of the optimiser's front (from `fronts.csv`) and of the sweep's, on the
    study's normalisation (see `sweep.compare`); `difference` is (optimiser - sweep) / sweep."""

    optimiser: float
    sweep: float
    difference: float


@dataclass(frozen=True)
class SweepOutcome:
    """What a sweep found and wrote: the `front` rows (the columns of `fronts.csv`) now in
    `path` (`sweep_front.csv`, beside the rows of other cases and topologies already there),
    the grid's `result`, the closest design's message when none is feasible (`no_feasible`),
    and the comparison with the optimiser's front when `fronts.csv` in the same folder holds
    this case and topology (`hypervolume`)."""

    path: Path
    front: pd.DataFrame
    result: SweepResult
    no_feasible: str | None = None
    hypervolume: HypervolumeComparison | None = None


def sweep_study(
    plan: SweepPlan, on_batch: Callable[[int, int], None] | None = None
) -> SweepOutcome:
    """Evaluate every design of the grid of `plan` (`on_batch(done, total)` after each batch),
    write its non-dominated feasible designs to `plan.out/sweep_front.csv` (atomically, keeping
    the rows of other cases and topologies), and compare them with `plan.out/fronts.csv`."""
    with atomic.folder_lock(plan.out):  # read, sweep and write with no other run between
        return _sweep_locked(plan, on_batch)


def _sweep_locked(plan: SweepPlan, on_batch: Callable[[int, int], None] | None) -> SweepOutcome:
    study, case, topo = plan.study, plan.case, plan.topology
    path = plan.out / results.SWEEP_PARETO_FILE
    kept = None  # the rows of other cases and topologies (e.g. the study's sweeps)
    if path.is_file():  # read before the long part, so that a bad file fails at once
        old = _read_results(path)
        if {"case", "topology"} <= set(old.columns):
            kept = old[(old["case"] != case.name) | (old["topology"] != topo)]
    swept = sweep_topology(
        study, topo, case, points=plan.points, resolution=plan.resolution, on_batch=on_batch
    )
    front, result = swept.pareto, swept.result
    rows = pd.concat([kept, front], ignore_index=True) if kept is not None and len(kept) else front
    atomic.write_csv(path, rows, float_format="%.10g")
    atomic.write_text(plan.out / SWEEP_STUDY_FILE, study.model_dump_json(indent=2))
    no_feasible = None
    if swept.no_feasible:
        no_feasible = swept.no_feasible.replace(
            "no feasible design", "no feasible design on the grid", 1
        )
    comparison = None
    fronts_path = plan.out / results.PARETO_FILE
    if fronts_path.is_file() and len(result.f):
        fronts = _read_results(fronts_path)
        mine = fronts[(fronts["case"] == case.name) & (fronts["topology"] == topo)]
        if len(mine):
            ideal, nadir = hv_scale(study)
            hv = compare(objective_matrix(study, mine), result.f, ideal, nadir)
            comparison = HypervolumeComparison(hv["hv_front"], hv["hv_reference"], hv["difference"])
    return SweepOutcome(path, front, result, no_feasible, comparison)


def _read_results(path: Path) -> pd.DataFrame:
    try:
        return pd.read_csv(path)
    except (ValueError, pd.errors.ParserError) as exc:  # EmptyDataError is a ValueError
        raise EvptError(f"{path}: cannot read it as a results table ({exc})") from None
