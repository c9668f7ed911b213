"""What the explorer shows of an optimisation study, read from its saved results folder: each
case and topology's front (with a design id per row), the case study, the study's constrained
optima, the hypervolume per generation, the guideline scores and the reference sweeps, as plain
arrays and numbers ready for the page.

A design's id is `<case>/<topology>/<k>`: its k-th row (from 0) among that case and topology's
rows of `fronts.csv`, in the file's order.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from evpowertrain.errors import EvptError, invalid, kind_of, read_json
from evpowertrain.explorer.tables import numbers, value
from evpowertrain.folders import read_manifest
from evpowertrain.optimisation.objectives import METRICS
from evpowertrain.optimisation.study import Study, study_from_dict
from evpowertrain.outputs import (
    GUIDELINES_FILE,
    SWEEP_PARETO_FILE,
    SWEEP_STUDY_FILE,
)
from evpowertrain.reporting.optima import case_study_table, optimum_table
from evpowertrain.results import REQUIRED_FILES, SavedResults, read_designs, read_results

#: The metrics the explorer plots and constrains, in the order of its controls: all of
#: `optimisation.objectives.METRICS`, so that every optimum of a study can be set on the page.
EXPLORER_METRICS = ("energy", "accel", "cost", "range", "mass")
#: Design variables with their labels and units, as in fronts.csv (absent ones are left out).
VARIABLES = (
    ("front_kw", "front machine", "kW"),
    ("front_ratio", "front gear ratio", "-"),
    ("rear_kw", "rear machine", "kW"),
    ("rear_ratio", "rear gear ratio", "-"),
    ("battery_kwh", "battery", "kWh"),
    ("cells_series", "cells in series", "-"),
    ("cells_parallel", "cells in parallel", "-"),
)


def design_id(case: str, topology: str, k: int) -> str:
    """The id of the k-th row (from 0) of `case` and `topology` in fronts.csv."""
    return f"{case}/{topology}/{k}"


@dataclass(frozen=True)
class Front:
    """One case and topology's rows of fronts.csv, in the file's order, with their ids."""

    case: str
    topology: str
    rows: pd.DataFrame  # reset index: row k has id design_id(case, topology, k)

    def ids(self) -> list[str]:
        return [design_id(self.case, self.topology, k) for k in range(len(self.rows))]


@dataclass(frozen=True)
class StudyResults:
    """A study's saved results as the explorer reads them."""

    results: SavedResults
    fronts: list[Front]
    #: whose fronts: "optimiser" (fronts.csv) or "sweep" (sweep_front.csv of `evpt sweep` alone)
    source: str = "optimiser"

    @property
    def study(self) -> Study:
        return self.results.study

    def front(self, case: str, topology: str) -> Front | None:
        for f in self.fronts:
            if f.case == case and f.topology == topology:
                return f
        return None


def read_study_results(out: Path) -> StudyResults:
    """The results folder `out` of `evpt optimise` / `evpt study paper`, whole: an `EvptError`
    naming what is missing or unreadable otherwise."""
    results = read_results(out)
    check_whole(results)
    return StudyResults(results, _fronts(results.pareto, results.study, results.study.topologies))


def _fronts(rows: pd.DataFrame, study: Study, topologies: list[str]) -> list[Front]:
    """The rows of each case of `study` and each of `topologies`, as fronts (empty where
    `rows` has none)."""
    fronts = []
    for case in study.cases:
        for topo in topologies:
            mine = rows[(rows["case"] == case.name) & (rows["topology"] == topo)]
            fronts.append(Front(case.name, topo, mine.reset_index(drop=True)))
    return fronts


#: The columns of guidelines.csv the page reads.
GUIDELINE_COLUMNS = ("case", "objectives", "kind", "measure", "best", "values")


def check_whole(results: SavedResults) -> None:
    """An `EvptError` unless the saved results hold what the page reads beyond what
    `results.read_results` checks (every table whole, every case and topology's designs and
    generations, the metrics' and design variables' columns): guidelines.csv's columns."""
    _require(results.out, GUIDELINES_FILE, results.guidelines, set(GUIDELINE_COLUMNS))


def _require(out: Path, name: str, table: pd.DataFrame, columns: set[str]) -> None:
    missing = sorted(columns - set(table.columns))
    if missing:
        raise EvptError(
            f"results folder {out}: {name} lacks the column(s) {', '.join(missing)}; "
            "write the results again (evpt optimise, or evpt report for the report's tables)"
        )


def read_sweep_results(out: Path) -> StudyResults:
    """The folder `out` of `evpt sweep` alone (sweep_front.csv and sweep_study.json, no
    optimisation run): the sweeps' fronts stand for the fronts, with no hypervolume history
    and no guidelines."""
    missing = [n for n in (SWEEP_PARETO_FILE, SWEEP_STUDY_FILE) if not (out / n).is_file()]
    if missing:
        raise EvptError(
            f"results folder {out}: {', '.join(missing)} missing; run `evpt sweep` into it again"
        )
    raw = read_json(out / SWEEP_STUDY_FILE, "file")
    if not isinstance(raw, dict):
        raise invalid(f"{out}/{SWEEP_STUDY_FILE}", kind_of(raw), "a JSON object (the study)")
    study = study_from_dict(raw, SWEEP_STUDY_FILE)
    rows = read_designs(out / SWEEP_PARETO_FILE)  # refuses a file cut off, too
    need = {m["column"] for m in metric_info(study).values()} | {"case", "topology", "feasible"}
    _require(out, SWEEP_PARETO_FILE, rows, need)
    swept = [t for t in study.topologies if t in set(rows.get("topology", []))]
    if rows.empty or not swept:
        raise EvptError(f"results folder {out}: {SWEEP_PARETO_FILE} holds no designs")
    study = study.model_copy(update={"topologies": swept})
    history = pd.DataFrame(columns=["case", "topology", "generation", "hypervolume"])
    results = SavedResults(out, study, rows, history, {}, pd.DataFrame())
    fronts = [f for f in _fronts(rows, study, swept) if len(f.rows)]
    return StudyResults(results, fronts, source="sweep")


def is_sweep_folder(out: Path) -> bool:
    """Does `out` hold (at least part of) an `evpt sweep`'s results and no optimisation run?"""
    return not is_study_folder(out) and any(
        (out / n).exists() for n in (SWEEP_PARETO_FILE, SWEEP_STUDY_FILE)
    )


def is_study_folder(out: Path) -> bool:
    """Does `out` hold (at least part of) an optimisation run's results?"""
    return any((out / name).exists() for name in REQUIRED_FILES)


def metric_info(study: Study) -> dict[str, dict]:
    """Column, label, unit and sense of each explorer metric, with the study's cycles."""
    names = {"energy": study.energy_cycle.upper(), "range": study.range_cycle.upper()}
    out = {}
    for name in EXPLORER_METRICS:
        m = METRICS[name]
        label = {"energy": f"{names['energy']} energy", "range": f"{names['range']} range"}.get(
            name, m.label
        )
        out[name] = {
            "column": m.column(study.range_cycle),
            "label": label,
            "unit": m.unit,
            "maximise": m.maximise,
        }
    return out


def front_columns(front: Front, metrics: dict[str, dict]) -> dict:
    """One front as arrays for the page: ids, metrics by short name, variables by column."""
    rows = front.rows
    out: dict = {
        "ids": front.ids(),
        "feasible": [bool(v) for v in rows["feasible"]],
        "on_bound": [str(v) for v in rows.get("on_bound", pd.Series("", index=rows.index))],
        "metrics": {name: numbers(rows[m["column"]]) for name, m in metrics.items()},
        "variables": {
            column: numbers(rows[column])
            for column, _, _ in VARIABLES
            if column in rows and rows[column].notna().any()
        },
    }
    return out


def case_study_points(study: Study, metrics: dict[str, dict]) -> dict[str, dict]:
    """The case-study vehicle evaluated in each case: its metrics, variables and feasibility."""
    table = case_study_table(study)
    out = {}
    for _, row in table.iterrows():
        out[str(row["case"])] = {
            "topology": str(row["topology"]),
            "feasible": bool(row["feasible"]),
            "reason": str(row.get("infeasible_reason", "") or ""),
            "metrics": {n: value(row[m["column"]]) for n, m in metrics.items()},
            "variables": {
                c: value(row[c]) for c, _, _ in VARIABLES if c in row and pd.notna(row[c])
            },
        }
    return out


def optima_settings(study: Study) -> list[dict]:
    """The study's constrained optima as control settings: what is minimised and the limits."""
    out = []
    for o in study.optima:
        limits: dict[str, dict[str, float | None]] = {}
        for c in o.constraints:  # every metric has its controls (EXPLORER_METRICS)
            limits.setdefault(c.metric, {"min": None, "max": None})
            if c.min is not None:
                limits[c.metric]["min"] = c.min
            if c.max is not None:
                limits[c.metric]["max"] = c.max
        described = " and ".join(c.describe(study.range_cycle) for c in o.constraints)
        out.append(
            {
                "name": o.name,
                "minimise": o.minimise,
                "limits": limits,
                "label": f"{o.name}: least {o.minimise} with {described}",
            }
        )
    return out


def optimum_ids(data: StudyResults) -> dict[str, list[str]]:
    """The design id of each of the study's constrained optima, per optimum name (those found),
    picked by `reporting.optima.optimum_table` from the saved fronts."""
    study = data.study
    out: dict[str, list[str]] = {o.name: [] for o in study.optima}
    rows = [f.rows.assign(front_row=np.arange(len(f.rows))) for f in data.fronts if len(f.rows)]
    if not rows:  # no run found a feasible design: no optimum anywhere
        return out
    pareto = pd.concat(rows, ignore_index=True)
    cases = [c.name for c in study.cases]
    for o in study.optima:
        table = optimum_table(
            pareto,
            o,
            study.range_cycle,
            cases=cases,
            topologies=study.topologies,
            carry=("front_row",),
        )
        found = table[table["found"].astype(bool)]
        out[o.name] = [
            design_id(str(row["case"]), str(row["topology"]), int(row["front_row"]))
            for _, row in found.iterrows()
        ]
    return out


def history_lines(results: SavedResults) -> dict[str, dict[str, dict]]:
    """Hypervolume per generation, per case and topology."""
    out: dict[str, dict[str, dict]] = {}
    for (case, topo), runs in results.history.groupby(["case", "topology"], sort=False):
        out.setdefault(str(case), {})[str(topo)] = {
            "generation": [int(g) for g in runs["generation"]],
            "hypervolume": numbers(runs["hypervolume"]),
        }
    return out


def guideline_rows(results: SavedResults) -> list[dict]:
    """Each guideline (case and objective set) with every topology's score relative to the
    best, in % (100 = the best; for a minimised metric best/value, for a hypervolume
    value/best)."""
    rows = []
    for _, g in results.guidelines.iterrows():
        scores = _parse_values(str(g.get("values", "")))
        if not scores:
            continue
        # a hypervolume, or a maximised metric ("max range_..."), is better the larger it is
        larger = g["kind"] != "single" or str(g["measure"]).startswith("max")
        best = max(scores.values()) if larger else min(scores.values())
        relative = {
            t: (100.0 * (v / best if larger else best / v)) if v and best else None
            for t, v in scores.items()
        }
        rows.append(
            {
                "case": str(g["case"]),
                "objectives": str(g["objectives"]),
                "measure": str(g["measure"]),
                "best": str(g["best"]),
                "paper_best": "" if pd.isna(g.get("paper_best")) else str(g.get("paper_best")),
                "scores": scores,
                "relative_pct": relative,
            }
        )
    return rows


def _parse_values(text: str) -> dict[str, float]:
    """'IWM-SA 15.47; SM-SA 16.09' -> {'IWM-SA': 15.47, 'SM-SA': 16.09}."""
    out = {}
    for part in text.split(";"):
        name, _, value = part.strip().rpartition(" ")
        try:
            out[name] = float(value)
        except ValueError:
            continue
    return out


def sweep_points(data: StudyResults, metrics: dict[str, dict]) -> dict[str, dict[str, dict]]:
    """The reference sweeps' fronts per case and topology (metrics only): the study's, or those
    `evpt sweep` wrote beside the run; none where the sweeps are the fronts themselves. Only
    those swept for the problem the run's front solves (`sweep_problems`) are drawn."""
    if data.source == "sweep":
        return {}
    table = data.results.sweep_pareto
    path = data.results.out / SWEEP_PARETO_FILE
    if table is None and path.is_file():
        table = read_designs(path)
    out: dict[str, dict[str, dict]] = {}
    if table is None or table.empty:
        return out
    same, _ = sweep_problems(data.results.out, table)
    for (case, topo), rows in table.groupby(["case", "topology"], sort=False):
        if (str(case), str(topo)) not in same:
            continue
        out.setdefault(str(case), {})[str(topo)] = {
            name: numbers(rows[m["column"]]) for name, m in metrics.items()
        }
    return out


def sweep_problems(out: Path, table: pd.DataFrame) -> tuple[set[tuple[str, str]], list[str]]:
    """Which (case, topology) sweeps of `table` (sweep_front.csv of folder `out`) were swept
    for the very problem the run's front of that case and topology solves (the problem
    fingerprints the folder's manifest records for both), and a notice for each one left
    out (another study's or settings', or one the manifest does not vouch for)."""
    manifest = read_manifest(out)
    problems = manifest.problems if manifest is not None else {}
    fronts, sweeps = problems.get("fronts", {}), problems.get("sweep", {})
    same: set[tuple[str, str]] = set()
    notes = []
    for case, topo in sorted(set(zip(table["case"], table["topology"], strict=True))):
        key = f"{case} {topo}"
        if sweeps.get(key) is not None and sweeps.get(key) == fronts.get(key):
            same.add((str(case), str(topo)))
        else:
            notes.append(
                f"the dense sweep of {key} in {SWEEP_PARETO_FILE} is left out: it was not swept "
                "for the problem of this run's front (another study, other settings or data)"
            )
    return same, notes
