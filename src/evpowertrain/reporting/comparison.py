"""One run beside another: what moved when one thing of a study changed (tyre adhesion, a
measured machine map, a payload), made from the two runs' saved fronts alone.

Per shared case and topology, `comparison_table` gives each run's front size, the hypervolume
of its front on this study's normalisation, its best value in each objective and the study's
constrained optima (value and design variables), with the deltas (`comparison.csv`);
`guideline_comparison` the best topology per objective set in each run and whether it changed
(`comparison_guidelines.csv`); `draw_front_comparison` and `draw_guideline_comparison` the
figures; `write_comparison` writes them all (`markdown.comparison_lines` is the report's
section).

Only what both runs have is compared: their shared cases and topologies. Their objectives must
be the same, and the base run's fronts must hold every column this study reads.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from evpowertrain import files as atomic
from evpowertrain.errors import EvptError
from evpowertrain.optimisation.objectives import METRICS
from evpowertrain.optimisation.pareto import hypervolume, normalisation
from evpowertrain.optimisation.run import hv_scale, objective_matrix
from evpowertrain.optimisation.study import Study
from evpowertrain.outputs import COMPARISON_FILE, COMPARISON_GUIDELINES_FILE
from evpowertrain.reporting.front_figures import (
    axis_label,
    benchmarks,
    case_title,
    figure_stem,
    front_2d,
    pairs,
    plain,
    save,
    topology_style,
)
from evpowertrain.reporting.guidelines import guideline_scores, guideline_table, objective_sets
from evpowertrain.reporting.optima import VARIABLE_COLUMNS, optimum_table, tidy_fronts

GUIDELINES_FILE = COMPARISON_GUIDELINES_FILE
GUIDELINES_FIGURE = "compare_guidelines"
#: Study fields left out of the list of settings that differ: they name or place a run.
_NOT_SETTINGS = ("name", "description", "output", "base_dir")
#: Colour of the base run in the figures.
BASE_COLOUR = "0.6"


@dataclass(frozen=True)
class BaseRun:
    """The run compared against: its `study`, its Pareto sets (`fronts`, as in fronts.csv) and
    the folder they were read from (`folder`, as the user gave it)."""

    study: Study
    fronts: pd.DataFrame
    folder: str


@dataclass(frozen=True)
class Shared:
    """What two runs both have, in this study's order: `cases` and `topologies` (names)."""

    cases: list[str]
    topologies: list[str]


def comparable(study: Study, base: BaseRun) -> Shared:
    """The cases and topologies `study` shares with the `base` run; an error naming what
    differs if they share no case or no topology, if their objectives differ or if the base
    run's fronts lack a column this study reads (its objectives and optima)."""
    here, there = study, base.study
    where = f"cannot compare with {base.folder}"
    if set(here.objectives) != set(there.objectives):
        raise EvptError(
            f"{where}: the objectives differ ({', '.join(here.objectives)} in this run, "
            f"{', '.join(there.objectives)} in the base run)"
        )
    base_cases = {c.name for c in there.cases}
    cases = [c.name for c in here.cases if c.name in base_cases]
    if not cases:
        raise EvptError(
            f"{where}: the runs share no case ({', '.join(c.name for c in here.cases)} in this "
            f"run, {', '.join(c.name for c in there.cases)} in the base run)"
        )
    topologies = [t for t in here.topologies if t in there.topologies]
    if not topologies:
        raise EvptError(
            f"{where}: the runs share no topology ({', '.join(here.topologies)} in this run, "
            f"{', '.join(there.topologies)} in the base run)"
        )
    needed = [m.column(here.range_cycle) for m in here.objective_metrics]
    for optimum in here.optima:
        for name in (optimum.minimise, *(c.metric for c in optimum.constraints)):
            needed.append(METRICS[name].column(here.range_cycle))
    missing = [c for c in dict.fromkeys(needed) if c not in base.fronts]
    if missing:
        cycles = (
            f" (its range cycle is {there.range_cycle}, this run's {here.range_cycle})"
            if there.range_cycle != here.range_cycle
            else ""
        )
        raise EvptError(f"{where}: its fronts.csv has no {', '.join(missing)}{cycles}")
    return Shared(cases, topologies)


def setting_changes(study: Study, base: Study) -> list[tuple[str, Any, Any]]:
    """The settings of `study` that differ from `base`'s, as (field, base value, this value),
    fields one level deep (`algorithm.generations`, `vehicle_changes.tyre`); the name,
    description and output folder are not settings."""
    here, there = study.model_dump(mode="json"), base.model_dump(mode="json")
    changes = []
    for key in here:
        if key in _NOT_SETTINGS or here[key] == there.get(key):
            continue
        mine, theirs = here[key], there.get(key)
        if isinstance(mine, dict) and isinstance(theirs, dict):
            changes += [
                (f"{key}.{k}", theirs.get(k), mine.get(k))
                for k in dict.fromkeys([*theirs, *mine])
                if theirs.get(k) != mine.get(k)
            ]
        else:
            changes.append((key, theirs, mine))
    return changes


def _only(fronts: pd.DataFrame, shared: Shared) -> pd.DataFrame:
    """The rows of `fronts` in the shared cases and topologies, `tidy_fronts`."""
    keep = fronts["case"].isin(shared.cases) & fronts["topology"].isin(shared.topologies)
    return tidy_fronts(fronts[keep])


def hypervolume_scales(
    study: Study, fronts: pd.DataFrame, base: BaseRun
) -> dict[str, tuple[np.ndarray, np.ndarray] | None]:
    """Case -> (ideal, nadir) of the hypervolume of both runs' fronts (minimised objectives):
    the study's `[hypervolume]` normalisation; a study without one, the normalisation of both
    runs' feasible front designs of the case (None where there are none)."""
    shared = comparable(study, base)
    ideal, nadir = hv_scale(study)
    if ideal is not None and nadir is not None:
        return dict.fromkeys(shared.cases, (ideal, nadir))
    scales: dict[str, tuple[np.ndarray, np.ndarray] | None] = {}
    both = pd.concat([_only(fronts, shared), _only(base.fronts, shared)], ignore_index=True)
    for case in shared.cases:
        f = objective_matrix(study, both[(both["case"] == case) & both["feasible"]])
        f = f[np.isfinite(f).all(axis=1)]
        scales[case] = normalisation(f) if len(f) else None
    return scales


def _summary(
    study: Study,
    fronts: pd.DataFrame,
    shared: Shared,
    scales: dict[str, tuple[np.ndarray, np.ndarray] | None],
    variables: Sequence[str],
) -> pd.DataFrame:
    """One run's quantities per shared case and topology (the columns of `comparison_table`
    without the run suffix)."""
    fronts = _only(fronts, shared)
    feasible = fronts[fronts["feasible"]]
    rc = study.range_cycle
    optima: dict[str, dict[Any, dict[Any, Any]]] = {
        o.name: optimum_table(fronts, o, rc, cases=shared.cases, topologies=shared.topologies)
        .set_index(["case", "topology"])
        .to_dict("index")
        for o in study.optima
    }
    rows = []
    for case in shared.cases:
        scale = scales[case]
        for topo in shared.topologies:
            own = feasible[(feasible["case"] == case) & (feasible["topology"] == topo)]
            f = objective_matrix(study, own)
            f = f[np.isfinite(f).all(axis=1)]
            row: dict[str, Any] = {
                "case": case,
                "topology": topo,
                "front_size": len(own),
                "hypervolume": hypervolume(f, *scale) if scale is not None else np.nan,
            }
            for m in study.objective_metrics:
                values = own[m.column(rc)]
                row[best_column(m.name, rc)] = values.max() if m.maximise else values.min()
            for o in study.optima:
                pick = optima[o.name][(case, topo)]
                target = METRICS[o.minimise].column(rc)
                row[f"{o.name}_found"] = bool(pick["found"])
                row[f"{o.name}_{target}"] = pick[target]
                for v in variables:
                    row[f"{o.name}_{v}"] = pick.get(v, np.nan)
            rows.append(row)
    return pd.DataFrame(rows)


def best_column(metric: str, range_cycle: str = "nedc") -> str:
    """The `comparison_table` quantity of a front's best value in `metric`:
    `min_energy_kwh_per_100km`, `max_range_nedc_km`."""
    m = METRICS[metric]
    return f"{'max' if m.maximise else 'min'}_{m.column(range_cycle)}"


def comparison_table(study: Study, fronts: pd.DataFrame, base: BaseRun) -> pd.DataFrame:
    """This run's fronts (`fronts`, of `study`) against the `base` run's, one row per shared
    case and topology. For each quantity q: `q_base`, `q_this` and, but for the optima's
    `<optimum>_found`, `q_delta` (this - base) and `q_delta_pct` (of |base|; NaN where the
    base is 0 or missing). The quantities: `front_size` (feasible front designs),
    `hypervolume` (of the front in the study's objectives, on `hypervolume_scales`), the
    front's best value in each objective (`best_column`) and, for each optimum of the study,
    whether one was found (`<optimum>_found`), its value of the minimised metric
    (`<optimum>_<metric column>`) and its design variables (`<optimum>_<variable>`)."""
    shared = comparable(study, base)
    scales = hypervolume_scales(study, fronts, base)
    variables = [c for c in VARIABLE_COLUMNS if c in fronts and c in base.fronts]
    this = _summary(study, fronts, shared, scales, variables)
    before = _summary(study, base.fronts, shared, scales, variables)
    columns: dict[str, Any] = {"case": this["case"], "topology": this["topology"]}
    for q in this.columns[2:]:
        columns[f"{q}_base"] = before[q]
        columns[f"{q}_this"] = this[q]
        if q.endswith("_found"):
            continue
        delta = this[q].astype(float) - before[q].astype(float)
        columns[f"{q}_delta"] = delta
        with np.errstate(divide="ignore", invalid="ignore"):
            pct = 100.0 * delta / before[q].astype(float).abs()
        columns[f"{q}_delta_pct"] = pct.where(np.isfinite(pct))
    return pd.DataFrame(columns)


def guideline_comparison(study: Study, fronts: pd.DataFrame, base: BaseRun) -> pd.DataFrame:
    """The best topology per case and objective set (`guideline_table`, on the shared cases
    and topologies only) in the `base` run and in this one: case, objectives, kind, measure,
    `best_base`, `best_this`, `changed` (the best topology is another), and each run's
    `best_value`, `runner_up`, `margin_pct` and `ranking` (suffix `_base`, `_this`). A set's
    hypervolume is normalised on each run's own designs, so its values rank topologies within
    a run but do not compare across runs."""
    shared = comparable(study, base)
    keys = ["case", "objectives", "kind", "measure"]
    parts = {"base": _only(base.fronts, shared), "this": _only(fronts, shared)}
    tables = {
        run: pd.concat(
            [guideline_table(part, study.objectives, c, study.range_cycle) for c in shared.cases],
            ignore_index=True,
        )
        for run, part in parts.items()
    }
    kept = ["best", "best_value", "runner_up", "margin_pct", "ranking"]
    out = tables["base"][keys + kept].merge(
        tables["this"][keys + kept], on=keys, suffixes=("_base", "_this"), validate="one_to_one"
    )
    out.insert(len(keys) + 2, "changed", out["best_base"] != out["best_this"])
    order = keys + ["best_base", "best_this", "changed"]
    order += [f"{c}_{run}" for c in kept[1:] for run in ("base", "this")]
    return out[order]


def draw_front_comparison(
    study: Study,
    fronts: pd.DataFrame,
    base: BaseRun,
    case: str,
    x: str,
    y: str,
    *,
    benchmark: float | None = None,
) -> Figure:
    """Metric `y` against metric `x` in `case`, one panel per shared topology: the base run's
    2-D front (`front_2d`) in grey beneath this run's in the topology's colour, on axes shared
    by every panel; `benchmark` draws a vertical line at that `x` value."""
    shared = comparable(study, base)
    rc = study.range_cycle
    runs = {"base": _only(base.fronts, shared), "this": _only(fronts, shared)}
    for run, part in runs.items():
        runs[run] = part[(part["case"] == case) & part["feasible"]]
    xcol, ycol = METRICS[x].column(rc), METRICS[y].column(rc)
    n = len(shared.topologies)
    ncols = n if n <= 3 else int(np.ceil(np.sqrt(n)))
    nrows = int(np.ceil(n / ncols))
    fig = Figure(figsize=(3.6 * ncols + 0.6, 3.2 * nrows + 1.0), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, sharex=True, sharey=True)
    for ax, topo in zip(axes.flat, shared.topologies, strict=False):
        marker, colour = topology_style(topo, shared.topologies)
        styles = {"base": (BASE_COLOUR, "base run", 1), "this": (colour, "this run", 2)}
        for run, (shade, label, order) in styles.items():
            points = runs[run][runs[run]["topology"] == topo]
            front = front_2d(points, [x, y], rc)
            if front.empty:
                continue
            ax.plot(
                front[xcol],
                front[ycol],
                marker=marker,
                color=shade,
                linestyle="-",
                linewidth=0.8,
                markersize=3.5,
                zorder=order,
                label=f"{label} ({len(front)})",
            )
        if benchmark is not None:
            ax.axvline(
                benchmark,
                color="k",
                linewidth=0.9,
                linestyle=":",
                zorder=0,
                label=f"benchmark {benchmark:g} {METRICS[x].unit}",
            )
        ax.set_title(topo, fontsize=9)
        ax.grid(True, linewidth=0.3, alpha=0.6)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, title="2-D front designs", title_fontsize=7)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel(axis_label(x), fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel(axis_label(y), fontsize=8)
    fig.suptitle(
        f"{case_title(runs['this'], case)}: {METRICS[y].label.lower()} against "
        f"{METRICS[x].label.lower()}\ngrey: base run ({plain(base.study.name)}, "
        f"{plain(base.folder)}); "
        "colour: this run",
        fontsize=9,
    )
    return fig


def draw_guideline_comparison(study: Study, fronts: pd.DataFrame, base: BaseRun) -> Figure:
    """The guideline chart of both runs side by side (base left, this run right), one row per
    shared case: each topology's score per objective set as a fraction of the best's
    (`guideline_scores`: 1 = the best topology, whose name is written above the set); a set
    whose best topology changed is starred in this run's panel."""
    shared = comparable(study, base)
    rc = study.range_cycle
    runs = {"base": _only(base.fronts, shared), "this": _only(fronts, shared)}
    changed = guideline_comparison(study, fronts, base).set_index(["case", "objectives"])
    sets = ["+".join(s) for s in objective_sets(study.objectives)]
    width = 0.8 / len(shared.topologies)
    fig = Figure(
        figsize=(2 * (1.0 + 0.75 * len(sets)) + 0.6, 3.4 * len(shared.cases) + 1.0),
        layout="constrained",
    )
    axes = fig.subplots(len(shared.cases), 2, squeeze=False, sharey=True)
    titles = {
        "base": f"base run ({plain(base.study.name)}, {plain(base.folder)})",
        "this": "this run",
    }
    for row, case in zip(axes, shared.cases, strict=True):
        for ax, (run, part) in zip(row, runs.items(), strict=True):
            scores = guideline_scores(part, study.objectives, case, rc)
            table = scores.pivot(index="objectives", columns="topology", values="relative")
            table = table.reindex(index=sets, columns=shared.topologies)
            for i, topo in enumerate(shared.topologies):
                _, colour = topology_style(topo, shared.topologies)
                ax.bar(
                    np.arange(len(sets)) + (i - (len(shared.topologies) - 1) / 2) * width,
                    table[topo].fillna(0.0).to_numpy(),
                    width,
                    color=colour,
                    label=topo,
                )
            for j, name in enumerate(sets):
                best = changed.loc[(case, name), f"best_{run}"]
                ax.text(j, 1.03, best, ha="center", va="bottom", fontsize=6.5)
            labels = [
                s + (" *" if run == "this" and changed.loc[(case, s), "changed"] else "")
                for s in sets
            ]
            ax.set_xticks(np.arange(len(sets)), labels, rotation=30, ha="right", fontsize=7)
            ax.set_ylim(0.0, 1.15)
            ax.set_title(f"{case}, {titles[run]}", fontsize=8)
            ax.grid(True, axis="y", linewidth=0.3, alpha=0.6)
        row[0].set_ylabel("score / best topology's", fontsize=8)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncols=len(shared.topologies),
        fontsize=7,
        title="topology",
        title_fontsize=7,
    )
    fig.suptitle(
        "Topology guidelines: each topology's score per objective set as a fraction of the "
        "best's (least value, or largest hypervolume); above each set its best topology; "
        "* best topology changed",
        fontsize=9,
    )
    return fig


@dataclass(frozen=True)
class Comparison:
    """What `write_comparison` wrote for the report: the `base` run, what both runs have
    (`shared`), `comparison_table` (`table`), `guideline_comparison` (`guidelines`), the
    settings that differ (`changes`, `setting_changes`), whether the hypervolume is on the
    study's own normalisation (`study_scale`, else on both runs' designs), the figures
    (caption, PNG path) and every file written."""

    base: BaseRun
    shared: Shared
    table: pd.DataFrame
    guidelines: pd.DataFrame
    changes: list[tuple[str, Any, Any]]
    study_scale: bool
    figures: list[tuple[str, Path]]
    files: list[Path]


def write_comparison(out: Path, study: Study, fronts: pd.DataFrame, base: BaseRun) -> Comparison:
    """Write `comparison.csv`, `comparison_guidelines.csv` and the figures (PNG and SVG):
    `compare_<front figure stem>` per shared case and objective pair, and
    `compare_guidelines`, to `out`."""
    shared = comparable(study, base)
    table = comparison_table(study, fronts, base)
    guides = guideline_comparison(study, fronts, base)
    files = [
        atomic.write_csv(out / COMPARISON_FILE, table, float_format="%.6g"),
        atomic.write_csv(out / GUIDELINES_FILE, guides, float_format="%.6g"),
    ]
    figures: list[tuple[str, Path]] = []
    marks = benchmarks(study.optima)
    for case in shared.cases:
        for x, y in pairs(study.objectives):
            fig = draw_front_comparison(study, fronts, base, case, x, y, benchmark=marks.get(x))
            written = save(fig, out / f"compare_{figure_stem(x, y, case)}")
            files += written
            caption = f"{METRICS[y].label} against {METRICS[x].label.lower()}, {case}"
            figures.append((f"{caption}: base run (grey) and this run", written[0]))
    written = save(draw_guideline_comparison(study, fronts, base), out / GUIDELINES_FIGURE)
    files += written
    figures.append(("Topology guidelines of the base run and of this run", written[0]))
    return Comparison(
        base,
        shared,
        table,
        guides,
        setting_changes(study, base.study),
        hv_scale(study)[0] is not None,
        figures,
        files,
    )
