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
from evpowertrain.errors import EvptError, invalid
from evpowertrain.optimisation.nsga2 import Progress
from evpowertrain.optimisation.run import run_optimisations, sweep_check
from evpowertrain.optimisation.study import Study, study_from_dict
from evpowertrain.reporting.report import write_report


@dataclass
class StudyResult:
    """What a run wrote and how long it took."""

    out: Path
    fronts: pd.DataFrame
    history: pd.DataFrame
    files: list[Path] = field(default_factory=list)
    seconds: float = 0.0
    infeasible: dict[str, str] = field(default_factory=dict)


def run_study(
    study: Study,
    out: Path | None = None,
    *,
    resume: bool = False,
    on_generation: Callable[[str, str, Progress], None] | None = None,
    on_stage: Callable[[str], None] | None = None,
) -> StudyResult:
    """Run `study` and write its results under `out` (default: the study's output folder)."""
    start = time.perf_counter()
    out = Path(out or study.output)
    out.mkdir(parents=True, exist_ok=True)
    fronts, history, infeasible = run_optimisations(
        study, out, resume=resume, on_generation=on_generation
    )
    files = [out / "fronts.csv", out / "hypervolume.csv"]
    atomic.write_text(files[0], fronts.to_csv(index=False, float_format="%.10g"))
    atomic.write_text(files[1], history.to_csv(index=False, float_format="%.10g"))
    atomic.write_text(out / "study.json", study.model_dump_json(indent=2))
    files.append(out / "study.json")
    check = None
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
        files += [out / "sweep_front.csv", out / "sweep_check.csv"]
        atomic.write_text(files[-2], sweep_fronts.to_csv(index=False, float_format="%.10g"))
        atomic.write_text(files[-1], check.to_csv(index=False, float_format="%.6g"))
    if on_stage:
        on_stage("report and figures")
    seconds = time.perf_counter() - start
    files += write_report(
        out, study, fronts, history, sweep_check=check, seconds=seconds, no_feasible=infeasible
    )
    atomic.write_text(out / "no_feasible.json", json.dumps(infeasible, indent=2))
    result = StudyResult(out, fronts, history, files, infeasible=infeasible)
    result.seconds = time.perf_counter() - start
    return result


def report_from(out: Path) -> list[Path]:
    """Write the report and figures again from the saved results of a run in `out`."""

    out = Path(out)
    needed = ("study.json", "fronts.csv", "hypervolume.csv")
    if not all((out / name).is_file() for name in needed):
        raise invalid(
            "results folder", str(out), f"a folder written by evpt optimise ({', '.join(needed)})"
        )
    try:
        study = study_from_dict(json.loads((out / "study.json").read_text()), "study.json")
        fronts = pd.read_csv(out / "fronts.csv", keep_default_na=True)
        history = pd.read_csv(out / "hypervolume.csv")
        check_path = out / "sweep_check.csv"
        check = pd.read_csv(check_path) if check_path.is_file() else None
    except (ValueError, pd.errors.ParserError) as exc:  # JSON and CSV parse errors
        raise EvptError(f"results folder {out}: cannot read its results ({exc})") from None
    missing = {"case", "topology", "feasible", "on_bound"} - set(fronts.columns)
    if missing:
        raise invalid(
            f"{out}/fronts.csv columns", sorted(fronts.columns), f"also {sorted(missing)}"
        )
    fronts["on_bound"] = fronts["on_bound"].fillna("")
    notes_path = out / "no_feasible.json"
    notes = json.loads(notes_path.read_text()) if notes_path.is_file() else None
    return write_report(out, study, fronts, history, sweep_check=check, no_feasible=notes)
