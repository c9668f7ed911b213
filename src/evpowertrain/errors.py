"""User-facing errors: one line that names the field, the value and what is allowed."""

from __future__ import annotations

import csv
import difflib
import io
import json
import os
import stat
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas as pd


class EvptError(ValueError):
    """Bad input. The message is one line, fit to show a user as it is."""


def invalid(field: str, value: object, allowed: str) -> EvptError:
    """Error for `field` holding `value`, which is not `allowed`."""
    return EvptError(f"{field} = {_short(value)} is not allowed: {allowed}")


def unknown_name(kind: str, name: str, valid: Iterable[str]) -> EvptError:
    """Error for an unrecognised name, with the closest matches and the valid names."""
    valid = sorted(valid)
    by_lower = {v.lower(): v for v in valid}
    close = [
        by_lower[c] for c in difflib.get_close_matches(name.lower(), by_lower, n=3, cutoff=0.4)
    ]
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    return EvptError(f"{kind} {name!r} is not recognised.{hint} Valid: {', '.join(valid)}")


def kind_of(value: object) -> str:
    """What a value is, as a user of TOML or JSON would say it: 'a boolean', 'an integer'."""
    name = _type_name(value)
    return f"an {name}" if name[:1] in "aeiou" else f"a {name}"


def _type_name(value: object) -> str:
    if isinstance(value, NonFinite):
        return "non-finite constant"
    if isinstance(value, bool | np.bool_):
        return "boolean"
    if isinstance(value, int | np.integer):
        return "integer"
    if isinstance(value, float | np.floating):
        return "decimal number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list | tuple | np.ndarray):
        return "list"
    if isinstance(value, dict):
        return "table"
    return type(value).__name__


#: The largest input file read (a TOML, JSON or CSV file, a results table): 256 MiB, as a
#: checkpoint (optimisation/checkpoint.py); far above any real one (the paper study's
#: fronts.csv is 3 MB, EPA's whole test car list of a year 4 MB).
MAX_INPUT_BYTES = 256 * 2**20


def read_bytes(path: Path, what: str, limit: int | None = None) -> bytes:
    """The bytes of an input file, or a one-line error naming `what` it should hold: a
    missing or unreadable file, one that is not a regular file (a folder, a FIFO, a device
    such as /dev/zero, or a link to one: opened without blocking and refused before a byte
    is read) and one of more than `limit` bytes (default `MAX_INPUT_BYTES`) are no traceback
    and no endless read."""
    limit = MAX_INPUT_BYTES if limit is None else limit
    try:
        fd = os.open(path, os.O_RDONLY | _NONBLOCK | _CLOEXEC)
    except OSError as exc:
        raise _unreadable(path, what, f"a readable file ({exc.strerror})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise _unreadable(path, what, f"a regular file, not {_file_kind(info)}")
        if info.st_size > limit:
            raise _unreadable(path, what, f"a file of at most {limit} bytes ({info.st_size})")
        with os.fdopen(os.dup(fd), "rb") as handle:
            data = handle.read(limit + 1)  # the file may have grown since fstat
    except OSError as exc:
        raise _unreadable(path, what, f"a readable file ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > limit:
        raise _unreadable(path, what, f"a file of at most {limit} bytes")
    return data


def _unreadable(path: Path, what: str, allowed: str) -> EvptError:
    """The error for the input file `path`, named whole (`invalid` would shorten a path)."""
    return EvptError(f"{what} file = {str(path)!r} is not allowed: {allowed}")


_NONBLOCK = getattr(os, "O_NONBLOCK", 0)  # opening a FIFO with no writer must not wait
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


def _file_kind(info: os.stat_result) -> str:
    mode = info.st_mode
    for test, kind in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return kind
    return "a special file"


def read_text(path: Path, what: str) -> str:
    """The text of an input file (UTF-8, a BOM allowed), or a one-line error naming `what`
    it should hold ('motor map'): a missing, unreadable, non-regular, oversized
    (`read_bytes`) or non-UTF-8 file is no traceback."""
    return decode_text(read_bytes(path, what), path, what)


def decode_text(data: bytes, path: Path, what: str) -> str:
    """`data`, the bytes of the file `path`, as UTF-8 text (a BOM allowed), or a one-line
    error naming `what` the file should hold."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise EvptError(
            f"{what} file {path.name} is not allowed: a UTF-8 text file (byte {exc.start} is not "
            "UTF-8; a binary file, or text saved in another encoding?)"
        ) from None


def check_csv_fields(text: str, label: str) -> None:
    """Refuse CSV `text` (the file `label`) any row of which has more fields than its header,
    naming the line: pandas would take a leading extra field as an index and shift every
    column, so that the error, if any, named the wrong value. (A row with fewer fields has its
    last values empty, as pandas reads it; a reader that needs one refuses it by line and
    column.) Blank lines are skipped, as pandas skips them; a field the csv module cannot
    read (a NUL, a field beyond its size limit) is refused too."""
    reader = csv.reader(io.StringIO(text, newline=""))
    width = None
    try:
        for row in reader:
            if not any(cell.strip() for cell in row):
                continue
            if width is None:
                width = len(row)
            elif len(row) > width:
                raise invalid(
                    f"{label} line {reader.line_num}",
                    f"{len(row)} fields",
                    f"at most {width}, one per header column (a comma too many?)",
                )
    except csv.Error as exc:
        raise invalid(f"{label} line {reader.line_num}", "unreadable", f"CSV ({exc})") from None


def read_csv(path: Path, what: str, label: str, **options: Any) -> pd.DataFrame:
    """A CSV input file as a table (pandas' `read_csv` `options`), strictly: read as
    `read_text` reads (a regular UTF-8 file of at most `MAX_INPUT_BYTES`), then `parse_csv`;
    every fault a one-line `EvptError`, those after the reading naming the file as `label`."""
    return parse_csv(read_text(path, what), label, **options)


def parse_csv(text: str, label: str, **options: Any) -> pd.DataFrame:
    """CSV `text` (of the file `label`) as a table (pandas' `read_csv` `options`), every row
    as many fields as the header (`check_csv_fields`); a malformed table is a one-line
    `EvptError` naming `label`."""
    import pandas as pd

    check_csv_fields(text, label)
    try:
        return pd.read_csv(io.StringIO(text), **options)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError, OverflowError) as exc:
        reason = " ".join(str(exc).split())
        raise EvptError(f"{label}: not a readable CSV table ({reason})") from None


class NonFinite(str):
    """A JSON `NaN`, `Infinity` or `-Infinity`, kept as its name: never a number, so that the
    field holding it reports it (json.loads would read it as a float)."""


class RepeatedKey(ValueError):
    """A JSON object that gives a key twice (json.loads would keep the last)."""

    def __init__(self, key: str):
        super().__init__(key)
        self.key = key


def _once(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """An object's pairs as a dict, refusing a repeated key."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise RepeatedKey(key)
        out[key] = value
    return out


def read_json(path: Path, what: str) -> Any:
    """A JSON file's content, strictly: UTF-8, no number too long to read and no nesting too
    deep for Python, no key given twice in an object (JSON would keep the last one silently),
    every fault a one-line error naming `what`; NaN and Infinity come as `NonFinite` names,
    which no number field takes."""
    text = read_text(path, what)
    try:
        return json.loads(text, parse_constant=NonFinite, object_pairs_hook=_once)
    except RepeatedKey as exc:
        raise invalid(
            f"{what} {path.name}", f"key {exc.key!r} twice", "each key once in an object"
        ) from None
    except json.JSONDecodeError as exc:
        raise invalid(
            f"{what} {path.name}", f"line {exc.lineno}", f"valid JSON ({exc.msg})"
        ) from None
    except RecursionError:
        raise invalid(f"{what} {path.name}", "deeply nested", "JSON nested fewer levels") from None
    except ValueError as exc:  # an integer beyond Python's digit limit
        raise EvptError(f"{what} {path.name}: a number is too long to read ({exc})") from None


def _short(value: object, limit: int = 60) -> str:
    text = _plain(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _plain(value: object) -> str:
    """A value as a user wrote it: numbers without numpy's `np.float64(...)`, lists of them too."""
    if isinstance(value, bool | np.bool_):
        return str(bool(value)).lower()
    if isinstance(value, float | np.floating | np.integer):
        value = value.item() if isinstance(value, np.generic) else value
        return f"{value:g}" if isinstance(value, float) else str(value)
    if isinstance(value, NonFinite):
        return str(value)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list | tuple):
        inner = ", ".join(_plain(v) for v in value)
        return (
            f"[{inner}]"
            if isinstance(value, list)
            else f"({inner}{',' if len(value) == 1 else ''})"
        )
    return repr(value)
