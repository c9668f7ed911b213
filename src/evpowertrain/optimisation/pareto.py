"""Pareto fronts: the non-dominated set of minimised objective rows and its hypervolume.

Both come from pymoo (non-dominated sorting; hypervolume through moocore). The hypervolume is
taken on objectives normalised to ideal = 0 and nadir = 1, with the reference point at 1.1 in
each, so fronts of different runs (optimiser, sweep, resumed run) compare on one scale.
"""

from __future__ import annotations

import numpy as np
from pymoo.indicators.hv import HV
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

REFERENCE = 1.1


def non_dominated(f: np.ndarray) -> np.ndarray:
    """Indices of the rows of `f` (n, m; minimised) that no other row dominates, in row
    order. Rows that tie exactly are all kept."""
    f = np.asarray(f, dtype=float)
    if f.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    idx = NonDominatedSorting().do(f, only_non_dominated_front=True)
    return np.sort(np.asarray(idx, dtype=np.int64))


def merge(
    front_x: np.ndarray, front_f: np.ndarray, x: np.ndarray, f: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The non-dominated set of a front (designs `front_x`, minimised objectives `front_f`) and
    new designs `x`, `f`: a design given twice counts once; rows sorted by design."""
    xs, first = np.unique(np.vstack([front_x, x]), axis=0, return_index=True)
    fs = np.vstack([front_f, f])[first]
    keep = non_dominated(fs)
    return xs[keep], fs[keep]


def closest(
    best_x: np.ndarray | None, best_g: np.ndarray | None, x: np.ndarray, g: np.ndarray
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Of a design so far closest to feasibility (`best_x`, its constraint values `best_g`, or
    None) and rows `x`, `g`, the one with the least summed positive violation (a NaN counts as
    infinite); on a tie the earlier one."""
    cv = np.maximum(g, 0.0).sum(axis=1)
    cv = np.where(np.isnan(cv), np.inf, cv)
    i = int(np.argmin(cv))
    previous = np.inf if best_g is None else float(np.maximum(best_g, 0.0).sum())
    previous = np.inf if np.isnan(previous) else previous  # (a NaN counts as infinite)
    if best_x is None or cv[i] < previous:
        return x[i].copy(), g[i].copy()
    return best_x, best_g


def normalisation(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ideal, nadir) of rows `f`; a dimension with no spread gets a unit span."""
    ideal, nadir = f.min(axis=0), f.max(axis=0)
    span = nadir - ideal
    nadir = np.where(span > 0, nadir, ideal + np.maximum(np.abs(ideal), 1.0))
    return ideal, nadir


def hypervolume(f: np.ndarray, ideal: np.ndarray, nadir: np.ndarray) -> float:
    """Hypervolume of rows `f` normalised by (ideal, nadir), reference point 1.1; rows beyond
    the reference point add nothing. 0 for an empty front."""
    f = np.asarray(f, dtype=float)
    if f.shape[0] == 0:
        return 0.0
    ideal, nadir = np.asarray(ideal, float), np.asarray(nadir, float)
    if not (nadir > ideal).all():
        raise ValueError(f"hypervolume needs nadir > ideal in every objective: {ideal}, {nadir}")
    scaled = (f - ideal) / (nadir - ideal)
    inside = np.all(scaled < REFERENCE, axis=1)
    if not inside.any():
        return 0.0
    indicator = HV(ref_point=np.full(f.shape[1], REFERENCE))
    return float(indicator(scaled[inside]))
