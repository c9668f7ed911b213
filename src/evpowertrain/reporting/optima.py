"""The constrained optima of a study's fronts (e.g. least energy within a 0-100 km/h time) and
the case-study vehicle beside them, as tidy tables read from `fronts.csv` rows."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from evpowertrain.evaluation import evaluate
from evpowertrain.model.design import default_design
from evpowertrain.model.topology import topology
from evpowertrain.optimisation.objectives import METRICS
from evpowertrain.optimisation.study import Constraint, Optimum, Study

#: Design variables as in fronts.csv (NaN where a topology has no such variable).
VARIABLE_COLUMNS = ("front_kw", "rear_kw", "front_ratio", "rear_ratio", "battery_kwh", "cells")
CASE_STUDY = "case study"
OPTIMUM = "optimum"


def metric_columns(range_cycle: str = "nedc") -> list[str]:
    """Result columns of every metric: energy, 0-100 km/h, cost, range, mass."""
    return [m.column(range_cycle) for m in METRICS.values()]


def tidy_fronts(fronts: pd.DataFrame) -> pd.DataFrame:
    """`fronts` as written or read back from CSV: `feasible` boolean, `on_bound` a string
    ('' where no variable is at a bound)."""
    out = fronts.reset_index(drop=True)
    out["feasible"] = out["feasible"].astype(bool)
    bound = out["on_bound"] if "on_bound" in out else pd.Series(index=out.index)
    out["on_bound"] = bound.astype(object).fillna("").astype(str)
    return out


def total_kw(table: pd.DataFrame) -> pd.Series:
    """Total machine power of each row (kW): per-machine ratings times machines per axle."""
    front = table["topology"].map(lambda t: topology(t).front.machines)
    rear = table["topology"].map(lambda t: topology(t).rear.machines)
    parts = pd.concat([table["front_kw"] * front, table["rear_kw"] * rear], axis=1)
    return parts.sum(axis=1, min_count=1)


def constraint_checks(
    table: pd.DataFrame, constraints: Sequence[Constraint], range_cycle: str = "nedc"
) -> pd.DataFrame:
    """One boolean column `meets_<metric>` per constrained metric: does each row meet it."""
    checks: dict[str, pd.Series] = {}
    for c in constraints:
        value = table[METRICS[c.metric].column(range_cycle)]
        ok = pd.Series(True, index=table.index)
        if c.min is not None:
            ok &= value >= c.min
        if c.max is not None:
            ok &= value <= c.max
        key = f"meets_{c.metric}"
        checks[key] = checks[key] & ok if key in checks else ok
    return pd.DataFrame(checks, index=table.index)


def _none_found(designs: pd.DataFrame, optimum: Optimum, range_cycle: str) -> str:
    if designs.empty:
        return "no feasible design on the front"
    closest = []
    for c in optimum.constraints:
        column = METRICS[c.metric].column(range_cycle)
        best = designs[column].min() if c.max is not None else designs[column].max()
        closest.append(f"{column} = {best:.4g}")
    return (
        f"none of the {len(designs)} front designs meets "
        + " and ".join(c.describe(range_cycle) for c in optimum.constraints)
        + f" (closest: {', '.join(closest)})"
    )


def optimum_table(
    fronts: pd.DataFrame,
    optimum: Optimum,
    range_cycle: str = "nedc",
    *,
    cases: Sequence[str] | None = None,
    topologies: Sequence[str] | None = None,
    carry: Sequence[str] = (),
) -> pd.DataFrame:
    """For each case and topology, the feasible front design that minimises `optimum.minimise`
    (maximises range) among those meeting `optimum.constraints`, e.g. least energy with
    0-100 km/h <= 9.9 s.

    Columns: case, payload_kg, topology, design ('optimum'), found, reason (why nothing was
    found), front_size (feasible front designs), candidates (those meeting the constraints), the
    design variables, total_kw, every metric, `meets_<metric>` per constraint and on_bound.
    `cases` and `topologies` default to those in `fronts`; a pair with no front designs gets
    found=False. The columns of `carry` (say, a row number) are copied from the chosen rows
    too, after the rest."""
    fronts = tidy_fronts(fronts)
    target = METRICS[optimum.minimise].column(range_cycle)
    maximise = METRICS[optimum.minimise].maximise
    cases = list(cases or dict.fromkeys(fronts["case"]))
    topologies = list(topologies or dict.fromkeys(fronts["topology"]))
    feasible = fronts[fronts["feasible"]]
    payload = fronts.groupby("case")["payload_kg"].first()
    values = [c for c in (*VARIABLE_COLUMNS, *metric_columns(range_cycle), *carry) if c in fronts]
    rows = []
    for case in cases:
        for topo in topologies:
            designs = feasible[(feasible["case"] == case) & (feasible["topology"] == topo)]
            meets = constraint_checks(designs, optimum.constraints, range_cycle)
            ok = designs[meets.all(axis=1)]
            row = {
                "case": case,
                "payload_kg": payload.get(case, np.nan),
                "topology": topo,
                "design": OPTIMUM,
                "found": not ok.empty,
                "reason": "" if not ok.empty else _none_found(designs, optimum, range_cycle),
                "front_size": len(designs),
                "candidates": len(ok),
            }
            if not ok.empty:
                pick = ok[target].argmax() if maximise else ok[target].argmin()
                best = ok.index[int(pick)]
                row |= fronts.loc[best, values].to_dict() | meets.loc[best].to_dict()
                row["on_bound"] = fronts.loc[best, "on_bound"]
            rows.append(row)
    return _ordered(pd.DataFrame(rows), optimum, range_cycle)


def _ordered(table: pd.DataFrame, optimum: Optimum, range_cycle: str) -> pd.DataFrame:
    for column in (*VARIABLE_COLUMNS[:-1], *metric_columns(range_cycle)):  # cells: if given
        if column not in table:
            table[column] = np.nan
    for c in optimum.constraints:
        if f"meets_{c.metric}" not in table:
            table[f"meets_{c.metric}"] = pd.NA
    bound = table["on_bound"] if "on_bound" in table else pd.Series(index=table.index)
    table["on_bound"] = bound.astype(object).fillna("").astype(str)
    table["total_kw"] = total_kw(table)
    lead = ["case", "payload_kg", "topology", "design", "found", "reason", "front_size"]
    lead += ["candidates", *(c for c in VARIABLE_COLUMNS if c in table), "total_kw"]
    lead += metric_columns(range_cycle)
    rest = [c for c in table.columns if c not in lead and c != "on_bound"]
    return table[[*lead, *rest, "on_bound"]]


def case_study_table(study: Study) -> pd.DataFrame:
    """The case-study vehicle (its topology, machine, ratio and pack) evaluated in every case
    of `study` over its energy and range cycles, as fronts.csv rows with design='case study'."""
    rows = []
    for case in study.cases:
        vehicle = study.vehicle_for(case)
        design = default_design(vehicle, vehicle.case_study.topology)
        table = evaluate(vehicle, design, study.cycles["energy"], study.cycles["range"])
        table.insert(0, "case", case.name)
        table.insert(1, "payload_kg", case.payload_kg)
        rows.append(table)
    out = pd.concat(rows, ignore_index=True)
    out["design"] = CASE_STUDY
    out["on_bound"] = ""
    return out


def case_study_label(study: Study) -> str:
    """'case study (80 kW SM-SA, ratio 7.94, 96s2p pack)'."""
    cs = study.base_vehicle.case_study
    return (
        f"case study ({cs.machine_kw:g} kW {cs.topology}, ratio {cs.gear_ratio:.2f}, "
        f"{cs.cells_series}s{cs.cells_parallel:g}p pack)"
    )


def with_case_study(
    table: pd.DataFrame, case_study: pd.DataFrame, optimum: Optimum, range_cycle: str = "nedc"
) -> pd.DataFrame:
    """`table` (an `optimum_table`) with the case study's row first in each case and
    `vs_case_study_pct`: the optimised metric relative to the case study's (%, NaN where the
    case study cannot complete its runs)."""
    target = METRICS[optimum.minimise].column(range_cycle)
    cs = case_study[case_study["case"].isin(table["case"])].copy()
    cs["found"] = cs["feasible"].astype(bool)
    cs["reason"] = cs.get("infeasible_reason", pd.Series("", index=cs.index)).fillna("")
    cs = pd.concat([cs, constraint_checks(cs, optimum.constraints, range_cycle)], axis=1)
    cs = cs[[c for c in table.columns if c in cs]]
    parts = [
        part
        for case in dict.fromkeys(table["case"])
        for part in (cs[cs["case"] == case], table[table["case"] == case])
    ]
    out = pd.concat(parts, ignore_index=True)
    out["total_kw"] = total_kw(out)
    feasible_cs = out[(out["design"] == CASE_STUDY) & out["found"].astype(bool)]
    base = feasible_cs.set_index("case")[target]
    out["vs_case_study_pct"] = 100.0 * (out[target] / out["case"].map(base) - 1.0)
    return out[[c for c in table.columns if c != "on_bound"] + ["vs_case_study_pct", "on_bound"]]
