"""What a user reads of a study, made from its saved results (`fronts.csv`, `hypervolume.csv`):
the constrained optima (the paper's Tables 6-7), the topology guidelines (Figure 15), the
figures (Figures 13-14 and 16-17, the convergence) and `report.md` tying them together.

Everything here reads result tables only, plus one evaluation of the case-study vehicle per
case, so a report can be made again from the CSVs without optimising. For the paper's study
(`study.name == "paper"`) the tables get the paper's values beside ours and the report checks
the paper's conclusions (`evpowertrain.studies.paper`).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations
from pathlib import Path

import numpy as np
import pandas as pd

from evpowertrain import files as atomic
from evpowertrain.evaluation import evaluate
from evpowertrain.model.design import default_design
from evpowertrain.model.topology import topology
from evpowertrain.optimisation.objectives import METRICS
from evpowertrain.optimisation.pareto import hypervolume, non_dominated, normalisation
from evpowertrain.optimisation.study import Constraint, Optimum, Study
from evpowertrain.reporting.front_figures import (
    benchmarks,
    figure_stem,
    front_2d,
    front_figure,
    hypervolume_figure,
    pairs,
)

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
) -> pd.DataFrame:
    """For each case and topology, the feasible front design that minimises `optimum.minimise`
    (maximises range) among those meeting `optimum.constraints`, e.g. Table 6: least energy
    with 0-100 km/h <= 9.9 s.

    Columns: case, payload_kg, topology, design ('optimum'), found, reason (why nothing was
    found), front_size (feasible front designs), candidates (those meeting the constraints), the
    design variables, total_kw, every metric, `meets_<metric>` per constraint and on_bound.
    `cases` and `topologies` default to those in `fronts`; a pair with no front designs gets
    found=False."""
    fronts = tidy_fronts(fronts)
    target = METRICS[optimum.minimise].column(range_cycle)
    maximise = METRICS[optimum.minimise].maximise
    cases = list(cases or dict.fromkeys(fronts["case"]))
    topologies = list(topologies or dict.fromkeys(fronts["topology"]))
    feasible = fronts[fronts["feasible"]]
    payload = fronts.groupby("case")["payload_kg"].first()
    values = [c for c in (*VARIABLE_COLUMNS, *metric_columns(range_cycle)) if c in fronts]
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
                best = ok[target].idxmax() if maximise else ok[target].idxmin()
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


def topology_scores(
    fronts: pd.DataFrame, objectives: Sequence[str], case: str, range_cycle: str = "nedc"
) -> tuple[pd.Series, bool]:
    """Score of each topology of `case` on `objectives` (metric names) and whether larger is
    better. One objective: its least value over the topology's feasible front designs (most
    range). Several: the hypervolume of the topology's non-dominated front in those objectives,
    normalised on the union of every topology's feasible designs of the case (ideal 0, nadir 1,
    reference point 1.1)."""
    fronts = tidy_fronts(fronts)
    points = fronts[(fronts["case"] == case) & fronts["feasible"]]
    topologies = list(dict.fromkeys(points["topology"]))
    columns = [METRICS[m].column(range_cycle) for m in objectives]
    sign = np.array([-1.0 if METRICS[m].maximise else 1.0 for m in objectives])
    f = points[columns].to_numpy(float) * sign
    finite = np.isfinite(f).all(axis=1)
    if len(objectives) == 1:
        groups = points[finite].groupby("topology", sort=False)[columns[0]]
        maximise = METRICS[objectives[0]].maximise
        return (groups.max() if maximise else groups.min()).reindex(topologies), maximise
    if not finite.any():
        return pd.Series(0.0, index=topologies), True
    ideal, nadir = normalisation(f[finite])
    scores = {}
    for topo in topologies:
        own = f[finite & (points["topology"] == topo).to_numpy()]
        scores[topo] = hypervolume(own[non_dominated(own)], ideal, nadir)
    return pd.Series(scores, dtype=float), True


def guideline_table(
    fronts: pd.DataFrame, objectives: Sequence[str], case: str, range_cycle: str = "nedc"
) -> pd.DataFrame:
    """Which topology is best for each objective and each set of objectives in `case` (the
    paper's Figure 15), one row per objective set: each pair and, with three objectives, all of
    them (`topology_scores`: least value for one objective, largest normalised hypervolume for
    a set). margin_pct is how much worse the runner-up is, in % of the best value;
    best_front_size counts the best topology's non-dominated designs in those objectives and
    best_on_bound those of them at a design bound (by variable and bound)."""
    sets = [(m,) for m in objectives] + list(combinations(objectives, 2))
    if len(objectives) >= 3:
        sets.append(tuple(objectives))
    fronts = tidy_fronts(fronts)
    points = fronts[(fronts["case"] == case) & fronts["feasible"]]
    rows = []
    for names in sets:
        values, larger_better = topology_scores(points, names, case, range_cycle)
        values = values.dropna().sort_values(ascending=not larger_better, kind="stable")
        if len(names) == 1:
            m = METRICS[names[0]]
            measure = f"{'max' if m.maximise else 'min'} {m.column(range_cycle)} ({m.unit})"
        else:
            measure = f"{len(names)}-D hypervolume, normalised on the case's designs"
        ranked = list(values.index)
        best = values.iloc[0] if len(values) else np.nan
        runner = values.iloc[1] if len(values) > 1 else np.nan
        with np.errstate(divide="ignore", invalid="ignore"):
            margin = 100.0 * np.float64(best - runner if larger_better else runner - best)
            margin /= abs(best)
        front = (
            front_2d(points[points["topology"] == ranked[0]], names, range_cycle)
            if ranked
            else points.iloc[:0]
        )
        bound = front["on_bound"][front["on_bound"] != ""].value_counts()
        rows.append(
            {
                "case": case,
                "objectives": "+".join(names),
                "kind": {1: "single", 2: "pair"}.get(len(names), "all"),
                "measure": measure,
                "best": ranked[0] if ranked else "",
                "best_value": best,
                "runner_up": ranked[1] if len(ranked) > 1 else "",
                "runner_up_value": runner,
                "margin_pct": margin,
                "ranking": " > ".join(ranked),
                "values": "; ".join(f"{t} {v:.4g}" for t, v in values.items()),
                "best_front_size": len(front),
                "best_on_bound": "; ".join(
                    f"{k.replace('; ', ' & ')} ({n})" for k, n in bound.items()
                ),
            }
        )
    return pd.DataFrame(rows)


# ---- report.md ----


def _fmt(value, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)) or value is pd.NA:
        return "-"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "**no**"
    if isinstance(value, int | np.integer):
        return f"{value:d}"
    if isinstance(value, float | np.floating):
        return f"{value:.{digits}f}"
    return str(value)


def markdown_table(frame: pd.DataFrame) -> list[str]:
    """`frame` (already formatted as text) as a Markdown table (pandas' `to_markdown` needs
    the optional `tabulate`)."""
    cells = frame.astype(str).map(lambda s: s.replace("|", "\\|").replace("\n", " "))
    lines = ["| " + " | ".join(map(str, frame.columns)) + " |"]
    lines.append("| " + " | ".join("---" for _ in frame.columns) + " |")
    lines += ["| " + " | ".join(row) + " |" for row in cells.itertuples(index=False)]
    return lines


def _with_paper(row: pd.Series, column: str, digits: int, paper_column: str = "") -> str:
    ours = _fmt(row.get(column), digits)
    paper = row.get(paper_column or f"paper_{column}")
    if paper is None or not np.isfinite(paper):
        return ours
    return f"{ours} ({_fmt(paper, digits)})"


def _study_lines(study: Study) -> list[str]:
    sense = {True: "maximised", False: "minimised"}
    lines = [f"# Study `{study.name}`", ""]
    if study.description:
        lines += [study.description, ""]
    lines += ["## Study definition", ""]
    lines.append(
        "- **Objectives:** "
        + "; ".join(
            f"{m.label} `{m.column(study.range_cycle)}` ({m.unit}, {sense[m.maximise]})"
            for m in study.objective_metrics
        )
    )
    lines.append(
        "- **Constraints:** "
        + ("; ".join(c.describe(study.range_cycle) for c in study.constraints) or "none")
        + "; every design must follow the cycles and reach 100 km/h"
    )
    lines.append(
        f"- **Cycles:** energy over `{study.energy_cycle}`, range over `{study.range_cycle}`"
        + (f", must also follow {', '.join(study.follow_cycles)}" if study.follow_cycles else "")
    )
    lines.append(
        "- **Cases:** "
        + "; ".join(f"`{c.name}` (payload {c.payload_kg:g} kg)" for c in study.cases)
    )
    lines.append(f"- **Topologies:** {', '.join(study.topologies)}; battery as `{study.battery}`")
    lines.append(
        f"- **Algorithm:** NSGA-II (pymoo), population {study.algorithm.population}, "
        f"{study.algorithm.generations} generations, seed {study.seed}"
    )
    hv = study.hypervolume
    if hv.ideal and hv.nadir:
        lines.append(
            "- **Hypervolume normalisation** (ideal -> 0, nadir -> 1, reference 1.1): "
            + "; ".join(f"{o} {hv.ideal[o]:g} to {hv.nadir[o]:g}" for o in study.objectives)
        )
    lines += ["", "Design bounds (per machine):", ""]
    bounds = [
        {
            "topology": t,
            "variable": v.name,
            "lower": f"{v.lower:g}",
            "upper": f"{v.upper:g}",
            "unit": v.unit or "-",
        }
        for t in study.topologies
        for v in study.space(t).variables
    ]
    return lines + markdown_table(pd.DataFrame(bounds)) + [""]


def _fronts_lines(study: Study, fronts: pd.DataFrame, history: pd.DataFrame) -> list[str]:
    rows = []
    last = history.groupby(["case", "topology"]).last() if len(history) else pd.DataFrame()
    for case in study.cases:
        for topo in study.topologies:
            designs = fronts[(fronts["case"] == case.name) & (fronts["topology"] == topo)]
            run = last.loc[(case.name, topo)] if (case.name, topo) in last.index else {}
            rows.append(
                {
                    "case": case.name,
                    "topology": topo,
                    "front designs": len(designs),
                    "feasible": int(designs["feasible"].sum()),
                    "on a bound": int((designs["on_bound"] != "").sum()),
                    "generations": _fmt(run.get("generation"), 0),
                    "evaluations": _fmt(run.get("evaluations"), 0),
                    "final hypervolume": _fmt(run.get("hypervolume"), 4),
                }
            )
    return [
        "## Fronts",
        "",
        "The front of each run is the non-dominated set of every feasible design it evaluated "
        "(`fronts.csv`); its hypervolume is on the study's normalised objectives "
        "(`hypervolume.csv`).",
        "",
        *markdown_table(pd.DataFrame(rows)),
        "",
    ]


def _optimum_lines(
    study: Study, optimum: Optimum, table: pd.DataFrame, paper_table: str | None
) -> list[str]:
    target = METRICS[optimum.minimise]
    goal = "maximum" if target.maximise else "minimum"
    rule = " and ".join(c.describe(study.range_cycle) for c in optimum.constraints) or "nothing"
    lines = [
        f"### `{optimum.name}.csv`: {goal} {target.label.lower()} subject to {rule}"
        + (f" (paper {paper_table})" if paper_table else ""),
        "",
    ]
    paper = any(c.startswith("paper_") for c in table.columns)
    if paper:
        lines += [
            "Ours with the paper's value in brackets. The paper's battery capacities are "
            "converted from its 3.8 V per cell to our 3.7 V (x 3.7/3.8; the printed figures are "
            "`paper_battery_kwh` in the CSV), as its costs follow 3.7 V.",
            "",
        ]
    col = target.column(study.range_cycle)
    rows = []
    for _, r in table.iterrows():
        value = (
            {
                "front kW": _with_paper(r, "front_kw", 1),
                "rear kW": _with_paper(r, "rear_kw", 1),
                "front ratio": _with_paper(r, "front_ratio", 2),
                "rear ratio": _with_paper(r, "rear_ratio", 2),
                "battery kWh": _with_paper(r, "battery_kwh", 2, "paper_battery_kwh_at_3v7"),
                "total kW": _fmt(r["total_kw"], 1),
                "energy kWh/100 km": _with_paper(r, "energy_kwh_per_100km", 2),
                "0-100 km/h s": _with_paper(r, "accel_0_100_s", 2),
                "cost US$": _with_paper(r, "cost_usd", 0),
                f"{target.name} vs case study %": _with_paper(
                    r, "vs_case_study_pct", 1, "paper_vs_case_study_pct"
                ),
            }
            if r["found"]
            else {
                "front kW": (
                    "cannot complete its runs: " if r["design"] == CASE_STUDY else "not found: "
                )
                + r["reason"]
            }
        )
        rows.append(
            {
                "case": r["case"],
                "design": r["topology"] if r["design"] == OPTIMUM else CASE_STUDY,
                **value,
                "on a bound": f"**{r['on_bound']}**" if r["on_bound"] else "",
            }
        )
    lines += markdown_table(pd.DataFrame(rows).fillna(""))
    flagged = table[table["on_bound"] != ""]
    if len(flagged):
        lines += [
            "",
            "**Optima on a design bound** (the optimum may lie beyond it: widen the "
            "bound in the study file and run again):",
            "",
        ]
        lines += [f"- {r.case} {r.topology}: {r.on_bound}" for r in flagged.itertuples(index=False)]
    if f"{col}_diff_pct" in table:
        diff = table.dropna(subset=[f"{col}_diff_pct"])
        lines += [
            "",
            f"{target.label} against the paper's: "
            + "; ".join(
                f"{'case study' if r.design == CASE_STUDY else r.topology} "
                f"{getattr(r, f'{col}_diff_pct'):+.1f} %"
                for r in diff.itertuples(index=False)
            )
            + ".",
        ]
    return lines + [""]


def _guideline_lines(guidelines: pd.DataFrame) -> list[str]:
    view = pd.DataFrame(
        {
            "case": guidelines["case"],
            "objectives": guidelines["objectives"],
            "measure": guidelines["measure"],
            "best": guidelines["best"] + " (" + guidelines["best_value"].map(_fmt4) + ")",
            "runner-up": guidelines["runner_up"]
            + " ("
            + guidelines["runner_up_value"].map(_fmt4)
            + ")",
            "margin %": guidelines["margin_pct"].map(lambda v: _fmt(v, 1)),
            "ranking": guidelines["ranking"],
            "best's front (on a bound)": [
                f"{n}" + (f" (**{b}**)" if b else "")
                for n, b in zip(
                    guidelines["best_front_size"],
                    guidelines["best_on_bound"].fillna(""),
                    strict=True,
                )
            ],
        }
    )
    if "paper_best" in guidelines:
        view["paper's best"] = guidelines["paper_best"].fillna("")
        view["agrees"] = [
            _fmt(bool(a)) if p else ""
            for a, p in zip(guidelines["agrees"], view["paper's best"], strict=True)
        ]
    single = guidelines[(guidelines["kind"] != "single") & (guidelines["best_front_size"] == 1)]
    notes = [
        f"- {r.case} {r.objectives}: the best ({r.best}) has a front of one design, so these "
        "objectives do not conflict for it (its best design in one is also its best in the other)."
        for r in single.itertuples(index=False)
    ]
    return [
        "## Topology guidelines (paper Figure 15)",
        "",
        "Best topology per objective (least value over its front) and per set of objectives "
        "(largest hypervolume of its front in those objectives, normalised on the union of all "
        "topologies' designs of the case); margin = how much worse the runner-up is, % of the "
        "best; the best topology's front in those objectives, with its designs at a design "
        "bound (a best at a bound may be the bound's doing: widen it and run again) "
        "(`guidelines.csv`).",
        "",
        *markdown_table(view),
        "",
        *notes,
        *([""] if notes else []),
    ]


def _fmt4(value) -> str:
    return "-" if not np.isfinite(value) else f"{value:.4g}"


def write_report(
    out: Path,
    study: Study,
    fronts: pd.DataFrame,
    history: pd.DataFrame,
    sweep_check: pd.DataFrame | None = None,
    seconds: float | None = None,
    no_feasible: dict[str, str] | None = None,
) -> list[Path]:
    """Write the optima tables (`<optimum name>.csv`), `guidelines.csv`, the front and
    convergence figures (PNG and SVG), for the paper's study `conclusions.csv`, and `report.md`
    to `out`. `sweep_check` (columns case, topology, hv_front, hv_reference, difference) and the
    run time `seconds` are reported when given, and so are the runs that found no feasible
    design (`no_feasible`: {"case topology": message with the closest violations}). Returns
    the paths written."""
    from evpowertrain.studies import paper as paper_study

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paper = paper_study if study.name == paper_study.STUDY_NAME else None
    fronts = tidy_fronts(fronts)
    cases = [c.name for c in study.cases]
    case_study = case_study_table(study)
    files: list[Path] = []

    tables = {}
    for optimum in study.optima:
        table = optimum_table(
            fronts, optimum, study.range_cycle, cases=cases, topologies=study.topologies
        )
        table = with_case_study(table, case_study, optimum, study.range_cycle)
        if paper:
            table = paper.with_paper(table, optimum.name)
        tables[optimum.name] = table
        files.append(out / f"{optimum.name}.csv")
        atomic.write_csv(files[-1], table, float_format="%.6g")

    guidelines = pd.concat(
        [guideline_table(fronts, study.objectives, c, study.range_cycle) for c in cases],
        ignore_index=True,
    )
    if paper:
        guidelines = paper.with_paper_guidelines(guidelines)
    files.append(out / "guidelines.csv")
    atomic.write_csv(files[-1], guidelines, float_format="%.6g")

    figures: list[tuple[str, Path]] = []
    marks = benchmarks(study.optima)
    label = case_study_label(study)
    for case in cases:
        cs = case_study[case_study["case"] == case].iloc[0]
        for x, y in pairs(study.objectives):
            stem = figure_stem(x, y, case)
            number = paper.FIGURES.get(stem) if paper else None
            name = f"fig{number}_{stem}" if number else stem
            written = front_figure(
                fronts,
                case,
                x,
                y,
                out / name,
                range_cycle=study.range_cycle,
                benchmark=marks.get(x),
                reference=cs.to_dict() if cs["feasible"] else None,
                reference_label=label,
            )
            files += written
            caption = f"{METRICS[y].label} against {METRICS[x].label.lower()}, {case}"
            figures.append((caption + (f" (paper Figure {number})" if number else ""), written[0]))
    if len(history):
        written = hypervolume_figure(history, out / "hypervolume")
        files += written
        figures.append(("Hypervolume of each run's front per generation", written[0]))

    checks = None
    if paper:
        checks = paper.conclusions(fronts, tables, guidelines)
        files.append(out / "conclusions.csv")
        atomic.write_csv(files[-1], checks)

    lines = _study_lines(study) + _fronts_lines(study, fronts, history)
    if no_feasible:
        lines += ["## Runs with no feasible design", ""]
        lines += [f"- **{key}**: {message}" for key, message in no_feasible.items()] + [""]
    lines += ["## Constrained optima", ""]
    infeasible_cs = case_study[~case_study["feasible"].astype(bool)]
    lines += [
        f"- The {label} cannot complete its runs in `{r.case}` ({r.infeasible_reason}): it is "
        "shown without values and has no star in that case's figures."
        for r in infeasible_cs.itertuples(index=False)
    ]
    lines += [""] if len(infeasible_cs) else []
    for optimum in study.optima:
        number = paper.TABLES.get(optimum.name) if paper else None
        lines += _optimum_lines(study, optimum, tables[optimum.name], number)
    lines += _guideline_lines(guidelines)
    lines += [
        "## Figures",
        "",
        "Markers and lines: each topology's non-dominated front in the two objectives shown; "
        "faint dots: all its front designs (non-dominated in all the objectives); vertical "
        "line: the benchmark that an optimum is constrained to; star: the case study.",
        "",
    ]
    for caption, path in figures:
        lines += [
            f"![{caption}]({path.name})",
            "",
            f"*{caption}* ([SVG]({path.with_suffix('.svg').name}))",
            "",
        ]
    if sweep_check is not None:
        lines += _sweep_lines(sweep_check)
    if checks is not None:
        lines += _conclusion_lines(checks)
    if seconds is not None:
        lines += [f"Run time: {seconds:.1f} s.", ""]
    files.append(out / "report.md")
    atomic.write_text(files[-1], "\n".join(lines))
    return files


def _sweep_lines(sweep: pd.DataFrame) -> list[str]:
    extra = [c for c in ("points_per_variable", "evaluated", "within_1pct") if c in sweep]
    view = sweep[["case", "topology", "hv_front", "hv_reference", "difference", *extra]].copy()
    for column in ("hv_front", "hv_reference", "difference"):
        view[column] = view[column].map(lambda v: _fmt(float(v), 4))
    if "within_1pct" in view:
        view["within_1pct"] = view["within_1pct"].map(lambda v: _fmt(bool(v)))
    return [
        "## Optimiser check against the sweep",
        "",
        "Hypervolume of the optimised front and of the dense full-factorial reference "
        "(`evpt sweep`) on the same normalisation.",
        "",
        *markdown_table(view),
        "",
    ]


def _conclusion_lines(checks: pd.DataFrame) -> list[str]:
    columns = ["id", "section", "claim", "quantity", "ours", "holds", "note", "why_not"]
    view = checks[[c for c in columns if c in checks]].copy()
    view["holds"] = view["holds"].map(lambda h: "holds" if h else "**does not hold**")
    return [
        "## The paper's conclusions, checked on our numbers",
        "",
        f"{int(checks['holds'].sum())} of {len(checks)} claims hold (`conclusions.csv`).",
        "",
        *markdown_table(view),
        "",
    ]
