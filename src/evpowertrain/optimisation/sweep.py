"""The dense reference search: every design of a full-factorial grid over a design space, and
how close the optimiser's front comes to the grid's.

`grid_axes` spaces each variable's values (a number of points from lower to upper bound, or a
step in the variable's unit); `grid_batches` walks the grid in batches of rows without holding
it whole; `sweep` evaluates every row with the problem's vectorised evaluation and keeps the
non-dominated feasible designs; `compare` puts two fronts' hypervolumes on one normalisation.
The same inputs give the same result, rows in the same order.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from evpowertrain.errors import EvptError, invalid
from evpowertrain.optimisation.design_space import DesignSpace
from evpowertrain.optimisation.pareto import closest, hypervolume, merge, normalisation
from evpowertrain.optimisation.problem import SizingProblem

MAX_GRID = 50_000_000  # designs; at ~0.6 ms each, about eight hours on one core
BATCH = 20_000  # rows evaluated at once (about 13 s of engine time)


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
) -> list[np.ndarray]:
    """The values of each variable of `space`, in order: `points` evenly spaced values from the
    lower to the upper bound inclusive, or, for a variable named in `resolution`, values a step
    apart (in the variable's unit: kW, kWh, cells; ratio has none) from the lower bound, with
    the upper bound always included. Whole-number variables (cells) get whole numbers."""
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
        if count > MAX_GRID:
            raise _too_large(count, space, f"{v.name} alone has {count:,} values")
        axes.append(_axis(v.lower, v.upper, v.integer, step, count))
    size = grid_size(axes)
    if size > MAX_GRID:
        shape = " x ".join(f"{n} {len(a)}" for n, a in zip(space.names, axes, strict=True))
        raise _too_large(size, space, shape)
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


def _too_large(size: int, space: DesignSpace, detail: str) -> EvptError:
    return invalid(
        "grid size",
        size,
        f"at most {MAX_GRID:,} designs ({space.topology.name}: {detail}); "
        "use fewer points or a coarser resolution",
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


def sweep(
    problem: SizingProblem,
    points: int | None = None,
    resolution: dict[str, float] | None = None,
    batch_size: int = BATCH,
    on_batch: Callable[[int, int], None] | None = None,
) -> SweepResult:
    """Evaluate every design of the grid of `problem.space` (see `grid_axes`) and return the
    non-dominated feasible ones (all constraint values <= 0). `on_batch(done, total)` is
    called after each batch with the designs evaluated so far and in all."""
    axes = grid_axes(problem.space, points, resolution)
    total = grid_size(axes)
    front_x = np.zeros((0, problem.n_var))
    front_f = np.zeros((0, problem.n_obj))
    evaluated = feasible = 0
    closest_x = closest_g = None
    for x in grid_batches(axes, batch_size):
        m = problem.metrics(x)
        f, g = problem.objective_values(m), problem.constraint_values(m)
        ok = np.all(g <= 0.0, axis=1)
        evaluated += len(x)
        feasible += int(ok.sum())
        if ok.any():
            front_x, front_f = merge(front_x, front_f, x[ok], f[ok])
        elif feasible == 0:
            closest_x, closest_g = closest(closest_x, closest_g, x, g)
        if on_batch:
            on_batch(evaluated, total)
    if feasible:
        closest_x = closest_g = None
    return SweepResult(front_x, front_f, tuple(axes), evaluated, feasible, closest_x, closest_g)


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
