"""Running a study: every payload case x every topology through NSGA-II, then the results a
user reads (fronts.csv, hypervolume.csv, the constrained optima, figures, report.md).

Per case and topology the optimiser checkpoints to `DIR/checkpoints/<case>__<topology>.pkl`;
`resume=True` carries on from those files. Outputs are written from the fronts only, so the
report and figures can be made again from the saved CSVs (`report.write_report`).
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from evpowertrain.design_space import DesignSpace
from evpowertrain.evaluate import evaluate
from evpowertrain.objectives import METRICS
from evpowertrain.optimise import Progress, Result, optimise
from evpowertrain.problem import Bound, SizingProblem
from evpowertrain.study import Case, Study
from evpowertrain.topology import topology

# Design columns of fronts.csv (NaN where a topology has no such variable).
DESIGN_COLUMNS = ("front_kw", "front_ratio", "rear_kw", "rear_ratio", "battery_kwh")


def problem_for(study: Study, case: Case, topo: str, extra: list[Bound] | None = None):
    """The pymoo problem of one case and topology of `study` (with `extra` constraints)."""
    limits = [Bound(c.metric, c.min, c.max) for c in study.constraints] + list(extra or [])
    return SizingProblem(
        study.vehicle_for(case),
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


def fingerprint(study: Study, case: Case, topo: str) -> str:
    """A digest of everything that shapes one optimisation run (for checkpoint matching)."""
    data = study.model_dump(exclude={"output", "description", "base_dir", "optima", "sweep"})
    data["case"] = case.model_dump()
    data["topology"] = topo
    text = json.dumps(data, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def hv_scale(study: Study) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(ideal, nadir) of the hypervolume from the study, minimised (range negated); None where
    the study leaves them to the first generation."""
    hv = study.hypervolume
    if not (hv.ideal and hv.nadir):
        return None, None
    sign = np.array([-1.0 if METRICS[o].maximise else 1.0 for o in study.objectives])
    ideal = np.array([hv.ideal[o] for o in study.objectives]) * sign
    nadir = np.array([hv.nadir[o] for o in study.objectives]) * sign
    return np.minimum(ideal, nadir), np.maximum(ideal, nadir)


@dataclass
class StudyResult:
    """What a run wrote and how long it took."""

    out: Path
    fronts: pd.DataFrame
    history: pd.DataFrame
    files: list[Path] = field(default_factory=list)
    seconds: float = 0.0
    infeasible: dict[str, str] = field(default_factory=dict)


def run_optimisations(
    study: Study,
    out: Path,
    *,
    resume: bool = False,
    on_generation: Callable[[str, str, Progress], None] | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, str]]:
    """NSGA-II for every case x topology. Returns (fronts, history, no-feasible messages)."""
    fronts, history, infeasible = [], [], {}
    ideal, nadir = hv_scale(study)
    for case in study.cases:
        for topo in study.topologies:
            problem = problem_for(study, case, topo)
            result: Result = optimise(
                problem,
                study.algorithm.population,
                study.algorithm.generations,
                study.seed,
                checkpoint=out / "checkpoints" / f"{case.name}__{topo}.pkl",
                resume=resume,
                fingerprint=fingerprint(study, case, topo),
                ideal=ideal,
                nadir=nadir,
                on_generation=(lambda p, c=case.name, t=topo: on_generation(c, t, p))
                if on_generation
                else None,
            )
            fronts.append(front_table(study, case, problem.space, result.x))
            rows = pd.DataFrame([vars(p) for p in result.history])
            rows.insert(0, "topology", topo)
            rows.insert(0, "case", case.name)
            history.append(rows)
            if len(result.x) == 0:
                infeasible[f"{case.name} {topo}"] = no_feasible_message(problem, result)
    return (
        pd.concat(fronts, ignore_index=True),
        pd.concat(history, ignore_index=True),
        infeasible,
    )


def no_feasible_message(problem: SizingProblem, result: Result) -> str:
    """'no feasible design' with the constraints the closest design still violates."""
    if result.closest_g is None:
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
    fronts.to_csv(files[0], index=False, float_format="%.10g")
    history.to_csv(files[1], index=False, float_format="%.10g")
    (out / "study.json").write_text(study.model_dump_json(indent=2))
    files.append(out / "study.json")
    result = StudyResult(out, fronts, history, files, infeasible=infeasible)
    result.seconds = time.perf_counter() - start
    return result


def topology_names(study: Study) -> list[str]:
    return [topology(t).name for t in study.topologies]
