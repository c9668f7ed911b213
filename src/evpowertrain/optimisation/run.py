"""Running a study: every payload case x every topology through NSGA-II, then the results a
user reads (fronts.csv, hypervolume.csv, the constrained optima, figures, report.md).

Per case and topology the optimiser checkpoints to `DIR/checkpoints/<case>__<topology>.pkl`;
`resume=True` carries on from those files. Outputs are written from the fronts only, so the
report and figures can be made again from the saved CSVs (`report.write_report`).
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from evpowertrain.evaluation import evaluate
from evpowertrain.model.motor_map import MotorMap
from evpowertrain.optimisation.design_space import DesignSpace
from evpowertrain.optimisation.nsga2 import Progress, Result, check_checkpoint, optimise
from evpowertrain.optimisation.objectives import METRICS, metric
from evpowertrain.optimisation.problem import Bound, SizingProblem
from evpowertrain.optimisation.study import Case, Study
from evpowertrain.optimisation.sweep import SweepResult, compare, sweep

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
    """A digest of everything that shapes one optimisation run (for checkpoint matching): the
    study's settings, the vehicle's contents and its machine maps' contents (not the paths of
    their files), the cycles' traces, the case, the topology and the package version."""
    from evpowertrain._version import __version__

    vehicle = study.vehicle_for(case)
    data = study.model_dump(exclude={"output", "description", "base_dir", "optima", "sweep"})
    data["vehicle"] = vehicle.model_dump(
        exclude={
            "base_dir": True,
            "sources": True,
            "machine": {"map_file"},
            "in_wheel_machine": {"map_file"},
        }
    )
    data["case"] = case.model_dump()
    data["topology"] = topo
    data["version"] = __version__
    digest = hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode())
    for cycle in study.cycles.values():
        for trace in (cycle.time_s, cycle.speed_mps, cycle.grade):
            digest.update(np.ascontiguousarray(trace, dtype=float).tobytes())
    for motor_map in (vehicle.central_map, vehicle.in_wheel_map):
        _digest_map(digest, motor_map)
    return digest.hexdigest()[:16]


def _digest_map(digest, motor_map: MotorMap) -> None:
    """Add what the engine reads of a map to `digest` (its name and source text do not count)."""
    scalars = (motor_map.rated_power_kw, motor_map.peak_torque_nm, motor_map.max_speed_rad_s)
    digest.update(np.array(scalars, dtype=float).tobytes())
    for grid in (motor_map.loss, motor_map.envelope_motoring, motor_map.envelope_generating):
        digest.update(np.ascontiguousarray(grid, dtype=float).tobytes())


def checkpoint_path(out: Path, case: Case, topo: str) -> Path:
    """Where the run of `case` and `topo` checkpoints (topology names may hold '/')."""
    safe = re.sub(r"[^A-Za-z0-9_\-]+", "-", topo)
    return out / "checkpoints" / f"{case.name}__{safe}.pkl"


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
    if resume:  # refuse a folder of another study before anything runs, not at its turn
        for case in study.cases:
            for topo in study.topologies:
                check_checkpoint(checkpoint_path(out, case, topo), fingerprint(study, case, topo))
    for case in study.cases:
        for topo in study.topologies:
            problem = problem_for(study, case, topo)
            result: Result = optimise(
                problem,
                study.algorithm.population,
                study.algorithm.generations,
                study.seed,
                checkpoint=checkpoint_path(out, case, topo),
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


def run_sweep(
    study: Study,
    case: Case,
    topo: str,
    points: int | None = None,
    resolution: dict[str, float] | None = None,
    on_batch: Callable[[int, int], None] | None = None,
) -> tuple[pd.DataFrame, SweepResult]:
    """The dense grid of one case and topology as `fronts.csv`-style rows (`sweep_front.csv`)."""
    problem = problem_for(study, case, topo)
    if points is None:  # for the variables without a resolution
        points = study.sweep.points_for(topo)
    if resolution is None:
        resolution = study.sweep.resolution_for(topo)
    result = sweep(problem, points, resolution, on_batch=on_batch)
    return front_table(study, case, problem.space, result.x), result


def sweep_check(
    study: Study,
    fronts: pd.DataFrame,
    on_batch: Callable[[str, int, int], None] | None = None,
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
            table, result = run_sweep(
                study,
                case,
                topo,
                on_batch=(lambda d, t, lb=label: on_batch(lb, d, t)) if on_batch else None,
            )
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


def objective_matrix(study: Study, table: pd.DataFrame) -> np.ndarray:
    """Minimised objective rows (range negated) of a `fronts.csv`-style table."""
    cols = []
    for name in study.objectives:
        m = METRICS[name]
        values = table[m.column(study.range_cycle)].to_numpy(dtype=float)
        cols.append(-values if m.maximise else values)
    return np.stack(cols, axis=1) if cols else np.zeros((len(table), 0))
