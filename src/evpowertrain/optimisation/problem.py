"""The sizing problem for pymoo: one topology's design space, two or three objectives and the
constraints, evaluated for a whole population at once by the batch engine.

Constraints are pymoo's `g <= 0`, each with a magnitude (a relative excess, not a flag):
- follow: the largest relative excess over a machine, axle or battery limit on any cycle;
- accel: the share of the 0-100 km/h target speed the design cannot reach;
- each study constraint, as (limit - value) / |limit| for a minimum and (value - limit) / |limit|
  for a maximum (e.g. NEDC range >= 175 km).
Objectives are minimised (range, if one, is negated). A design that cannot complete a run has
no value there; its objectives are set to `PENALTY` so that pymoo ranks it by its constraints
only, which it does for every infeasible design.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pymoo.core.problem import Problem
from pymoo.core.repair import Repair

from evpowertrain.model.cycles import Cycle
from evpowertrain.model.vehicle import Vehicle
from evpowertrain.optimisation.design_space import DesignSpace
from evpowertrain.optimisation.objectives import METRICS, metrics

PENALTY = 1e9
FIXED_CONSTRAINTS = ("follow", "accel")


@dataclass(frozen=True)
class Bound:
    """A constraint on a metric: value >= min and/or value <= max."""

    metric: str
    min: float | None = None
    max: float | None = None

    def g(self, values: np.ndarray) -> list[np.ndarray]:
        """pymoo constraint values (<= 0 where met); NaN values count as violated by 1."""
        out = []
        if self.min is not None:
            out.append((self.min - values) / max(abs(self.min), 1e-12))
        if self.max is not None:
            out.append((values - self.max) / max(abs(self.max), 1e-12))
        return [np.where(np.isnan(g), 1.0, np.nan_to_num(g, posinf=1.0, neginf=-1.0)) for g in out]

    @property
    def labels(self) -> list[str]:
        out = [f"{self.metric}>={self.min:g}"] if self.min is not None else []
        return out + ([f"{self.metric}<={self.max:g}"] if self.max is not None else [])


class SizingProblem(Problem):
    """Minimise `objectives` over `space` for `vehicle`, subject to `limits` (pymoo, vectorised)."""

    def __init__(
        self,
        vehicle: Vehicle,
        space: DesignSpace,
        objectives: Sequence[str],
        limits: Sequence[Bound],
        energy_cycle: Cycle,
        range_cycle: Cycle,
        follow: Sequence[Cycle] = (),
    ):
        self.vehicle = vehicle
        self.space = space
        self.objectives = tuple(objectives)
        self.limits = tuple(limits)
        self.energy_cycle, self.range_cycle, self.follow = energy_cycle, range_cycle, tuple(follow)
        self.constraint_labels = (*FIXED_CONSTRAINTS, *(lb for b in self.limits for lb in b.labels))
        self._supplied: tuple[np.ndarray, dict[str, np.ndarray]] | None = None
        super().__init__(
            n_var=len(space.variables),
            n_obj=len(self.objectives),
            n_ieq_constr=len(self.constraint_labels),
            xl=space.lower,
            xu=space.upper,
        )

    def metrics(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """All metrics of the designs in rows `x` (see `objectives.metrics`)."""
        batch = self.space.to_batch(x)
        return metrics(self.vehicle, batch, self.energy_cycle, self.range_cycle, self.follow)

    def objective_values(self, m: dict[str, np.ndarray]) -> np.ndarray:
        """(n, n_obj) minimised objectives; `PENALTY` where a value is missing."""
        cols = [(-m[o] if METRICS[o].maximise else m[o]) for o in self.objectives]
        f = np.stack(cols, axis=1)
        return np.where(np.isfinite(f), f, PENALTY)

    def constraint_values(self, m: dict[str, np.ndarray]) -> np.ndarray:
        g = [m["follow_violation"], m["accel_shortfall"]]
        for b in self.limits:
            g.extend(b.g(m[b.metric]))
        return np.stack(g, axis=1)

    def supply(self, x: np.ndarray, m: dict[str, np.ndarray]) -> None:
        """Give the metrics `m` of the designs in rows `x`, computed elsewhere (with other
        runs' designs in one engine call): the next evaluation uses them if it is of exactly
        these rows, and computes its own otherwise."""
        self._supplied = (np.array(x, dtype=float), m)

    def _evaluate(self, x, out, *args, **kwargs):
        supplied, self._supplied = self._supplied, None
        if supplied is not None and np.array_equal(supplied[0], x):
            m = supplied[1]
        else:
            m = self.metrics(x)
        out["F"] = self.objective_values(m)
        out["G"] = self.constraint_values(m)


class WholeCells(Repair):
    """Rounds the whole-number variables (battery cells) of each candidate."""

    def __init__(self, integer: np.ndarray):
        super().__init__()
        self.integer = np.asarray(integer, dtype=bool)

    def _do(self, problem, X, **kwargs):
        X = np.array(X, dtype=float)
        X[:, self.integer] = np.round(X[:, self.integer])
        return X
