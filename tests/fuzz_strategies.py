"""Hypothesis strategies for hostile input files of `evpt` (tests/test_fuzz.py): the packaged
files mutated key by key (wrong types, huge and non-finite numbers, unknown keys, dropped
keys) and byte by byte (truncated text, non-UTF-8 bytes, deep nesting), written out as the
TOML, JSON and CSV files the command line reads."""

from __future__ import annotations

import copy
import json
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from typing import Any

from hypothesis import strategies as st

DATA = resources.files("evpowertrain") / "data"
LEAF_TEXT = (DATA / "leaf_baseline.toml").read_text()
LEAF = tomllib.loads(LEAF_TEXT)
MAP = json.loads((DATA / "maps" / "leaf_em57.json").read_text())


@dataclass(frozen=True)
class Raw:
    """A token written into a file as it is (a 5000-digit number, NaN, Infinity)."""

    text: str


HUGE_INT = Raw("9" * 5000)
HUGE_FLOAT = Raw("1" * 5000 + ".5")
#: Names that are hostile as file names, rich markup or console text.
HOSTILE_NAMES = [
    "",
    " ",
    "../escape",
    "a/b",
    "run:x:1",
    "[red]x[/red]",
    "[bold]",
    "con",
    "report",
    "fronts",
    "x" * 300,
    "tab\there",
    "nul\x00byte",
    "é🙂",
]


def small_map() -> dict[str, Any]:
    """The packaged LEAF map on a coarser grid (every 6th speed, every 7th torque, ends kept),
    still a valid map, so that each example simulates fast."""
    m = copy.deepcopy(MAP)
    ns, nt = len(m["speed_rpm"]), len(m["torque_nm"])
    si = sorted({*range(0, ns, 6), ns - 1})
    ti = sorted({*range(0, nt, 7), nt - 1, m["torque_nm"].index(0.0)})
    for key in ("speed_rpm", "max_torque_nm", "min_torque_nm", "no_load_drag_w"):
        m[key] = [m[key][i] for i in si]
    m["torque_nm"] = [m["torque_nm"][j] for j in ti]
    m["loss_w"] = [[MAP["loss_w"][i][j] for j in ti] for i in si]
    m["source"] = "fuzz: leaf_em57 on a coarser grid"
    return m


# -- values -------------------------------------------------------------------------------

scalars = st.one_of(
    st.booleans(),
    st.text(max_size=12),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 0.0, -0.0, -1, -1e-300, 1e308, math.nan, math.inf, -math.inf]),
    st.sampled_from([HUGE_INT, HUGE_FLOAT, Raw("-" + "9" * 5000)]),
)
hostile_values = st.one_of(
    scalars,
    st.lists(scalars, max_size=4),
    st.dictionaries(st.text(min_size=1, max_size=6), scalars, max_size=3),
    st.just({"deep": {"deeper": {"deepest": [1, [2, [3]]]}}}),
)


# -- TOML ---------------------------------------------------------------------------------


def toml_value(v: Any) -> str:
    if isinstance(v, Raw):
        return v.text
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_text(doc: dict[str, Any]) -> str:
    """A TOML document: top-level values, then one [table] per dict of dicts (or inline)."""
    lines = [f"{json.dumps(k)} = {toml_value(v)}" for k, v in doc.items() if not _table(v)]
    for k, v in doc.items():
        if _table(v):
            lines.append(f"\n[{json.dumps(k)}]")
            lines += [f"{json.dumps(kk)} = {toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def _table(v: Any) -> bool:
    return isinstance(v, dict)


# -- dict mutations -----------------------------------------------------------------------

key_names = st.one_of(st.text(min_size=1, max_size=8), st.sampled_from(HOSTILE_NAMES[1:]))


@st.composite
def mutated_dict(draw, base: dict[str, Any]):
    """`base` with one to three keys dropped, replaced by a hostile value or added (unknown
    keys in every section), at the top level or one level down."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        holders = [doc] + [v for v in doc.values() if isinstance(v, dict)]
        holder = draw(st.sampled_from(holders))
        op = draw(st.sampled_from(["drop", "set", "set", "add"]))
        if op == "drop" and holder:
            del holder[draw(st.sampled_from(sorted(holder)))]
        elif op == "set" and holder:
            holder[draw(st.sampled_from(sorted(holder)))] = draw(hostile_values)
        else:
            holder[draw(key_names)] = draw(hostile_values)
    return doc


@st.composite
def damaged_bytes(draw, text: str):
    """`text` as UTF-8, intact or damaged: truncated, with non-UTF-8 bytes spliced in, with a
    deeply nested value appended, or a key written twice."""
    data = text.encode()
    kind = draw(st.sampled_from(["intact", "intact", "truncate", "bytes", "nest", "twice"]))
    if kind == "truncate":
        data = data[: draw(st.integers(0, len(data)))]
    elif kind == "bytes":
        at = draw(st.integers(0, len(data)))
        junk = draw(st.sampled_from([b"\xff\xfe", b"\x80", b"\xc3\x28", b"\x00\x00", b"\xed\xa0"]))
        data = data[:at] + junk + data[at:]
    elif kind == "nest":
        depth = draw(st.sampled_from([100, 5000, 100_000]))
        data = b"deep = " + b"[" * depth + b"]" * depth + b"\n" + data
    elif kind == "twice":
        first = next((line for line in text.splitlines() if " = " in line), "x = 1")
        data = (first + "\n" + first + "\n" + text).encode()
    return data


def vehicle_files() -> st.SearchStrategy[bytes]:
    """Vehicle TOML files: the packaged LEAF, mutated."""
    return mutated_dict(LEAF).map(toml_text).flatmap(damaged_bytes)


def study_files(base: dict[str, Any]) -> st.SearchStrategy[bytes]:
    return mutated_dict(base).map(toml_text).flatmap(damaged_bytes)


# -- map JSON -----------------------------------------------------------------------------


def json_value(v: Any) -> str:
    if isinstance(v, Raw):
        return v.text
    if isinstance(v, list):
        return "[" + ", ".join(json_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)}: {json_value(x)}" for k, x in v.items()) + "}"
    return json.dumps(v)  # NaN and Infinity as Python writes them


json_scalars = st.one_of(
    scalars,
    st.sampled_from([Raw("NaN"), Raw("Infinity"), Raw("-Infinity"), Raw("1e999"), Raw("null")]),
)


@st.composite
def map_files(draw, base: dict[str, Any]):
    """Motor-map JSON files: `base` with arrays of wrong length, wrong or non-finite
    elements, speeds out of order, fields dropped or replaced, then byte damage."""
    m = copy.deepcopy(base)
    arrays = ["speed_rpm", "torque_nm", "max_torque_nm", "min_torque_nm", "loss_w"]
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["element", "element", "length", "order", "drop", "set", "nest"]))
        key = draw(st.sampled_from(arrays if op != "drop" and op != "set" else sorted(m) or ["x"]))
        value = m.get(key)
        if op == "element" and isinstance(value, list) and value:
            i = draw(st.integers(0, len(value) - 1))
            row = value[i]
            if isinstance(row, list) and row and draw(st.booleans()):
                row[draw(st.integers(0, len(row) - 1))] = draw(json_scalars)
            else:
                value[i] = draw(json_scalars)
        elif op == "length" and isinstance(value, list):
            m[key] = value[: draw(st.integers(0, len(value)))] + (
                value[:1] * draw(st.integers(0, 2))
            )
        elif op == "order" and isinstance(value, list):
            m[key] = draw(st.permutations(value))
        elif op == "drop" and key in m:
            del m[key]
        elif op == "nest":
            depth = draw(st.sampled_from([50, 5000, 100_000]))
            m[key] = Raw("[" * depth + "]" * depth)
        else:
            m[key] = draw(st.one_of(hostile_values, json_scalars))
    text = "{" + ", ".join(f"{json.dumps(k)}: {json_value(v)}" for k, v in m.items()) + "}"
    return draw(damaged_bytes(text))


# -- cycle CSV ----------------------------------------------------------------------------

csv_cells = st.one_of(
    st.integers(-5, 200).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(alphabet=st.characters(blacklist_characters="\r\n"), max_size=6),
    st.just(""),
    st.just("1" * 5000),
)


@st.composite
def cycle_files(draw):
    """Cycle CSV files: headers from the known columns and others (some missing, some
    twice), rows of numbers and text, with blank lines, decreasing times, a 200 KB field,
    non-UTF-8 bytes, or nothing at all."""
    if draw(st.integers(0, 15)) == 0:
        return b""
    known = ["time_s", "speed_kmh", "speed_mps", "grade_percent"]
    header = draw(
        st.lists(st.one_of(st.sampled_from(known), st.text(max_size=5)), min_size=1, max_size=5)
    )
    if draw(st.booleans()):
        header = ["time_s", "speed_kmh", *header[:1]]
    rows: list[list[str]] = []
    n = draw(st.integers(0, 8))
    for k in range(n):
        if draw(st.integers(0, 3)) == 0:
            rows.append([draw(csv_cells) for _ in header])
        else:  # mostly plausible samples, so that some files get past the header checks
            rows.append([str(k * 10), str(draw(st.integers(0, 120)))] + ["0"] * (len(header) - 2))
    if rows and draw(st.booleans()):
        special = draw(st.sampled_from(["blank", "decreasing", "big", "short", "long"]))
        i = draw(st.integers(0, len(rows) - 1))
        if special == "blank":
            rows.insert(i, [])
        elif special == "decreasing":
            rows[i][0] = "-10"
        elif special == "big":
            rows[i][-1] = "7" * 200_000
        elif special == "short":
            rows[i] = rows[i][:1]
        else:
            rows[i] = rows[i] + ["1", "2"]
    text = "\n".join(",".join(r) for r in [header, *rows]) + "\n"
    return draw(damaged_bytes(text))
