"""A sweep's files beside its front: the journal of finished chunks (for `--resume`) and the
store of every evaluated design (Parquet, for `--store DIR`).

- `SweepJournal`: in the output folder, `checkpoints/sweep__<case>__<topology>/journal.jsonl`:
  a first line naming the sweep's inputs (`identity`: the problem's fingerprint, the grid, the
  chunk size), then a line a finished chunk (its index, SHA-256 and result: its front, counts
  and closest infeasible design). A resume takes only lines that match their checksum, and
  refuses a journal of other inputs.
- `SweepStore`: in its own folder, `part-000012.parquet` a chunk (every design's variables,
  objectives as the user reads them, constraint values and feasibility) and `store.json` (the
  identity, the columns, each part's rows and SHA-256, and whether the grid is complete).

Both are written here, in the client, from what the tasks return, so a cluster's workers
need no shared file system.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import io
import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from evpowertrain import files
from evpowertrain.errors import EvptError
from evpowertrain.optimisation.sweep import ChunkResult

JOURNAL_FORMAT = "evpowertrain.sweep_journal/1"
STORE_FORMAT = "evpowertrain.sweep_store/1"
JOURNAL_FILE = "journal.jsonl"
STORE_FILE = "store.json"
SAVE_EVERY = 20  # parts between the store's manifests (and at the end)


def axes_digest(axes: Sequence[np.ndarray]) -> str:
    """SHA-256 of a grid's axes (their values, in order)."""
    digest = hashlib.sha256()
    for a in axes:
        a = np.ascontiguousarray(a, dtype="<f8")
        digest.update(f"{a.shape};".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def identity(fingerprint: str, axes: Sequence[np.ndarray], chunk_size: int) -> dict:
    """What a sweep's chunks depend on: the problem, the grid and the chunking."""
    return {
        "problem": fingerprint,
        "grid": axes_digest(axes),
        "designs": int(np.prod([len(a) for a in axes], dtype=np.int64)),
        "chunk_size": int(chunk_size),
    }


def _differences(mine: dict, theirs: dict) -> str:
    names = {
        "problem": "the problem (study settings, vehicle, maps, cycles or versions)",
        "grid": "the grid (points or resolution)",
        "designs": "the grid's size",
        "chunk_size": "the chunk size",
    }
    changed = [names.get(k, k) for k in names if mine.get(k) != theirs.get(k)]
    return ", ".join(changed) or "its format"


class SweepJournal:
    """The finished chunks of one sweep, in `folder/journal.jsonl` (see the module's
    docstring): a first line naming the sweep's inputs, then one line a finished chunk (its
    index, its SHA-256 and its result as a base64 `.npz`), appended and flushed as each chunk
    finishes, so that the journal's cost does not grow with the chunks done. `admit` checks
    the file before the first write (the output folder's claim)."""

    def __init__(self, folder: Path, ident: dict, admit: Callable[[Path], None] | None = None):
        self.folder = folder
        self.identity = ident
        self.admit = admit or (lambda path: None)
        self.path = folder / JOURNAL_FILE

    def open(self, resume: bool, on_notice: Callable[[str], None]) -> dict[int, ChunkResult]:
        """The chunks finished already (by index) when resuming, checked; else none, and an
        earlier journal is started afresh. A journal of other inputs refuses to resume."""
        finished: dict[int, ChunkResult] = {}
        if resume and self.path.is_file() and not self.path.is_symlink():
            finished = self._read(on_notice)
        elif resume:
            on_notice(f"{self.folder}: no sweep to resume, starting from the first chunk")
        header = {"format": JOURNAL_FORMAT, "identity": self.identity}
        lines = [json.dumps(header)] + [self._line(c) for _, c in sorted(finished.items())]
        self.admit(self.path)
        self.folder.mkdir(parents=True, exist_ok=True)
        files.write_text(self.path, "\n".join(lines) + "\n")  # only the sound lines kept
        return finished

    def _read(self, on_notice: Callable[[str], None]) -> dict[int, ChunkResult]:
        try:
            with self.path.open(encoding="utf-8") as lines:
                header = json.loads(next(lines))
                if header.get("format") != JOURNAL_FORMAT:
                    raise ValueError(f"format {header.get('format')!r}")
                theirs = header["identity"]
                body = list(lines)
        except (OSError, ValueError, KeyError, TypeError, StopIteration) as exc:
            raise EvptError(
                f"{self.path}: not a sweep journal evpowertrain wrote ({exc})"
            ) from None
        if theirs != self.identity:
            raise EvptError(
                f"{self.path}: the sweep there was of other inputs "
                f"({_differences(self.identity, theirs)} changed); it cannot be resumed: run "
                "without --resume to start again"
            )
        finished: dict[int, ChunkResult] = {}
        damaged = 0
        for text in body:
            chunk = _chunk_from_line(text)
            if chunk is None:
                damaged += 1  # (a line a kill cut short, or one changed by hand)
                continue
            finished[chunk.index] = chunk
        if damaged:
            on_notice(f"{self.path}: {damaged} damaged line(s) left out: those chunks run again")
        return finished

    @staticmethod
    def _line(chunk: ChunkResult) -> str:
        buffer = io.BytesIO()
        np.savez(buffer, **chunk.arrays())  # type: ignore[arg-type]
        data = base64.b64encode(buffer.getvalue()).decode("ascii")
        return json.dumps({"chunk": chunk.index, "sha256": chunk.checksum(), "npz": data})

    def add(self, chunk: ChunkResult) -> None:
        """Record a finished chunk: one line appended and flushed to the disk."""
        try:
            with self.path.open("a", encoding="utf-8") as journal:
                journal.write(self._line(chunk) + "\n")
                journal.flush()
                os.fsync(journal.fileno())
        except OSError as exc:  # a full disk: one line naming the file
            raise files.write_error(self.path, exc) from None


def _chunk_from_line(text: str) -> ChunkResult | None:
    """A journal line's chunk if it is whole and matches its checksum, else None."""
    try:
        entry = json.loads(text)
        raw = base64.b64decode(entry["npz"], validate=True)
        with np.load(io.BytesIO(raw), allow_pickle=False) as data:
            chunk = ChunkResult.from_arrays({k: data[k] for k in data.files})
    except (ValueError, KeyError, TypeError, OSError, binascii.Error):
        return None
    if chunk.index != entry.get("chunk") or chunk.checksum() != entry.get("sha256"):
        return None
    return chunk


class SweepStore:
    """Every evaluated design of a sweep as Parquet parts in `folder` (see the module's
    docstring). `names`: the design variables; `objectives` (name, maximised) as the problem
    minimises them; `constraints`: the constraint labels."""

    def __init__(
        self,
        folder: Path,
        ident: dict,
        names: Sequence[str],
        objectives: Sequence[tuple[str, bool]],
        constraints: Sequence[str],
        admit: Callable[[Path], None] | None = None,
    ):
        self.folder = folder
        self.identity = ident
        self.names = list(names)
        self.objectives = list(objectives)
        self.constraints = list(constraints)
        self.admit = admit or (lambda path: None)
        self.parts: dict[int, dict] = {}

    @property
    def columns(self) -> list[str]:
        return [
            *self.names,
            *(name for name, _ in self.objectives),
            *(f"constraint_{c}" for c in self.constraints),
            "feasible",
        ]

    def open(self, resume: bool) -> set[int]:
        """The chunks stored already, when resuming a store of the same sweep (checked by
        their SHA-256); a store of other inputs refuses to resume."""
        path = self.folder / STORE_FILE
        if not resume or not path.is_file():
            return set()
        try:
            data = json.loads(path.read_text())
            theirs, parts = data["identity"], data["parts"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise EvptError(f"{path}: not a sweep store evpowertrain wrote ({exc})") from None
        if theirs != self.identity:
            raise EvptError(
                f"{path}: the store there is of another sweep "
                f"({_differences(self.identity, theirs)} changed); it cannot be resumed: give "
                "another --store folder"
            )
        for key, part in parts.items():
            file = self.folder / part["file"]
            if file.is_file() and hashlib.sha256(file.read_bytes()).hexdigest() == part["sha256"]:
                self.parts[int(key)] = part
        return set(self.parts)

    def add(self, chunk: ChunkResult) -> None:
        """Write a chunk's every design as one Parquet part, then the store's manifest."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        if chunk.every_x is None or chunk.every_f is None or chunk.every_g is None:
            raise ValueError("a stored chunk needs its every row (evaluate it with every=True)")
        table = {n: chunk.every_x[:, j] for j, n in enumerate(self.names)}
        for j, (name, maximised) in enumerate(self.objectives):
            table[name] = -chunk.every_f[:, j] if maximised else chunk.every_f[:, j]
        for j, label in enumerate(self.constraints):
            table[f"constraint_{label}"] = chunk.every_g[:, j]
        table["feasible"] = np.all(chunk.every_g <= 0.0, axis=1)
        buffer = io.BytesIO()
        pq.write_table(pa.table(table), buffer, compression="zstd")
        data = buffer.getvalue()
        name = f"part-{chunk.index:06d}.parquet"
        path = self.folder / name
        self.admit(path)
        files.write_bytes(path, data)
        self.parts[chunk.index] = {
            "file": name,
            "rows": int(chunk.evaluated),
            "first_row": int(chunk.start),
            "sha256": hashlib.sha256(data).hexdigest(),
        }
        if len(self.parts) % SAVE_EVERY == 0:  # (a kill loses at most these parts' records)
            self.save(complete=False)

    def save(self, complete: bool) -> None:
        path = self.folder / STORE_FILE
        self.admit(path)
        data = {
            "format": STORE_FORMAT,
            "identity": self.identity,
            "columns": self.columns,
            "complete": complete,
            "rows": sum(p["rows"] for p in self.parts.values()),
            "parts": {str(i): p for i, p in sorted(self.parts.items())},
        }
        files.write_text(path, json.dumps(data, indent=1))


def read_store(folder: str | Path):
    """Every design of a sweep store as one pandas table (rows in grid order); for a big
    store, read its parts with pyarrow.dataset instead."""
    import pyarrow.parquet as pq

    folder = Path(folder)
    data = json.loads((folder / STORE_FILE).read_text())
    parts = [data["parts"][k]["file"] for k in sorted(data["parts"], key=int)]
    tables = [pq.read_table(folder / p).to_pandas() for p in parts]
    import pandas as pd

    return pd.concat(tables, ignore_index=True) if tables else pd.DataFrame(columns=data["columns"])
