"""The dense reference search: every design of a full-factorial grid over a design space, and
how close the optimiser's front comes to the grid's.

`grid_axes` spaces each variable's values (a number of points from lower to upper bound, or a
step in the variable's unit); `grid_batches` walks the grid in batches of rows without holding
it whole; `sweep` evaluates every row with the problem's vectorised evaluation and keeps the
non-dominated feasible designs; `compare` puts two fronts' hypervolumes on one normalisation.
The same inputs give the same result, rows in the same order.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from evpowertrain.errors import EvptError, invalid
from evpowertrain.optimisation.design_space import DesignSpace
from evpowertrain.optimisation.pareto import closest, hypervolume, merge, normalisation
from evpowertrain.optimisation.problem import SizingProblem
from evpowertrain.parallel import Executor

MAX_GRID = 50_000_000  # designs a run on this machine accepts (about an hour on 2 cores)
BATCH = 20_000  # rows evaluated at once
CHUNK = 100_000  # rows of a task of a sweep in chunks (seconds of one core's work)
MAX_AXIS = 10_000_000  # values of one variable (any grid: its axis is built whole)
MAX_CLUSTER_GRID = 100_000_000_000  # designs of any grid (days on a 64-core cluster)


@dataclass(frozen=True)
class SweepResult:
    """The grid's non-dominated feasible designs `x` (rows, sorted) and their minimised
    objectives `f`; the grid `axes`; designs `evaluated` and `feasible`; and, when none is
    feasible, the design closest to feasibility (least summed positive constraint value) and
    its constraint values (`closest_x`, `closest_g`, labels in the problem's
    `constraint_labels`), as in `optimise.Result`."""

    x: np.ndarray
    f: np.ndarray
    axes: tuple[np.ndarray, ...]
    evaluated: int
    feasible: int
    closest_x: np.ndarray | None = None
    closest_g: np.ndarray | None = None


def grid_axes(
    space: DesignSpace,
    points: int | None = None,
    resolution: dict[str, float] | None = None,
    limit: int | None = MAX_GRID,
) -> list[np.ndarray]:
    """The values of each variable of `space`, in order: `points` evenly spaced values from the
    lower to the upper bound inclusive, or, for a variable named in `resolution`, values a step
    apart (in the variable's unit: kW, kWh, cells; ratio has none) from the lower bound, with
    the upper bound always included. Whole-number variables (cells) get whole numbers. A grid
    of more than `limit` designs (None: no limit) is refused."""
    resolution = dict(resolution or {})
    for name, given in resolution.items():
        if name not in space.names:
            raise invalid("resolution", name, f"a design variable: {', '.join(space.names)}")
        if isinstance(given, bool) or not isinstance(given, int | float | np.number):
            raise invalid(f"resolution.{name}", given, "a step above 0")
        if not (math.isfinite(given) and given > 0):
            raise invalid(f"resolution.{name}", given, "a step above 0")
    by_points = [n for n in space.names if n not in resolution]
    points_each = 0  # values of each variable without a resolution
    if by_points:
        if points is None:
            raise invalid(
                "points", None, f"a whole number >= 2 for {', '.join(by_points)} (no resolution)"
            )
        if isinstance(points, bool) or not isinstance(points, int | np.integer) or points < 2:
            raise invalid("points", points, "a whole number >= 2")
        points_each = int(points)
    axes = []
    for v in space.variables:
        step = float(resolution[v.name]) if v.name in resolution else None
        count = points_each if step is None else math.floor((v.upper - v.lower) / step) + 2
        if count > MAX_AXIS:
            raise invalid(
                "grid size",
                count,
                f"at most {MAX_AXIS:,} values of one variable ({space.topology.name}: "
                f"{v.name} alone has {count:,}); use fewer points or a coarser resolution",
            )
        if limit is not None and count > limit:
            raise _too_large(count, space, f"{v.name} alone has {count:,} values", limit)
        axes.append(_axis(v.lower, v.upper, v.integer, step, count))
    size = grid_size(axes)
    ceiling = MAX_CLUSTER_GRID if limit is None else limit
    if size > ceiling:
        shape = " x ".join(f"{n} {len(a)}" for n, a in zip(space.names, axes, strict=True))
        raise _too_large(size, space, shape, ceiling)
    return axes


def _axis(lower: float, upper: float, integer: bool, step: float | None, count: int) -> np.ndarray:
    values: np.ndarray
    if step is None:
        values = np.linspace(lower, upper, count)
    else:
        values = lower + step * np.arange(count - 1)
        # Values within a millionth of a step of the upper bound are the upper bound.
        values = np.append(values[values < upper - 1e-6 * step], upper)
    if not integer:
        return values
    lo, hi = math.ceil(lower), math.floor(upper)
    if lo > hi:
        raise invalid("bounds", [lower, upper], "a range holding a whole number")
    return np.unique(np.clip(np.round(values), lo, hi))


def _too_large(size: int, space: DesignSpace, detail: str, limit: int) -> EvptError:
    where = (
        "on any cluster"
        if limit == MAX_CLUSTER_GRID
        else "on this machine; or run it on a Dask cluster (--scheduler)"
    )
    return invalid(
        "grid size",
        size,
        f"at most {limit:,} designs ({space.topology.name}: {detail}); use fewer points or a "
        f"coarser resolution {where}",
    )


def grid_size(axes: Sequence[np.ndarray]) -> int:
    """Designs in the full-factorial grid of `axes`."""
    return math.prod(len(a) for a in axes)


def grid_batches(axes: Sequence[np.ndarray], batch_size: int = BATCH) -> Iterator[np.ndarray]:
    """The grid of `axes` as (rows, variables) arrays of at most `batch_size` rows, in
    `itertools.product` order (the last variable fastest); only one batch is held at a time."""
    if isinstance(batch_size, bool) or not isinstance(batch_size, int | np.integer):
        raise invalid("batch_size", batch_size, "a whole number >= 1")
    if batch_size < 1:
        raise invalid("batch_size", batch_size, "a whole number >= 1")
    shape = tuple(len(a) for a in axes)
    total = grid_size(axes)
    for start in range(0, total, batch_size):
        index = np.unravel_index(np.arange(start, min(start + batch_size, total)), shape)
        yield np.stack([a[i] for a, i in zip(axes, index, strict=True)], axis=1)


@dataclass(frozen=True)
class ChunkResult:
    """What one chunk of a grid (its rows `start` to `stop`, in `grid_batches` order) gave: its
    non-dominated feasible designs `x` and objectives `f` (rows sorted, as `merge` leaves them),
    designs `evaluated` and `feasible`, and, when none is feasible, its design closest to
    feasibility (`closest_x`, `closest_g`; the first of a tie). With `every` set, also every
    design's row, objectives and constraint values (`every_x`, `every_f`, `every_g`)."""

    index: int
    start: int
    stop: int
    x: np.ndarray
    f: np.ndarray
    evaluated: int
    feasible: int
    closest_x: np.ndarray | None = None
    closest_g: np.ndarray | None = None
    every_x: np.ndarray | None = None
    every_f: np.ndarray | None = None
    every_g: np.ndarray | None = None

    def arrays(self) -> dict[str, np.ndarray]:
        """The result as named arrays (the journal's file; `every_*` left out)."""
        out = {
            "bounds": np.array([self.index, self.start, self.stop, self.evaluated, self.feasible]),
            "x": self.x,
            "f": self.f,
        }
        if self.closest_x is not None and self.closest_g is not None:
            out.update(closest_x=self.closest_x, closest_g=self.closest_g)
        return out

    @classmethod
    def from_arrays(cls, a: dict[str, np.ndarray]) -> ChunkResult:
        index, start, stop, evaluated, feasible = (int(v) for v in a["bounds"])
        return cls(
            index,
            start,
            stop,
            np.asarray(a["x"], dtype=float),
            np.asarray(a["f"], dtype=float),
            evaluated,
            feasible,
            a.get("closest_x"),
            a.get("closest_g"),
        )

    def checksum(self) -> str:
        """SHA-256 of the result's arrays (shape, type and bytes of each, in name order)."""
        digest = hashlib.sha256()
        for name, value in sorted(self.arrays().items()):
            value = np.ascontiguousarray(value)
            digest.update(f"{name}:{value.dtype.str}:{value.shape};".encode())
            digest.update(value.tobytes())
        return digest.hexdigest()


def _check_rows(field: str, value: object) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise invalid(field, value, "a whole number >= 1")


def chunks(total: int, chunk_size: int) -> list[tuple[int, int, int]]:
    """(index, start, stop) of the chunks of a grid of `total` designs, `chunk_size` each."""
    _check_rows("chunk size", chunk_size)
    starts = range(0, total, int(chunk_size))
    return [(i, s, min(s + int(chunk_size), total)) for i, s in enumerate(starts)]


def grid_rows(axes: Sequence[np.ndarray], start: int, stop: int) -> np.ndarray:
    """Rows `start` to `stop` of the grid of `axes` (`grid_batches` order)."""
    shape = tuple(len(a) for a in axes)
    index = np.unravel_index(np.arange(start, stop), shape)
    return np.stack([a[i] for a, i in zip(axes, index, strict=True)], axis=1)


def evaluated(problem: SizingProblem, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Designs `x` evaluated: minimised objectives, constraint values and feasibility (every
    constraint value <= 0)."""
    m = problem.metrics(x)
    f, g = problem.objective_values(m), problem.constraint_values(m)
    return f, g, np.all(g <= 0.0, axis=1)


def evaluate_chunk(
    index: int,
    start: int,
    stop: int,
    problem: SizingProblem,
    axes: Sequence[np.ndarray],
    batch_size: int = BATCH,
    every: bool = False,
    on_batch: Callable[[int], None] | None = None,
) -> ChunkResult:
    """Evaluate rows `start` to `stop` of the grid of `axes` with `problem` (in batches of
    `batch_size`; `on_batch(designs)` after each): a `ChunkResult`, a pure function of its
    arguments (a sweep's task)."""
    front_x = np.zeros((0, problem.n_var))
    front_f = np.zeros((0, problem.n_obj))
    feasible = 0
    closest_x = closest_g = None
    every_x, every_f, every_g = [], [], []
    for s in range(start, stop, batch_size):
        x = grid_rows(axes, s, min(s + batch_size, stop))
        f, g, ok = evaluated(problem, x)
        feasible += int(ok.sum())
        if ok.any():
            front_x, front_f = merge(front_x, front_f, x[ok], f[ok])
        elif feasible == 0:
            closest_x, closest_g = closest(closest_x, closest_g, x, g)
        if every:
            every_x.append(x)
            every_f.append(f)
            every_g.append(g)
        if on_batch:
            on_batch(len(x))
    if feasible:
        closest_x = closest_g = None
    kept = (np.vstack(every_x), np.vstack(every_f), np.vstack(every_g)) if every else (None,) * 3
    return ChunkResult(
        index, start, stop, front_x, front_f, stop - start, feasible, closest_x, closest_g, *kept
    )


class FrontMerger:
    """The non-dominated feasible designs of chunk results taken in any order: the same result
    whatever the order (the front is a set, kept sorted by design; of the closest infeasible
    designs the least violating, on a tie the one earliest in the grid)."""

    def __init__(self, n_var: int, n_obj: int):
        self.x = np.zeros((0, n_var))
        self.f = np.zeros((0, n_obj))
        self.evaluated = self.feasible = 0
        self._closest: tuple[float, int, np.ndarray, np.ndarray] | None = None

    def add(self, chunk: ChunkResult) -> None:
        self.evaluated += chunk.evaluated
        self.feasible += chunk.feasible
        if len(chunk.x):
            self.x, self.f = merge(self.x, self.f, chunk.x, chunk.f)
        if chunk.closest_x is not None and chunk.closest_g is not None:
            cv = float(np.maximum(chunk.closest_g, 0.0).sum())
            cv = math.inf if math.isnan(cv) else cv
            mine = (cv, chunk.start, chunk.closest_x, chunk.closest_g)
            if self._closest is None or mine[:2] < self._closest[:2]:
                self._closest = mine

    def result(self, axes: Sequence[np.ndarray]) -> SweepResult:
        closest_x = closest_g = None
        if self.feasible == 0 and self._closest is not None:
            closest_x, closest_g = self._closest[2], self._closest[3]
        return SweepResult(
            self.x, self.f, tuple(axes), self.evaluated, self.feasible, closest_x, closest_g
        )


def sweep(
    problem: SizingProblem,
    points: int | None = None,
    resolution: dict[str, float] | None = None,
    batch_size: int = BATCH,
    on_batch: Callable[[int, int], None] | None = None,
) -> SweepResult:
    """Evaluate every design of the grid of `problem.space` (see `grid_axes`) in this process
    and return the non-dominated feasible ones (all constraint values <= 0). `on_batch(done,
    total)` is called after each batch with the designs evaluated so far and in all. For a
    sweep in chunks on a cluster, resumable and stored, see `workflow.sweep_study`."""
    axes = grid_axes(problem.space, points, resolution)
    total = grid_size(axes)
    _check_rows("batch_size", batch_size)
    done = [0]

    def step(designs: int) -> None:
        done[0] += designs
        if on_batch:
            on_batch(done[0], total)

    merged = FrontMerger(problem.n_var, problem.n_obj)
    merged.add(evaluate_chunk(0, 0, total, problem, axes, batch_size, on_batch=step))
    return merged.result(axes)


class ChunkSink(Protocol):
    """Where a chunked sweep's finished chunks go besides the front (a journal, a store)."""

    def add(self, chunk: ChunkResult) -> None: ...


def sweep_in_chunks(
    problem: SizingProblem,
    axes: Sequence[np.ndarray],
    executor: Executor,
    chunk_size: int = CHUNK,
    *,
    finished: dict[int, ChunkResult] | None = None,
    sinks: Sequence[ChunkSink] = (),
    every: bool = False,
    batch_size: int = BATCH,
    on_chunk: Callable[[ChunkResult, int, int], None] | None = None,
) -> SweepResult:
    """Every design of the grid of `axes`, in chunks of `chunk_size` rows, each a task of
    `executor` (`evaluate_chunk`); the chunks in `finished` (by index: a resumed sweep's) are
    not evaluated again. Each new chunk is handed to every sink (`every`: with all its rows)
    once it is done, and `on_chunk(chunk, designs_done, designs_total)` called. The client
    holds the front and a bounded number of chunks at a time, whatever the grid's size; the
    result is the same whatever the executor, chunk size and the order chunks finish in."""
    total = grid_size(axes)
    plan = chunks(total, chunk_size)
    _check_rows("batch_size", batch_size)
    finished = dict(finished or {})
    merged = FrontMerger(problem.n_var, problem.n_obj)
    done = 0
    for chunk in sorted(finished.values(), key=lambda c: c.index):
        merged.add(chunk)
        done += chunk.evaluated
    todo = [c for c in plan if c[0] not in finished]
    problem_arg = executor.share(problem)
    axes_arg = executor.share(tuple(np.asarray(a) for a in axes))
    for _, chunk in executor.imap(evaluate_chunk, todo, problem_arg, axes_arg, batch_size, every):
        for sink in sinks:
            sink.add(chunk)
        merged.add(chunk)
        done += chunk.evaluated
        if on_chunk:
            on_chunk(chunk, done, total)
    return merged.result(axes)


def compare(
    front_f: np.ndarray,
    reference_f: np.ndarray,
    ideal: np.ndarray | None = None,
    nadir: np.ndarray | None = None,
) -> dict:
    """Hypervolumes of `front_f` (e.g. the optimiser's) and `reference_f` (e.g. the sweep's),
    both minimised rows, on one normalisation: `ideal` and `nadir` if given (e.g. the study's,
    `study_run.hv_scale`), else those of the two fronts together (`front.normalisation`).

    Keys: `hv_front`, `hv_reference` (normalised, reference point 1.1 in every objective),
    `difference` ((hv_front - hv_reference) / hv_reference, a signed fraction: above 0 means
    the front is better than the reference; NaN if the reference has no hypervolume),
    `ideal`, `nadir`."""
    front_f = np.asarray(front_f, dtype=float)
    reference_f = np.asarray(reference_f, dtype=float)
    for name, f in (("front_f", front_f), ("reference_f", reference_f)):
        if f.ndim != 2:
            raise invalid(f"{name} shape", f.shape, "(rows, objectives)")
    if front_f.shape[1] != reference_f.shape[1]:
        raise invalid(
            "front_f shape", front_f.shape, f"{reference_f.shape[1]} objectives, as reference_f"
        )
    if (ideal is None) != (nadir is None):
        raise invalid("ideal, nadir", [ideal, nadir], "both given or neither")
    if ideal is None:
        union = np.vstack([front_f, reference_f])
        if len(union) == 0:
            raise invalid("front_f, reference_f", "two empty fronts", "give ideal and nadir")
        ideal, nadir = normalisation(union)
    ideal, nadir = np.asarray(ideal, dtype=float), np.asarray(nadir, dtype=float)
    if ideal.shape != (front_f.shape[1],) or nadir.shape != ideal.shape:
        raise invalid("ideal, nadir", [ideal, nadir], f"{front_f.shape[1]} values each")
    if not np.all(nadir > ideal):
        raise invalid("ideal, nadir", [ideal, nadir], "nadir above ideal in every objective")
    hv_front = hypervolume(front_f, ideal, nadir)
    hv_reference = hypervolume(reference_f, ideal, nadir)
    difference = (hv_front - hv_reference) / hv_reference if hv_reference > 0 else float("nan")
    return {
        "hv_front": hv_front,
        "hv_reference": hv_reference,
        "difference": difference,
        "ideal": ideal,
        "nadir": nadir,
    }
