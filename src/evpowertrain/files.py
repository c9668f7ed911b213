"""Output files written whole or not at all.

Every file evpowertrain writes (tables, figures, reports, checkpoints, traces) goes through
`atomic_path`: the content is written to a new temporary file in the target's folder (created
with exclusive create, so it cannot follow a planted link), flushed to disk, then renamed over
the target. A run killed half-way leaves the earlier file as it was, never a truncated one.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas as pd


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `path`; when the block ends without error, its content is
    fsynced and renamed to `path`. On error the temporary file is removed and `path` is left
    as it was."""
    target = Path(path)
    # mkstemp opens with O_CREAT | O_EXCL: a fresh file, never an existing one or a link.
    handle, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(handle)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> Path:
    """Write `text` (UTF-8) to `path` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write `data` to `path` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_csv(path: str | Path, table: pd.DataFrame, **to_csv) -> Path:
    """Write a table as CSV (no index unless asked; pandas' `to_csv` options) atomically."""
    to_csv.setdefault("index", False)
    return write_text(path, table.to_csv(**to_csv))
