"""Reading the tables of a study's results folder for the explorer pages of the validation and
fixed-power studies: strictly (the columns the page needs, numbers where numbers are written,
booleans as pandas writes them), each fault a one-line `EvptError` naming the file, never a
traceback; and the values as JSON-ready lists.
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.colors import to_hex

from evpowertrain import files
from evpowertrain.errors import EvptError
from evpowertrain.reporting.front_figures import topology_style

#: How a CSV of a results folder spells a boolean (pandas writes True/False).
BOOLEANS = {"True": True, "true": True, "1": True, "False": False, "false": False, "0": False}
#: matplotlib marker -> plotly symbol.
PLOTLY_SYMBOL = {
    "o": "circle",
    "s": "square",
    "^": "triangle-up",
    "D": "diamond",
    "v": "triangle-down",
    "P": "cross",
    "X": "x",
    "*": "star",
}


def kind_present(folder: Path, required: Sequence[str], kind: str) -> bool:
    """Does `folder` hold results of `kind` (every file of `required`)? False if none of them
    is there; an `EvptError` naming the missing ones if only some are (half-written)."""
    present = [name for name in required if (folder / name).is_file()]
    if not present:
        return False
    missing = [name for name in required if name not in present]
    if missing:
        raise EvptError(
            f"results folder {folder}: half-written {kind} results, {', '.join(missing)} "
            f"missing (it has {', '.join(present)})"
        )
    return True


def ends_with_line_break(path: Path) -> bool:
    """Does the file end with a line break, as every table written whole does?"""
    with path.open("rb") as f:
        if f.seek(0, 2) == 0:
            return False
        f.seek(-1, 2)
        return f.read(1) == b"\n"


def unreadable(path: Path, reason: str) -> EvptError:
    reason = " ".join(str(reason).split())
    return EvptError(f"results folder {path.parent}: cannot read {path.name} ({reason})")


def read_table(
    path: Path,
    columns: Sequence[str],
    text: Sequence[str] = (),
    flags: Sequence[str] = (),
    rows: bool = True,  # noqa: FBT001, FBT002 (must it have rows)
) -> pd.DataFrame:
    """The CSV `path` (as `files.write_csv` wrote it: text cells it neutralised are read as they
    were) with at least `columns`: those of `text` as str ("" where empty), those
    of `flags` as bool, every other one of `columns` as float (NaN where empty). An
    `EvptError` if it cannot be read, lacks a column, has a word where a number belongs, or
    (with `rows`) has no rows."""
    words = {c: str for c in (*text, *flags)}
    if not ends_with_line_break(path):
        raise unreadable(path, "it is cut off (no line break at its end): half-written?")
    try:
        table = files.read_csv(path, dtype=words, keep_default_na=False, na_values=[""])
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise unreadable(path, str(exc)) from None
    except (ValueError, OverflowError) as exc:
        raise unreadable(path, str(exc)) from None
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise unreadable(path, f"it lacks the column(s) {', '.join(map(repr, missing))}")
    if rows and table.empty:
        raise unreadable(path, "it has no rows: half-written?")
    for column in columns:
        values = table[column]
        if column in text:
            table[column] = values.astype(object).fillna("").astype(str)
        elif column in flags:
            spelt = values.astype(object).fillna("").astype(str).str.strip()
            bad = ~spelt.isin(list(BOOLEANS))
            if bad.any():
                at = int(bad.to_numpy().argmax())
                raise unreadable(
                    path, f"{column} at line {at + 2} is {spelt.iloc[at]!r}, not True or False"
                )
            table[column] = spelt.map(BOOLEANS).astype(bool)
        else:
            numbers = pd.to_numeric(values, errors="coerce")
            bad = numbers.isna() & values.notna()
            if bad.any():
                at = int(bad.to_numpy().argmax())
                raise unreadable(
                    path, f"{column} at line {at + 2} is {values.iloc[at]!r}, not a number"
                )
            table[column] = numbers.astype(float)
    return table


def plotly_text(text: object) -> str:
    """A string from the results (a case, a topology, a cycle's or a make's name, a reason)
    as text for plotly, which shows it as it is: plotly reads tags (`<b>`, `<a href>`,
    `<span style>`) and entities in every title, legend entry, tick label and hover label,
    and `%{...}` in a hover template, so `&`, `<`, `>` and `%` go as entities (which it
    shows as the characters). The pages' script does the same (`EVPT.plotText`)."""
    return html.escape(str(text), quote=False).replace("%", "&#37;")


def value(x: Any) -> Any:
    """A cell as JSON: None for NaN and infinities, Python numbers and bools, else str."""
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        return float(x) if math.isfinite(float(x)) else None
    if x is None:
        return None
    return str(x)


def records(table: pd.DataFrame, columns: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """The rows of `table` (its `columns`, default all) as JSON-ready dicts."""
    names = list(columns) if columns is not None else list(table.columns)
    return [
        {c: value(v) for c, v in zip(names, row, strict=True)}
        for row in table[names].itertuples(index=False, name=None)
    ]


def numbers(values: pd.Series | np.ndarray) -> list[float | None]:
    """Floats for JSON, None where not finite."""
    return [float(v) if math.isfinite(float(v)) else None for v in np.asarray(values, float)]


def topology_colours(topologies: Sequence[str]) -> dict[str, dict[str, str]]:
    """Colour (hex) and plotly marker of each topology, those of the static figures."""
    out = {}
    for topo in topologies:
        marker, colour = topology_style(topo, topologies)
        out[topo] = {"colour": to_hex(colour), "marker": PLOTLY_SYMBOL.get(marker, "circle")}
    return out
