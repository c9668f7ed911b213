"""A sweep's files beside its front: the journal of finished chunks (for `--resume`) and the
store of every evaluated design (Parquet, for `--store DIR`).

- `SweepJournal`: in the output folder, `checkpoints/sweep__<case>__<topology>/`: one file a
  finished chunk (`chunk-000012.npz`: its front, counts and closest infeasible design) and
  `journal.json`, which names the sweep's inputs (`identity`: the problem's fingerprint, the
  grid, the chunk size) and each finished chunk's SHA-256. A resume reads only chunks whose
  file matches its checksum, and refuses a journal of other inputs.
- `SweepStore`: in its own folder, `part-000012.parquet` a chunk (every design's variables,
  objectives as the user reads them, constraint values and feasibility) and `store.json` (the
  identity, the columns, each part's rows and SHA-256, and whether the grid is complete).

Both are written here, in the client, from what the tasks return, so a cluster's workers
need no shared file system.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from evpowertrain import files
from evpowertrain.errors import EvptError
from evpowertrain.optimisation.sweep import ChunkResult

JOURNAL_FORMAT = "evpowertrain.sweep_journal/1"
STORE_FORMAT = "evpowertrain.sweep_store/1"
JOURNAL_FILE = "journal.json"
STORE_FILE = "store.json"
_CHUNK = re.compile(r"chunk-(\d{6,})\.npz")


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
    """The finished chunks of one sweep, in `folder` (see the module's docstring). `admit`
    is called with each file's path before it is written (the output folder's claim)."""

    def __init__(self, folder: Path, ident: dict, admit: Callable[[Path], None] | None = None):
        self.folder = folder
        self.identity = ident
        self.admit = admit or (lambda path: None)
        self.checksums: dict[int, str] = {}

    def open(self, resume: bool, on_notice: Callable[[str], None]) -> dict[int, ChunkResult]:
        """The chunks finished already (by index) when resuming, checked; else none, and an
        earlier journal's chunks are forgotten. A journal of other inputs refuses to resume."""
        path = self.folder / JOURNAL_FILE
        if not resume or not path.is_file():
            if resume:
                on_notice(f"{self.folder}: no sweep to resume, starting from the first chunk")
            self.checksums = {}
            return {}
        try:
            data = json.loads(path.read_text())
            if data.get("format") != JOURNAL_FORMAT:
                raise ValueError(f"format {data.get('format')!r}")
            theirs, recorded = data["identity"], data["chunks"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise EvptError(f"{path}: not a sweep journal evpowertrain wrote ({exc})") from None
        if theirs != self.identity:
            raise EvptError(
                f"{path}: the sweep there was of other inputs "
                f"({_differences(self.identity, theirs)} changed); it cannot be resumed: run "
                "without --resume to start again"
            )
        finished: dict[int, ChunkResult] = {}
        damaged = 0
        for key, checksum in recorded.items():
            index = int(key)
            chunk = self._read(index)
            if chunk is None or chunk.checksum() != checksum or chunk.index != index:
                damaged += 1
                continue
            finished[index] = chunk
            self.checksums[index] = checksum
        if damaged:
            on_notice(
                f"{self.folder}: {damaged} finished chunk(s) damaged or missing: evaluated again"
            )
        return finished

    def _read(self, index: int) -> ChunkResult | None:
        path = self.folder / f"chunk-{index:06d}.npz"
        if not path.is_file() or path.is_symlink():
            return None
        try:
            with np.load(path, allow_pickle=False) as data:
                return ChunkResult.from_arrays({k: data[k] for k in data.files})
        except (OSError, ValueError, KeyError):
            return None

    def add(self, chunk: ChunkResult) -> None:
        """Record a finished chunk: its file, then the journal naming it."""
        buffer = io.BytesIO()
        np.savez(buffer, **chunk.arrays())  # type: ignore[arg-type]
        path = self.folder / f"chunk-{chunk.index:06d}.npz"
        self.admit(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        files.write_bytes(path, buffer.getvalue())
        self.checksums[chunk.index] = chunk.checksum()
        self._save()

    def _save(self) -> None:
        path = self.folder / JOURNAL_FILE
        self.admit(path)
        data = {
            "format": JOURNAL_FORMAT,
            "identity": self.identity,
            "chunks": {str(i): c for i, c in sorted(self.checksums.items())},
        }
        files.write_text(path, json.dumps(data, indent=1))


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
