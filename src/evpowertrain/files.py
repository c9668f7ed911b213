"""Output files written whole or not at all, and output folders one run at a time.

Every file evpowertrain writes (tables, figures, reports, checkpoints, traces) goes through
`atomic_path`: the content is written to a new temporary file in the target's folder (created
with exclusive create, `O_CREAT | O_EXCL | O_NOFOLLOW`, so it cannot follow a planted link),
fsynced, then renamed over the target with `os.replace`. A run killed half-way leaves the
earlier file as it was, never a truncated one; a write that fails removes its temporary file and
raises an `EvptError` naming the file and the cause ("cannot write results/x/fronts.csv: File
too large").

`folder_lock` keeps a second run out of a folder a run is writing: an OS lock (`flock`) on
`FOLDER/.evpt.lock`, which the OS releases when the process ends, however it ends.
"""

from __future__ import annotations

import contextlib
import contextvars
import datetime
import os
import re
import secrets
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, TYPE_CHECKING

from evpowertrain.errors import EvptError, invalid

if TYPE_CHECKING:
    import pandas as pd

#: The lock file of an output folder (`folder_lock`).
LOCK_FILE = ".evpt.lock"

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
# Temporary files are named ".<target name>.<8 hex digits>.tmp".
_TEMPORARY = re.compile(r"^\..+\.[0-9a-f]{8}\.tmp$")
#: The output folder a command has claimed in this context (`guarded_writes`): its absolute
#: path and the guard each write under it passes first (`folders.Claim.admit`).
_CLAIMED: contextvars.ContextVar[tuple[tuple[str, ...], Callable[[Path], None]] | None] = (
    contextvars.ContextVar("evpowertrain_claimed_folder", default=None)
)


def is_temporary(name: str) -> bool:
    """Is `name` that of a temporary file `atomic_path` makes?"""
    return bool(_TEMPORARY.match(name))


@contextlib.contextmanager
def guarded_writes(folder: str | Path, guard: Callable[[Path], None]) -> Iterator[None]:
    """While the block runs, every file written here (any of this module's writers) first
    passes `guard(target)`, which raises to refuse it; `folder_lock` of `folder`, which the
    caller holds, passes at once (a claimed folder's own steps lock it again)."""
    outer = _CLAIMED.get()
    root = os.path.abspath(folder)
    if outer is None:
        token = _CLAIMED.set(((root,), guard))
    else:  # a folder claimed inside another's claim (a sweep's store): both guards hold

        def both(target: Path) -> None:
            guard(target)
            outer[1](target)

        token = _CLAIMED.set(((root, *outer[0]), both))
    try:
        yield
    finally:
        _CLAIMED.reset(token)


def write_error(path: str | Path, exc: OSError) -> EvptError:
    """The one-line error for `path` that could not be written because of `exc`."""
    return EvptError(f"cannot write {path}: {exc.strerror or exc}")


def _create_temporary(target: Path) -> tuple[int, Path]:
    """A new, empty file beside `target`, opened for writing (exclusive create: never an
    existing file or link); its mode is 0o666 less the umask, as for any new file."""
    while True:
        tmp = target.parent / f".{target.name}.{secrets.token_hex(4)}.tmp"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW, 0o666), tmp
        except FileExistsError:  # a name already taken: draw another
            continue


@contextlib.contextmanager
def _atomic(path: str | Path) -> Iterator[tuple[int, Path]]:
    """Yield (descriptor, path) of a new temporary file beside `path`; when the block ends
    without error, the file is fsynced and renamed to `path`. On any error the temporary file
    is removed, `path` is left as it was, and an OSError becomes `write_error`."""
    target = Path(path)
    claimed = _CLAIMED.get()
    if claimed is not None:
        claimed[1](target)  # the claimed folder's guard: may refuse the write
    try:
        fd, tmp = _create_temporary(target)
    except OSError as exc:
        raise write_error(target, exc) from None
    try:
        yield fd, tmp
        os.fsync(fd)
        if os.fstat(fd).st_ino != os.lstat(tmp).st_ino:  # the name no longer is our file
            raise FileExistsError(0, "its temporary file was replaced while it was written")
        os.close(fd)
        fd = -1
        os.replace(tmp, target)
    except BaseException as exc:
        if fd >= 0:
            os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise write_error(target, exc) from None
        raise
    _fsync_folder(target.parent)


def _fsync_folder(folder: Path) -> None:
    """Make the rename in `folder` durable (best effort: not every file system allows it)."""
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a new temporary path beside `path` for a writer that takes a file name (e.g.
    matplotlib's `savefig`); when the block ends without error, the file is fsynced and
    renamed to `path`. On error the temporary file is removed and `path` is left as it was."""
    with _atomic(path) as (_, tmp):
        yield tmp


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write `data` to `path` atomically; returns the path."""
    with _atomic(path) as (fd, _):
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view) :]
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """Write `text` (UTF-8) to `path` atomically; returns the path."""
    return write_bytes(path, text.encode("utf-8"))


#: A text cell that a spreadsheet would run as a formula (OWASP, "CSV Injection"): it starts
#: with = + - @, a tab or a carriage return, after any `'` (so that a cell that starts with `'`
#: and then one of those is told apart from one that `neutralise_cell` wrote).
_FORMULA = re.compile(r"'*[=+\-@\t\r]")
#: A plain number ("-0.5", "+1e3") starts with + or - but runs nothing: left as it is.
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


def neutralise_cell(value: object) -> object:
    """A text cell as `write_csv` writes it: with a `'` before it if a spreadsheet would run
    it as a formula (`_FORMULA`; a plain number is not one), which makes the spreadsheet
    show it as text; any other value as it is. `restore_cell` undoes it."""
    if isinstance(value, str) and _FORMULA.match(value) and not _NUMBER.fullmatch(value):
        return "'" + value
    return value


def restore_cell(value: object) -> object:
    """A cell as it was before `neutralise_cell` (the exact inverse: a cell it did not change
    is left as it is)."""
    if isinstance(value, str) and value[:1] == "'":
        rest = value[1:]
        if _FORMULA.match(rest) and not _NUMBER.fullmatch(rest):
            return rest
    return value


def _cells(table: pd.DataFrame, change: Callable[[object], object]) -> pd.DataFrame:
    """`table` with `change` applied to its column names and to every cell of its text
    columns and text index; `table` itself where that changes nothing."""
    import pandas as pd

    def text(values: pd.Index | pd.Series) -> bool:
        return values.dtype == object or isinstance(values.dtype, pd.StringDtype)

    changed = {}
    for i in range(table.shape[1]):
        column = table.iloc[:, i]
        if text(column):
            values = column.map(change)
            if not values.equals(column):
                changed[i] = values
    names = [change(c) for c in table.columns]
    index = table.index.map(change) if text(table.index) else table.index
    if not changed and names == list(table.columns) and index.equals(table.index):
        return table
    out = table.copy()
    for i, values in changed.items():
        out.isetitem(i, values.array)
    out.columns = pd.Index(names)
    out.index = index
    return out


def write_csv(path: str | Path, table: pd.DataFrame, **to_csv) -> Path:
    """Write a table as CSV (no index unless asked; pandas' `to_csv` options) atomically.
    Every text cell (and column name) that a spreadsheet would run as a formula is written
    with a `'` before it (`neutralise_cell`); `read_csv` takes it off again."""
    to_csv.setdefault("index", False)
    return write_text(path, _cells(table, neutralise_cell).to_csv(**to_csv))


def read_csv(path: str | Path | IO[str], **read_csv) -> pd.DataFrame:
    """A CSV that `write_csv` wrote (a path, or its text as a file object; pandas' `read_csv`
    options), its text cells and column names as they were before it neutralised them
    (`restore_cell`). The errors are pandas'."""
    import pandas as pd

    return _cells(pd.read_csv(path, **read_csv), restore_cell)


def remove_temporaries(folder: str | Path) -> list[Path]:
    """Remove the temporary files a killed writer left in `folder` (only names of the form
    `atomic_path` gives); call it while holding the folder's lock. Returns what was removed."""
    removed: list[Path] = []
    if Path(folder).is_symlink():  # never through a link
        return removed
    with contextlib.suppress(FileNotFoundError, NotADirectoryError):
        for entry in os.scandir(folder):
            if _TEMPORARY.match(entry.name) and entry.is_file(follow_symlinks=False):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(entry.path)
                    removed.append(Path(entry.path))
    return removed


def output_folder(path: str | Path, field: str = "out") -> Path:
    """`path` as the folder to write into (it may not exist yet); an error naming `field` if it
    is empty, a file, or inside a file."""
    if isinstance(path, str) and not path.strip():
        raise invalid(field, path, "a folder path, not an empty one")
    out = Path(path)
    for folder in (out, *out.parents):
        if folder.is_symlink() and not folder.exists():
            what = "it is" if folder == out else f"{folder} is"
            raise EvptError(  # the whole path, which `invalid` would shorten
                f"{field} = '{out}' is not allowed: a folder ({what} a symbolic link to "
                f"{os.readlink(folder)}, which does not exist; remove the link or make its folder)"
            )
        if folder.exists() and not folder.is_dir():
            what = "this is a file" if folder == out else f"{folder} is a file"
            raise EvptError(f"{field} = '{out}' is not allowed: a folder ({what})")  # whole path
    return out


@contextlib.contextmanager
def folder_lock(folder: str | Path, command: str = "evpt") -> Iterator[Path]:
    """Hold the lock of output folder `folder` (created if missing) while the block runs:
    `FOLDER/.evpt.lock`, locked with `flock` and holding `command`, the pid and the start
    time. A folder another process holds is an error naming that process, at once (the lock
    never waits); the OS releases the lock of a process that ends, however it ends. Stale
    temporary files of a killed writer are removed once the lock is held."""
    import fcntl  # POSIX; imported here so that the rest of the module works without it

    folder = Path(folder)
    path = folder / LOCK_FILE
    claimed = _CLAIMED.get()
    if claimed is not None and os.path.abspath(folder) in claimed[0]:
        yield path  # the command that claimed the folder holds its lock already
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT | _NOFOLLOW, 0o666)
    except OSError as exc:
        raise write_error(path, exc) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 512, 0).decode("utf-8", "replace").strip()
            raise EvptError(
                f"{folder} is in use by {holder or 'another evpt process'}; "
                "wait for it or choose another --out"
            ) from None
        since = datetime.datetime.now().astimezone().isoformat(sep=" ", timespec="seconds")
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{command} (pid {os.getpid()}) since {since}\n".encode(), 0)
        remove_temporaries(folder)
        yield path
        os.ftruncate(fd, 0)
    finally:
        os.close(fd)  # releases the lock
