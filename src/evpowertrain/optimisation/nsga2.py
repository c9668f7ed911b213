"""NSGA-II over a sizing problem, with a checkpoint every generation.

`optimise` runs pymoo's NSGA-II generation by generation. After each one it merges the
generation's feasible designs into the front (the non-dominated set of every feasible design
evaluated so far, so no good design is lost when the population moves on), records the
hypervolume, and writes a checkpoint: the algorithm (with its random generator), the front and
the history, pickled to a temporary file and renamed over the last one, so a process killed at
any moment (even SIGKILL) leaves a whole checkpoint at most one generation old. The same seed
gives the same front; resuming from a checkpoint continues the same random stream.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.termination import get_termination

from evpowertrain.errors import EvptError
from evpowertrain.files import atomic_path
from evpowertrain.optimisation.pareto import closest, hypervolume, merge, normalisation
from evpowertrain.optimisation.problem import SizingProblem, WholeCells

CHECKPOINT_FORMAT = "evpowertrain.checkpoint/1"


@dataclass
class Progress:
    """What one generation did: shown on the progress bar and saved as the history."""

    generation: int
    generations: int
    evaluations: int
    feasible_share: float
    front_size: int
    hypervolume: float


@dataclass
class RunState:
    """Everything a resumed run needs (pickled in the checkpoint)."""

    fingerprint: str
    algorithm: NSGA2
    front_x: np.ndarray
    front_f: np.ndarray
    ideal: np.ndarray | None
    nadir: np.ndarray | None
    history: list[Progress] = field(default_factory=list)
    closest_x: np.ndarray | None = None
    closest_g: np.ndarray | None = None
    format: str = CHECKPOINT_FORMAT


@dataclass(frozen=True)
class Result:
    """Front designs `x` and their minimised objectives `f`; the history per generation; and,
    for a run with no feasible design, the design closest to feasibility and its constraint
    values (`closest_x`, `closest_g`, labels in the problem's `constraint_labels`)."""

    x: np.ndarray
    f: np.ndarray
    history: list[Progress]
    ideal: np.ndarray | None
    nadir: np.ndarray | None
    closest_x: np.ndarray | None
    closest_g: np.ndarray | None


def optimise(
    problem: SizingProblem,
    population: int,
    generations: int,
    seed: int,
    *,
    checkpoint: Path | None = None,
    resume: bool = False,
    fingerprint: str = "",
    ideal: np.ndarray | None = None,
    nadir: np.ndarray | None = None,
    on_generation: Callable[[Progress], None] | None = None,
) -> Result:
    """Run NSGA-II and return the front. With `resume` and an existing `checkpoint`, carry on
    from it (its `fingerprint` must match: the same study, topology and case)."""
    state = (
        _load(checkpoint, fingerprint) if resume and checkpoint and checkpoint.exists() else None
    )
    if state is None:
        integer = problem.space.integer
        algorithm = NSGA2(
            pop_size=population,
            repair=WholeCells(integer) if integer.any() else None,
            eliminate_duplicates=True,
        )
        algorithm.setup(problem, termination=get_termination("n_gen", generations), seed=seed)
        n = problem.n_var
        state = RunState(
            fingerprint, algorithm, np.zeros((0, n)), np.zeros((0, problem.n_obj)), ideal, nadir
        )
    else:
        state.algorithm.problem = problem  # the same problem, rebuilt by the caller
    algorithm = state.algorithm
    if on_generation and state.history:
        on_generation(state.history[-1])
    while algorithm.has_next():
        algorithm.next()
        _absorb(state, algorithm.off)
        g = int(algorithm.n_iter) - 1
        progress = Progress(
            generation=g,
            generations=generations,
            evaluations=int(algorithm.evaluator.n_eval),
            feasible_share=float(np.mean(_feasible(algorithm.off.get("G")))),
            front_size=len(state.front_f),
            hypervolume=(
                hypervolume(state.front_f, state.ideal, state.nadir)
                if state.ideal is not None and state.nadir is not None
                else 0.0
            ),
        )
        state.history.append(progress)
        algorithm.off = None  # absorbed; a resumed run makes its own next offspring
        if checkpoint:
            _save(checkpoint, state)
        if on_generation:
            on_generation(progress)
    return Result(
        state.front_x,
        state.front_f,
        state.history,
        state.ideal,
        state.nadir,
        state.closest_x,
        state.closest_g,
    )


def _absorb(state: RunState, pop) -> None:
    """Merge a generation's feasible designs into the front; track the closest infeasible."""
    x, f, g = pop.get("X"), pop.get("F"), pop.get("G")
    feasible = _feasible(g)
    if not feasible.any():
        state.closest_x, state.closest_g = closest(state.closest_x, state.closest_g, x, g)
        return
    if state.ideal is None:
        state.ideal, state.nadir = normalisation(f[feasible])
    state.front_x, state.front_f = merge(state.front_x, state.front_f, x[feasible], f[feasible])


def _feasible(g: np.ndarray) -> np.ndarray:
    """Rows of constraint values that meet every constraint (g <= 0)."""
    return np.asarray((g <= 0.0).all(axis=1))


def _save(path: Path, state: RunState) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        pickle.dump(state, fh, protocol=pickle.HIGHEST_PROTOCOL)


def check_checkpoint(path: Path, fingerprint: str) -> None:
    """Raise the error `optimise(resume=True)` would, if `path` exists and does not match."""
    if path.exists():
        _load(path, fingerprint)


def _load(path: Path, fingerprint: str) -> RunState:
    try:
        with open(path, "rb") as fh:
            state = pickle.load(fh)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError) as exc:
        raise EvptError(
            f"checkpoint {path} cannot be read ({exc.__class__.__name__}); "
            "delete it or run without --resume"
        ) from None
    if getattr(state, "format", None) != CHECKPOINT_FORMAT or state.fingerprint != fingerprint:
        raise EvptError(
            f"checkpoint {path} was written by a different study or settings; "
            "delete it or run without --resume"
        )
    return state
