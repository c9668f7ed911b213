"""A study's results read back from the folder `run_study` wrote: the study itself, the Pareto
sets of every case and topology, the hypervolume per generation, the constrained optima, the
design guidelines and the reference sweeps, as tidy tables.

    results = evpt.read_results("results/paper")
    results.pareto                 # fronts.csv: one row per Pareto-optimal design
    results.optima["table6"]       # one constrained optimum per case and topology
"""

from __future__ import annotations

from collections.abc import Set
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from evpowertrain import files
from evpowertrain.errors import EvptError, invalid, kind_of, read_json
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
    history = _csv(out / HISTORY_FILE)
    sweep_check = _optional_csv(out / SWEEP_CHECK_FILE)
    _require_columns(pareto, out / PARETO_FILE, _KEY_COLUMNS)
    _require_columns(history, out / HISTORY_FILE, _HISTORY_COLUMNS)
    _numeric(history, out / HISTORY_FILE, ("case", "topology"))
    notes = {str(k): str(v) for k, v in no_feasible.items()}
    return SavedRun(out, study, pareto, history, sweep_check, notes)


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
    sweep_pareto = _designs(out / SWEEP_PARETO_FILE) if study.sweep.topologies else None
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
    neutralised them; a malformed (hand-edited) file is a one-line error."""
    try:
        return files.read_csv(path, **read_csv)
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
    text = {c: str for c in (*_TEXT_COLUMNS, "feasible")}
    table = _csv(path, dtype=text)
    for column in _TEXT_COLUMNS:
        if column in table:
            table[column] = table[column].fillna("")
    if "feasible" in table:
        flags = table["feasible"].fillna("").str.strip()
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
