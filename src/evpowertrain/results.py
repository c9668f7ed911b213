"""A study's results read back from the folder `run_study` wrote: the study itself, the Pareto
sets of every case and topology, the hypervolume per generation, the constrained optima, the
design guidelines and the reference sweeps, as tidy tables.

    results = evpt.read_results("results/paper")
    results.pareto                 # fronts.csv: one row per Pareto-optimal design
    results.optima["table6"]       # one constrained optimum per case and topology
"""

from __future__ import annotations

import io
from collections.abc import Set
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from evpowertrain import files
from evpowertrain.errors import EvptError, check_csv_fields, invalid, kind_of, read_json, read_text
from evpowertrain.model.topology import topology
from evpowertrain.optimisation.objectives import METRICS
from evpowertrain.optimisation.study import Study, study_from_dict

# The files of a results folder (their names are part of the output format: outputs.py).
from evpowertrain.outputs import (  # re-exported: results.PARETO_FILE and the like
    CONCLUSIONS_FILE,
    GUIDELINES_FILE,
    HISTORY_FILE,
    NO_FEASIBLE_FILE,
    PARETO_FILE,
    STUDY_FILE,
    SWEEP_CHECK_FILE,
    SWEEP_PARETO_FILE,
)

REQUIRED_FILES = (STUDY_FILE, PARETO_FILE, HISTORY_FILE)

# Columns of fronts.csv that hold text, empty where there is nothing to say.
_TEXT_COLUMNS = ("on_bound", "infeasible_reason")
_KEY_COLUMNS = {"case", "topology", "feasible", "on_bound"}
# Columns of a designs table that hold names; every other one (but the above) holds numbers.
#: The columns of hypervolume.csv that the report reads (the convergence figure and table).
_HISTORY_COLUMNS = frozenset({"case", "topology", "generation", "hypervolume"})
_WORD_COLUMNS = ("case", "topology", "front_drive", "rear_drive", "cycle")


@dataclass(frozen=True)
class SavedResults:
    """What a run of `study` left in `out`.

    `pareto`: fronts.csv, each case and topology's Pareto-optimal designs (design variables,
    energy kWh/100 km, 0-100 km/h s, cost USD, range km, mass kg, `on_bound`); `history`:
    hypervolume.csv, one row per case, topology and generation; `optima`: one table per
    optimum of the study (`<name>.csv`, by name); `guidelines`: guidelines.csv; `sweep_pareto`
    and `sweep_check`: the reference sweeps' Pareto sets and the optimiser's hypervolume
    against theirs (None when the study has no `[sweep]`); `conclusions`: the paper's claims
    checked (None for other studies); `no_feasible`: {"case topology": why} for the runs that
    found no feasible design."""

    out: Path
    study: Study
    pareto: pd.DataFrame
    history: pd.DataFrame
    optima: dict[str, pd.DataFrame]
    guidelines: pd.DataFrame
    sweep_pareto: pd.DataFrame | None = None
    sweep_check: pd.DataFrame | None = None
    conclusions: pd.DataFrame | None = None
    no_feasible: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class SavedRun:
    """What a study's run saved before its report: the `study`, its Pareto sets (`pareto`,
    fronts.csv), hypervolume per generation (`history`), the sweep check (`sweep_check`, None
    without a `[sweep]`) and the runs with no feasible design (`no_feasible`). The report is
    made from these alone."""

    out: Path
    study: Study
    pareto: pd.DataFrame
    history: pd.DataFrame
    sweep_check: pd.DataFrame | None = None
    no_feasible: dict[str, str] = field(default_factory=dict)


def read_run(out: str | Path, field: str = "results folder") -> SavedRun:
    """Read what `run_study` saved in `out` before writing its report; a folder without
    study.json, fronts.csv and hypervolume.csv is not a results folder (the error names it as
    `field`, and the files it lacks)."""
    out = Path(out)
    missing = [name for name in REQUIRED_FILES if not (out / name).is_file()]
    if missing:
        lacks = "it does not exist" if not out.is_dir() else f"{', '.join(missing)} missing"
        raise EvptError(  # the whole path, which `invalid` would shorten
            f"{field} = '{out}' is not allowed: "
            f"a folder written by evpt optimise ({', '.join(REQUIRED_FILES)}); {lacks}"
        )
    saved = _json(out, STUDY_FILE)
    if not isinstance(saved, dict):
        raise invalid(f"{out}/{STUDY_FILE}", kind_of(saved), "a JSON object (the study)")
    study = study_from_dict(saved, STUDY_FILE)
    notes_path = out / NO_FEASIBLE_FILE
    no_feasible = _json(out, NO_FEASIBLE_FILE) if notes_path.is_file() else {}
    if not isinstance(no_feasible, dict):
        raise invalid(f"{out}/{NO_FEASIBLE_FILE}", kind_of(no_feasible), "a JSON object")
    pareto = _designs(out / PARETO_FILE)
    history = _csv(out / HISTORY_FILE, dtype=dict.fromkeys(("case", "topology"), str))
    sweep_check = _optional_csv(out / SWEEP_CHECK_FILE)
    _require_columns(pareto, out / PARETO_FILE, _KEY_COLUMNS | set(_metric_columns(study)))
    _require_columns(history, out / HISTORY_FILE, _HISTORY_COLUMNS)
    _numeric(history, out / HISTORY_FILE, ("case", "topology"))
    notes = {str(k): str(v) for k, v in no_feasible.items()}
    check_run(out, study, pareto, history, notes)
    return SavedRun(out, study, pareto, history, sweep_check, notes)


def check_run(
    out: Path,
    study: Study,
    pareto: pd.DataFrame,
    history: pd.DataFrame,
    no_feasible: dict[str, str],
) -> None:
    """Refuse saved fronts that are not its own study's (a folder edited, or another run's
    files put beside its study.json), one line naming the file, line and value: every row of
    fronts.csv and hypervolume.csv of a case and topology of study.json (fronts.csv's at the
    case's payload); every front design's metrics finite and its energy not negative, its
    design variables within its topology's design space (the columns of variables it does
    not have may be empty); the hypervolume per generation finite; and every case and
    topology with designs in fronts.csv, or said in no_feasible.json to have found none, and
    with a generation in hypervolume.csv."""
    check_designs(out / PARETO_FILE, pareto, study, study.topologies)
    path = out / HISTORY_FILE
    _check_names(path, history, study, study.topologies)
    for column in ("generation", "hypervolume"):
        values = history[column].to_numpy(dtype=float)
        _refuse_rows(path, history, column, ~np.isfinite(values), "a finite number")
    runs = [f"{case.name} {topo}" for case in study.cases for topo in study.topologies]
    for key in no_feasible:
        if key not in runs:
            raise invalid(f"{out / NO_FEASIBLE_FILE} key", key, f"a run of study.json: {runs}")
    fronts = set(zip(pareto["case"], pareto["topology"], strict=True))
    generations = set(zip(history["case"], history["topology"], strict=True))
    for case in study.cases:
        for topo in study.topologies:
            run = f"case {case.name}, topology {topo}"
            if (case.name, topo) not in fronts and f"{case.name} {topo}" not in no_feasible:
                raise EvptError(
                    f"results folder {out}: {PARETO_FILE} has no design of {run}, and "
                    f"{NO_FEASIBLE_FILE} does not say that run found none"
                )
            if (case.name, topo) not in generations:
                raise EvptError(f"results folder {out}: {HISTORY_FILE} has no generation of {run}")


def check_designs(path: Path, table: pd.DataFrame, study: Study, topologies: list[str]) -> None:
    """Refuse rows of a table of front designs (fronts.csv, sweep_front.csv) that are not
    the Pareto-optimal designs of `study` over `topologies`: a case or topology it does not
    have, a payload that is not the case's, a metric that is not finite, a negative energy,
    a design variable of the row's topology missing or outside its design space."""
    _require_columns(table, path, {"case", "topology", *_metric_columns(study)})
    _check_names(path, table, study, topologies)
    if "payload_kg" in table:
        payload = table["case"].map({c.name: c.payload_kg for c in study.cases})
        given = table["payload_kg"].to_numpy(dtype=float)
        wrong = ~np.isclose(given, payload.to_numpy(dtype=float), rtol=1e-9, atol=1e-9)
        _refuse_rows(path, table, "payload_kg", wrong, "the payload of the row's case")
    for column in _metric_columns(study):
        values = table[column].to_numpy(dtype=float)
        _refuse_rows(path, table, column, ~np.isfinite(values), "a finite number")
    energy = METRICS["energy"].column(study.range_cycle)
    negative = table[energy].to_numpy(dtype=float) < 0
    _refuse_rows(path, table, energy, negative, "an energy >= 0 (a front design's)")
    for topo in topologies:
        space = study.space(topo)
        mine = (table["topology"] == topo).to_numpy()
        for variable in space.variables:
            if variable.name not in table:
                raise invalid(f"{path} columns", sorted(table.columns), f"also {variable.name}")
            values = table[variable.name].to_numpy(dtype=float)
            slack = 1e-9 * max(abs(variable.lower), abs(variable.upper))  # %.10g rounding
            inside = (values >= variable.lower - slack) & (values <= variable.upper + slack)
            _refuse_rows(
                path,
                table,
                variable.name,
                mine & ~inside,
                f"{variable.lower:g} to {variable.upper:g} {variable.unit}, the design space "
                f"of {topo} (study.json)",
            )


def _metric_columns(study: Study) -> list[str]:
    """The columns of fronts.csv that hold a metric of each design (energy, 0-100, cost,
    range on the study's range cycle, mass)."""
    return [m.column(study.range_cycle) for m in METRICS.values()]


def _check_names(path: Path, table: pd.DataFrame, study: Study, topologies: list[str]) -> None:
    """Every row's case one of `study`'s and its topology one of `topologies`."""
    cases = [c.name for c in study.cases]
    for column, names in (("case", cases), ("topology", topologies)):
        foreign = ~table[column].isin(names).to_numpy()
        _refuse_rows(path, table, column, foreign, f"one of study.json's: {', '.join(names)}")


def _refuse_rows(path: Path, table: pd.DataFrame, column: str, bad, allowed: str) -> None:
    """A one-line error at the first row where `bad` is True, naming its line."""
    bad = np.asarray(bad, dtype=bool)
    if bad.any():
        row = int(bad.argmax())
        raise invalid(f"{path} {column} at line {row + 2}", table[column].iloc[row], allowed)


def read_results(out: str | Path) -> SavedResults:
    """Read the results folder `out` written by `run_study` (or `evpt optimise`, `evpt study`).

    A folder without study.json, fronts.csv and hypervolume.csv is not a results folder; one
    whose report tables are missing needs them written again (`evpt report OUT`)."""
    run = read_run(out)
    out, study = run.out, run.study
    report = [f"{o.name}.csv" for o in study.optima] + [GUIDELINES_FILE]
    if study.sweep.topologies:
        report += [SWEEP_PARETO_FILE, SWEEP_CHECK_FILE]
    missing = [name for name in report if not (out / name).is_file()]
    if missing:
        raise EvptError(
            f"results folder {out}: {', '.join(missing)} missing; "
            f"write the report again with `evpt report {out}`"
        )
    optima = {o.name: _csv(out / f"{o.name}.csv") for o in study.optima}
    guidelines = _csv(out / GUIDELINES_FILE)
    sweep_pareto = None
    if study.sweep.topologies:
        sweep_pareto = _designs(out / SWEEP_PARETO_FILE)
        sweep = [topology(t).name for t in study.sweep.topologies]
        check_designs(out / SWEEP_PARETO_FILE, sweep_pareto, study, sweep)
    conclusions = _optional_csv(out / CONCLUSIONS_FILE)
    return SavedResults(
        out,
        study,
        run.pareto,
        run.history,
        optima,
        guidelines,
        sweep_pareto,
        run.sweep_check,
        conclusions,
        run.no_feasible,
    )


def _unreadable(out: Path, exc: Exception) -> EvptError:
    reason = " ".join(str(exc).split())
    return EvptError(f"results folder {out}: cannot read its results ({reason})")


def _json(out: Path, name: str) -> object:
    try:
        return read_json(out / name, "file")
    except EvptError as exc:
        raise _unreadable(out, exc) from None


def _csv(path: Path, **read_csv) -> pd.DataFrame:
    """A table of a results folder, its text cells as they were before `files.write_csv`
    neutralised them; a malformed (hand-edited) file is a one-line error: one that is not a
    regular file or is larger than `errors.MAX_INPUT_BYTES`, and one with a row of more
    fields than its header (pandas would take a row's extra leading field as an index and
    shift its columns), and one cut off (pandas writes a line break at the end), too."""
    try:
        text = read_text(path, "results table")
    except EvptError as exc:
        raise _unreadable(path.parent, exc) from None
    if text and not text.endswith("\n"):
        raise EvptError(
            f"results folder {path.parent}: {path.name} is cut off (no line break at its end)"
        )
    try:
        check_csv_fields(text, f"{path}")
        return files.read_csv(io.StringIO(text), **read_csv)  # the text read once, above
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise _unreadable(path.parent, exc) from None
    except (ValueError, OverflowError) as exc:  # a word where a type was asked for
        raise _unreadable(path.parent, exc) from None


#: How fronts.csv spells a boolean: pandas writes True/False; nothing else is one.
_BOOLEANS = {"true": True, "True": True, "1": True, "false": False, "False": False, "0": False}


def read_designs(path: str | Path) -> pd.DataFrame:
    """A table of designs (fronts.csv, sweep_front.csv) read strictly: text columns "" where
    empty, `feasible` booleans, every other column numeric; a one-line error otherwise."""
    return _designs(Path(path))


def _designs(path: Path) -> pd.DataFrame:
    """A table of designs (fronts.csv, sweep_front.csv), its text columns "" where empty, its
    `feasible` column read strictly as booleans and every other column numeric."""
    text = {c: str for c in (*_TEXT_COLUMNS, *_WORD_COLUMNS, "feasible")}
    table = _csv(path, dtype=text)
    for column in _TEXT_COLUMNS:
        if column in table:
            table[column] = table[column].astype(object).fillna("")  # all-empty: float NaN
    if "feasible" in table:
        flags = table["feasible"].astype(object).fillna("").astype(str).str.strip()
        bad = ~flags.isin(list(_BOOLEANS))
        if bad.any():
            row = int(bad.to_numpy().argmax())
            raise invalid(
                f"{path} feasible at line {row + 2}", flags.iloc[row], "true or false (or 1, 0)"
            )
        table["feasible"] = flags.map(_BOOLEANS).astype(bool)
    _numeric(table, path, (*_WORD_COLUMNS, "feasible", *_TEXT_COLUMNS))
    return table


def _require_columns(table: pd.DataFrame, path: Path, columns: Set[str]) -> None:
    """Refuse a table that lacks any of `columns` (a hand edit), naming those it lacks."""
    missing = columns - set(table.columns)
    if missing:
        raise invalid(f"{path} columns", sorted(table.columns), f"also {sorted(missing)}")


def _numeric(table: pd.DataFrame, path: Path, text: tuple[str, ...]) -> None:
    """Refuse a word in a column of numbers (a hand edit): name the column, line and word."""
    for column in table.columns:
        if column in text or pd.api.types.is_numeric_dtype(table[column]):
            continue
        values = pd.to_numeric(table[column], errors="coerce")
        bad = values.isna() & table[column].notna()
        if bad.any():
            row = int(bad.to_numpy().argmax())
            raise invalid(f"{path} {column} at line {row + 2}", table[column].iloc[row], "a number")


def _optional_csv(path: Path) -> pd.DataFrame | None:
    return _csv(path) if path.is_file() else None
