"""The text of report.md, section by section: the study's definition, its fronts, the
constrained optima, the topology guidelines, the figures, the sweep check, the claims
checked, with a study's reference values (`ReportExtension`) where it has them, and the
comparison with a base run."""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from evpowertrain.optimisation.objectives import METRICS
from evpowertrain.optimisation.study import Optimum, Study
from evpowertrain.reporting.comparison import (
    COMPARISON_FILE,
    GUIDELINES_FILE,
    Comparison,
    best_column,
)
from evpowertrain.reporting.extension import ReportExtension
from evpowertrain.reporting.optima import CASE_STUDY, OPTIMUM

#: Characters with a meaning wherever they are in Markdown inline text, escaped with a
#: backslash (`_` too where it is not inside a word, `$` where there are two: maths).
_ALWAYS = set("\\`*[]~#")
#: What opens a block at the start of a line: a list item, a heading underline, a numbered
#: item ("1." or "1)"); a `>` there (a blockquote) is an entity.
_BLOCK_START = re.compile(r"^(?:[-+=]|\d+(?=[.)]))")


def md(value: object, *, code: bool = False) -> str:
    """`value` (a user's string: a study's name or description, a case, a file name, a make,
    a message quoting one) as Markdown that shows it as it is, wherever it goes in a line or a
    table cell, and does nothing else. No raw HTML: a `<` that could open a tag, a comment
    or an autolink is `&lt;` (one before white space, or `<=` before it, is left), an `&`
    that could open an entity is `&amp;`. No way out of a table cell (`|` is `&#124;`) or a
    code span (backticks escaped). No new block: every run of white space, line breaks too,
    is one space, and a list, heading or quote marker at the start is escaped. No emphasis,
    link, strikethrough or maths (`* _ [ ] ~ $` escaped: `_` where it is not inside a word,
    `$` where there are two). Entities work in every Markdown; the backslash escapes are
    CommonMark's. A plain name (the paper's) is left as it is.

    With `code`, as a code span (`` `paper` ``) where one holds it safely (no backtick and no
    `|`, which a GFM table would split on), else as the plain text above."""
    text = " ".join(str(value).split())
    if code and text and "`" not in text and "|" not in text:
        return f"`{text}`"
    maths = text.count("$") > 1
    escaped = "".join(_escaped(text, i, maths) for i in range(len(text)))
    start = _BLOCK_START.match(escaped)
    if start:
        end = start.end()
        escaped = escaped[:end] + "\\" + escaped[end:] if escaped[0].isdigit() else "\\" + escaped
    return escaped


def _escaped(text: str, i: int, maths: bool) -> str:
    """The character at `i` of `text` as `md` writes it."""
    char, after = text[i], text[i + 1 : i + 3]
    if char == "|":
        return "&#124;"
    if char == "<":
        plain = after[:1] in ("", " ") or (after[:1] == "=" and after[1:] in ("", " "))
        return char if plain else "&lt;"
    if char == "&":
        return (
            "&amp;" if after[:1] == "#" or (after[:1].isascii() and after[:1].isalnum()) else char
        )
    if char == ">" and i == 0:
        return "&gt;"
    if char in _ALWAYS or (char == "$" and maths) or (char == "_" and not _inside_word(text, i)):
        return "\\" + char
    return char


def _text(value: object) -> object:
    """A cell of a column of user strings: `md` of a string, anything else (NaN) as it is."""
    return md(value) if isinstance(value, str) else value


def _inside_word(text: str, i: int) -> bool:
    """Is the character at `i` between two letters or digits (where `_` never emphasises)?"""
    return 0 < i < len(text) - 1 and text[i - 1].isalnum() and text[i + 1].isalnum()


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


def markdown_table(frame: pd.DataFrame, text: Sequence[str] = ()) -> list[str]:
    """`frame` (already formatted as text) as a Markdown table (pandas' `to_markdown` needs
    the optional `tabulate`); the cells of the columns `text` hold user strings, each written
    by `md`."""
    frame = frame.astype(str)
    for column in text:
        frame[column] = frame[column].map(md)
    cells = frame.map(lambda s: s.replace("|", "\\|").replace("\n", " "))
    lines = ["| " + " | ".join(map(str, frame.columns)) + " |"]
    lines.append("| " + " | ".join("---" for _ in frame.columns) + " |")
    lines += ["| " + " | ".join(row) + " |" for row in cells.itertuples(index=False)]
    return lines


def _with_reference(row: pd.Series, column: str, digits: int, ext: ReportExtension) -> str:
    """Our value of `column`, with the reference's in brackets where it has one."""
    ours = _fmt(row.get(column), digits)
    reference = row.get(ext.shown.get(column, ""))
    if reference is None or not np.isfinite(reference):
        return ours
    return f"{ours} ({_fmt(reference, digits)})"


def study_lines(study: Study) -> list[str]:
    """The study's title, description and definition: objectives, constraints, cycles, cases,
    topologies, algorithm and design bounds."""
    sense = {True: "maximised", False: "minimised"}
    lines = [f"# Study {md(study.name, code=True)}", ""]
    if md(study.description):
        lines += [md(study.description), ""]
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
        f"- **Cycles:** energy over {md(study.energy_cycle, code=True)}, range over "
        f"{md(study.range_cycle, code=True)}"
        + (
            f", must also follow {', '.join(md(c) for c in study.follow_cycles)}"
            if study.follow_cycles
            else ""
        )
    )
    lines.append(
        "- **Cases:** "
        + "; ".join(f"{md(c.name, code=True)} (payload {c.payload_kg:g} kg)" for c in study.cases)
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
    return lines + markdown_table(pd.DataFrame(bounds), text=("topology",)) + [""]


def fronts_lines(study: Study, fronts: pd.DataFrame, history: pd.DataFrame) -> list[str]:
    """Each run's front: its size, feasible designs, designs on a bound and convergence."""
    rows = []
    last = history.groupby(["case", "topology"]).last().to_dict("index") if len(history) else {}
    for case in study.cases:
        for topo in study.topologies:
            designs = fronts[(fronts["case"] == case.name) & (fronts["topology"] == topo)]
            run = last.get((case.name, topo), {})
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
        *markdown_table(pd.DataFrame(rows), text=("case", "topology")),
        "",
    ]


def optima_lines(
    study: Study,
    tables: dict[str, pd.DataFrame],
    case_study: pd.DataFrame,
    label: str,
    ext: ReportExtension,
) -> list[str]:
    """The constrained optima: one table per optimum (`tables`, by name), after a note for each
    case where the case study (`case_study`, called `label`) cannot complete its runs."""
    lines = ["## Constrained optima", ""]
    infeasible_cs = case_study[~case_study["feasible"].astype(bool)]
    lines += [
        f"- The {md(label)} cannot complete its runs in {md(r.case, code=True)} "
        f"({md(r.infeasible_reason)}): it is "
        "shown without values and has no star in that case's figures."
        for r in infeasible_cs.itertuples(index=False)
    ]
    lines += [""] if len(infeasible_cs) else []
    for optimum in study.optima:
        lines += _optimum_lines(study, optimum, tables[optimum.name], ext)
    return lines


def _optimum_lines(
    study: Study, optimum: Optimum, table: pd.DataFrame, ext: ReportExtension
) -> list[str]:
    target = METRICS[optimum.minimise]
    goal = "maximum" if target.maximise else "minimum"
    rule = " and ".join(c.describe(study.range_cycle) for c in optimum.constraints) or "nothing"
    lines = [
        f"### {md(f'{optimum.name}.csv', code=True)}: {goal} {target.label.lower()} "
        f"subject to {rule}" + ext.cite(ext.tables.get(optimum.name)),
        "",
    ]
    if ext.table_note and any(c in table.columns for c in ext.shown.values()):
        lines += [ext.table_note, ""]
    col = target.column(study.range_cycle)
    rows = []
    for _, r in table.iterrows():
        value = (
            {
                "front kW": _with_reference(r, "front_kw", 1, ext),
                "rear kW": _with_reference(r, "rear_kw", 1, ext),
                "front ratio": _with_reference(r, "front_ratio", 2, ext),
                "rear ratio": _with_reference(r, "rear_ratio", 2, ext),
                "battery kWh": _with_reference(r, "battery_kwh", 2, ext),
                "total kW": _fmt(r["total_kw"], 1),
                "energy kWh/100 km": _with_reference(r, "energy_kwh_per_100km", 2, ext),
                "0-100 km/h s": _with_reference(r, "accel_0_100_s", 2, ext),
                "cost US$": _with_reference(r, "cost_usd", 0, ext),
                f"{target.name} vs case study %": _with_reference(r, "vs_case_study_pct", 1, ext),
            }
            if r["found"]
            else {
                "front kW": (
                    "cannot complete its runs: " if r["design"] == CASE_STUDY else "not found: "
                )
                + md(r["reason"])
            }
        )
        rows.append(
            {
                "case": md(r["case"]),
                "design": md(r["topology"]) if r["design"] == OPTIMUM else CASE_STUDY,
                **value,
                "on a bound": f"**{md(r['on_bound'])}**" if r["on_bound"] else "",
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
        lines += [
            f"- {md(r.case)} {md(r.topology)}: {md(r.on_bound)}"
            for r in flagged.itertuples(index=False)
        ]
    if f"{col}_diff_pct" in table:
        diff = table.dropna(subset=[f"{col}_diff_pct"])
        named = diff["topology"].where(diff["design"] != CASE_STUDY, CASE_STUDY)
        lines += [
            "",
            f"{target.label} against the {ext.source}'s: "
            + "; ".join(
                f"{md(name)} {pct:+.1f} %"
                for name, pct in zip(named, diff[f"{col}_diff_pct"], strict=True)
            )
            + ".",
        ]
    return lines + [""]


def guideline_lines(guidelines: pd.DataFrame, ext: ReportExtension) -> list[str]:
    """The best topology per objective set (`guidelines`), with the reference's beside it."""
    view = pd.DataFrame(
        {
            "case": guidelines["case"].map(_text),
            "objectives": guidelines["objectives"].map(_text),
            "measure": guidelines["measure"].map(_text),
            "best": guidelines["best"].map(_text)
            + " ("
            + guidelines["best_value"].map(_fmt4)
            + ")",
            "runner-up": guidelines["runner_up"].map(_text)
            + " ("
            + guidelines["runner_up_value"].map(_fmt4)
            + ")",
            "margin %": guidelines["margin_pct"].map(lambda v: _fmt(v, 1)),
            "ranking": guidelines["ranking"].map(_text),
            "best's front (on a bound)": [
                f"{n}" + (f" (**{md(b)}**)" if b else "")
                for n, b in zip(
                    guidelines["best_front_size"],
                    guidelines["best_on_bound"].fillna(""),
                    strict=True,
                )
            ],
        }
    )
    if ext.best_column in guidelines:
        theirs = guidelines[ext.best_column].fillna("")
        view[f"{ext.source}'s best"] = theirs.map(_text)
        view["agrees"] = [
            _fmt(bool(a)) if t else "" for a, t in zip(guidelines["agrees"], theirs, strict=True)
        ]
    single = guidelines[(guidelines["kind"] != "single") & (guidelines["best_front_size"] == 1)]
    notes = [
        f"- {md(r.case)} {md(r.objectives)}: the best ({md(r.best)}) has a front of one "
        "design, so these "
        "objectives do not conflict for it (its best design in one is also its best in the other)."
        for r in single.itertuples(index=False)
    ]
    return [
        "## Topology guidelines" + ext.cite(ext.figure("guidelines")),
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


def figure_lines(figures: list[tuple[str, Path]]) -> list[str]:
    """Each figure (caption, PNG path) with a link to its SVG."""
    lines = [
        "## Figures",
        "",
        "Markers and lines: each topology's non-dominated front in the two objectives shown; "
        "faint dots: all its front designs (non-dominated in all the objectives); vertical "
        "line: the benchmark that an optimum is constrained to; star: the case study.",
        "",
    ]
    for caption, path in figures:
        lines += figure_block(caption, path)
    return lines


def figure_block(caption: str, path: Path) -> list[str]:
    """A figure's PNG with its caption (text, which may name a case: `md`) and a link to its
    SVG twin."""
    return [
        f"![{md(caption)}]({path.name})",
        "",
        f"*{md(caption)}* ([SVG]({path.with_suffix('.svg').name}))",
        "",
    ]


def no_feasible_lines(no_feasible: dict[str, str]) -> list[str]:
    """The runs that found no feasible design ({"case topology": why})."""
    lines = ["## Runs with no feasible design", ""]
    items = [f"- **{md(key)}**: {md(message)}" for key, message in no_feasible.items()]
    return lines + items + [""]


def sweep_lines(sweep: pd.DataFrame) -> list[str]:
    """The optimised fronts' hypervolume against the dense sweep's."""
    lead = [c for c in ("case", "topology", "level", "method") if c in sweep]
    extra = [
        c for c in ("points_per_variable", "evaluated", "within_1pct", "grid_error") if c in sweep
    ]
    extra += [c for c in ("within_0_5pct_of_finest",) if c in sweep]
    view = sweep[[*lead, "hv_front", "hv_reference", "difference", *extra]].copy()
    for column in ("hv_front", "hv_reference", "difference", "grid_error"):
        if column in view:
            view[column] = view[column].map(lambda v: _fmt(float(v), 4))
    for column in ("within_1pct", "within_0_5pct_of_finest"):
        if column in view:
            view[column] = view[column].map(lambda v: _fmt(bool(v)))
    return [
        "## Optimiser check against the sweep",
        "",
        "Hypervolume of the optimised front and of the dense full-factorial reference "
        "(`evpt sweep`) on the same normalisation.",
        "",
        *markdown_table(view, text=("case", "topology")),
        "",
    ]


def conclusion_lines(checks: pd.DataFrame, title: str) -> list[str]:
    """The claims checked (`ReportExtension.checks`), under the heading `title`."""
    columns = ["id", "section", "claim", "quantity", "ours", "holds", "note", "why_not"]
    view = checks[[c for c in columns if c in checks]].copy()
    view["holds"] = view["holds"].map(lambda h: "holds" if h else "**does not hold**")
    return [
        f"## {title}",
        "",
        f"{int(checks['holds'].sum())} of {len(checks)} claims hold (`conclusions.csv`).",
        "",
        *markdown_table(view),
        "",
    ]


def before_after_lines(checks: pd.DataFrame, label: str, note: str) -> list[str]:
    """Each claim's verdict in an earlier run (`label`) and in this one, with both runs'
    values and whether the verdict moved (`reporting.extension.with_baseline`)."""

    def verdict(holds) -> str:
        if holds is pd.NA or holds is None:
            return "-"
        return "holds" if holds else "does not hold"

    view = pd.DataFrame(
        {
            "id": checks["id"],
            "claim": checks["claim"],
            f"{label}: ours": checks["ours_before"],
            f"{label}": checks["holds_before"].map(verdict),
            "now: ours": checks["ours"],
            "now": checks["holds"].map(verdict),
            "moved": checks["moved"].map(lambda m: m if m == "unchanged" else f"**{m}**"),
        }
    )
    before = checks["holds_before"].fillna(False).astype(bool)
    moved = int((checks["moved"] != "unchanged").sum())
    return [
        f"### Before and after: {label}",
        "",
        *([note, ""] if note else []),
        f"{label}: {int(before.sum())} of {len(checks)} claims held; now "
        f"{int(checks['holds'].sum())} hold; {moved} verdicts moved.",
        "",
        *markdown_table(view),
        "",
    ]


#: Decimals of each metric in the comparison's text.
_DIGITS = {"energy": 2, "accel": 2, "cost": 0, "range": 1, "mass": 0}
#: Decimals and label of each design variable in the comparison's optima tables.
_VARIABLES = {
    "front_kw": ("front kW", 1),
    "front_ratio": ("front ratio", 2),
    "rear_kw": ("rear kW", 1),
    "rear_ratio": ("rear ratio", 2),
    "battery_kwh": ("battery kWh", 2),
    "cells": ("cells", 0),
}


def best_words(name: str) -> str:
    """'least energy', 'quickest 0-100 km/h', 'most range': a front's best value of metric
    `name`, in words."""
    m = METRICS[name]
    if name == "accel":
        return "quickest 0-100 km/h"
    return f"{'most' if m.maximise else 'least'} {m.name}"


def _moved(row: pd.Series, quantity: str, digits: int, pct: bool = True) -> str:
    """'16.17 -> 16.40 (+1.4 %)': `quantity` of the base run and of this one, and the change."""
    base, this = row[f"{quantity}_base"], row[f"{quantity}_this"]
    if pd.isna(base) and pd.isna(this):
        return "-"
    text = f"{_fmt(float(base), digits)} -> {_fmt(float(this), digits)}"
    change = row.get(f"{quantity}_delta_pct")
    if pct and change is not None and np.isfinite(change):
        text += f" ({change:+.1f} %)"
    return text


def moved_sentence(row: pd.Series, study: Study) -> str:
    """How one topology's front moved in one case (a `comparison_table` row): 'SM-SA unladen:
    hypervolume -12.3 %, quickest 0-100 km/h 3.13 -> 5.60 s, least energy 16.17 -> 16.40
    kWh/100 km', the objectives by the size of their change, largest first."""
    head = f"{md(row['topology'])} {md(row['case'])}: "
    sizes = int(row["front_size_base"]), int(row["front_size_this"])
    if sizes == (0, 0):
        return head + "no feasible design in either run."
    if sizes[0] == 0:
        return head + f"no feasible design in the base run; {sizes[1]} in this run's front."
    if sizes[1] == 0:
        return head + f"no feasible design in this run; {sizes[0]} in the base run's front."
    hv = row["hypervolume_delta_pct"]
    parts = [
        f"hypervolume {hv:+.1f} %"
        if np.isfinite(hv)
        else f"hypervolume {_fmt4(row['hypervolume_base'])} -> {_fmt4(row['hypervolume_this'])}"
    ]
    moves: list[tuple[float, int, str]] = []
    for m in study.objective_metrics:
        q = best_column(m.name, study.range_cycle)
        change = row[f"{q}_delta_pct"]
        digits = _DIGITS.get(m.name, 2)
        text = (
            f"{best_words(m.name)} {_fmt(float(row[f'{q}_base']), digits)} -> "
            f"{_fmt(float(row[f'{q}_this']), digits)} {m.unit}"
        )
        moves.append((-abs(change) if np.isfinite(change) else 0.0, len(moves), text))
    parts += [text for *_, text in sorted(moves)]
    return head + ", ".join(parts) + "."


def comparison_lines(study: Study, comparison: Comparison) -> list[str]:
    """The section comparing this run with a base run (`reporting.comparison.Comparison`):
    what was compared and what differs between the two studies, each front's size,
    hypervolume and best values, the constrained optima, the guidelines side by side with the
    changed ones listed, a sentence per front saying how it moved, and the figures."""
    base, shared, table = comparison.base, comparison.shared, comparison.table
    rc = study.range_cycle
    lines = [
        f"## Compared with {md(base.study.name)} ({md(base.folder, code=True)})",
        "",
        f"This run beside the base run saved in {md(base.folder, code=True)} (study "
        f"{md(base.study.name, code=True)}), in the cases ({', '.join(map(md, shared.cases))}) "
        f"and topologies ({', '.join(map(md, shared.topologies))}) "
        "both have: each value is the base run's -> this run's, with the change in % of the "
        f"base (`{COMPARISON_FILE}` also has this - base). The hypervolume is of each front in "
        f"the objectives ({', '.join(study.objectives)}), "
        + (
            "on this study's normalisation (its ideal and nadir, above)."
            if comparison.study_scale
            else "normalised on both runs' front designs of the case (the study sets no "
            "`[hypervolume]` ideal and nadir)."
        ),
        "",
    ]
    left_out = [
        f"{kind} {md(name)} ({where})"
        for kind, here, there in (
            ("case", [c.name for c in study.cases], [c.name for c in base.study.cases]),
            ("topology", study.topologies, base.study.topologies),
        )
        for name, where in [(n, "this run only") for n in here if n not in there]
        + [(n, "base run only") for n in there if n not in here]
    ]
    if left_out:
        lines += ["Not compared: " + "; ".join(left_out) + ".", ""]
    if comparison.changes:
        lines += ["Settings of this study that differ from the base study's:", ""]
        lines += [
            f"- {md(key, code=True)}: {_setting(before)} -> {_setting(now)}"
            for key, before, now in comparison.changes
        ]
    else:
        lines.append(
            "The two studies' settings are the same (but for name, description and output "
            "folder): what moved comes from the code, or from the packaged data it reads."
        )
    lines += ["", "### Fronts", ""]
    rows = []
    for _, r in table.iterrows():
        row = {
            "case": md(r["case"]),
            "topology": md(r["topology"]),
            "front designs": _moved(r, "front_size", 0),
            "hypervolume": _moved(r, "hypervolume", 4),
        }
        for m in study.objective_metrics:
            label = f"{best_words(m.name)} {m.unit}"
            row[label] = _moved(r, best_column(m.name, rc), _DIGITS.get(m.name, 2))
        rows.append(row)
    lines += markdown_table(pd.DataFrame(rows)) + [""]
    lines += ["How each front moved:", ""]
    lines += [f"- {moved_sentence(r, study)}" for _, r in table.iterrows()]
    lines += [""]
    if study.optima:
        lines += ["### Constrained optima", ""]
    for optimum in study.optima:
        target = METRICS[optimum.minimise]
        rule = " and ".join(c.describe(rc) for c in optimum.constraints) or "nothing"
        goal = "maximum" if target.maximise else "minimum"
        lines += [
            f"{md(optimum.name, code=True)}: {goal} {target.label.lower()} subject to {rule}.",
            "",
        ]
        variables = [v for v in _VARIABLES if f"{optimum.name}_{v}_base" in table]
        rows = []
        for _, r in table.iterrows():
            found = bool(r[f"{optimum.name}_found_base"]), bool(r[f"{optimum.name}_found_this"])
            row = {"case": md(r["case"]), "topology": md(r["topology"])}
            if not any(found):
                row[f"{target.name} {target.unit}"] = "not found in either run"
            else:
                column = f"{optimum.name}_{target.column(rc)}"
                row[f"{target.name} {target.unit}"] = _moved(r, column, _DIGITS.get(target.name, 2))
                for v in variables:
                    label, digits = _VARIABLES[v]
                    row[label] = _moved(r, f"{optimum.name}_{v}", digits, pct=False)
                if not all(found):
                    row["note"] = "not found in " + ("the base run" if not found[0] else "this run")
            rows.append(row)
        lines += markdown_table(pd.DataFrame(rows).fillna("")) + [""]
    guides = comparison.guidelines
    changed = guides[guides["changed"].astype(bool)]
    view = pd.DataFrame(
        {
            "case": guides["case"].map(_text),
            "objectives": guides["objectives"].map(_text),
            "best in the base run": guides["best_base"].map(_text),
            "best in this run": guides["best_this"].map(_text),
            "changed": guides["changed"].map(lambda c: "**yes**" if c else "no"),
            "ranking in the base run": guides["ranking_base"].map(_text),
            "ranking in this run": guides["ranking_this"].map(_text),
        }
    )
    lines += [
        "### Topology guidelines",
        "",
        f"The best topology per objective set in each run, on the shared topologies "
        f"(`{GUIDELINES_FILE}`): {len(changed)} of {len(guides)} changed.",
        "",
        *markdown_table(view),
        "",
    ]
    if len(changed):
        lines += ["Changed:", ""]
        lines += [
            f"- {md(case)} {md(objectives)}: {md(before or 'none')} -> {md(now or 'none')}"
            for case, objectives, before, now in zip(
                changed["case"],
                changed["objectives"],
                changed["best_base"],
                changed["best_this"],
                strict=True,
            )
        ]
        lines += [""]
    lines += ["### Figures of the comparison", ""]
    for caption, path in comparison.figures:
        lines += figure_block(caption, path)
    return lines


def _setting(value) -> str:
    text = json.dumps(value, sort_keys=True)
    return md(text if len(text) <= 120 else f"{text[:117]}...", code=True)
