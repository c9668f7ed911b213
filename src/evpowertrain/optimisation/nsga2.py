"""NSGA-II over a sizing problem, with a checkpoint every N generations.

`optimise` runs pymoo's NSGA-II generation by generation (a `Run`, which `lockstep` also
steps several of together). After each one it merges the generation's feasible designs into
the front (the non-dominated set of every feasible design evaluated so far, so no good design
is lost when the population moves on), records the hypervolume, and, after every
`checkpoint_every` generations and after the last, writes a checkpoint (`checkpoint.write`:
data only, checksummed, written to a temporary file and renamed over the last one), so a
process killed at any moment (even SIGKILL) leaves a whole checkpoint at most
`checkpoint_every` generations old. A resumed run sets NSGA-II up as
a fresh one does, then restores the population, the generation counter, the front and the
random generator's state from the checkpoint: it continues the same random stream, so its
front is the uninterrupted run's, bit for bit. A checkpoint is used only after its values are
checked (`checkpoint.read`) and its front, population and closest infeasible design are
evaluated again (`check_checkpoint`): the engine computes each design on its own, so they must
give the stored objectives and constraint values bit for bit.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.individual import calc_cv
from pymoo.core.population import Population
from pymoo.termination import get_termination

from evpowertrain.optimisation import checkpoint as saved
from evpowertrain.optimisation.pareto import closest, hypervolume, merge, normalisation
from evpowertrain.optimisation.problem import SizingProblem, WholeCells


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
    """What a run keeps beside the algorithm (saved with it in the checkpoint)."""

    fingerprint: str
    front_x: np.ndarray
    front_f: np.ndarray
    ideal: np.ndarray | None
    nadir: np.ndarray | None
    history: list[Progress] = field(default_factory=list)
    closest_x: np.ndarray | None = None
    closest_g: np.ndarray | None = None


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
    checkpoint_every: int = 1,
    resume: bool = False,
    fingerprint: str = "",
    ideal: np.ndarray | None = None,
    nadir: np.ndarray | None = None,
    on_generation: Callable[[Progress], None] | None = None,
) -> Result:
    """Run NSGA-II and return the front. With `checkpoint`, write it after every
    `checkpoint_every` generations and after the last; with `resume` and an existing
    `checkpoint`, carry on from it (its `fingerprint` must match: the same study, topology and
    case)."""
    run = Run(
        problem,
        population,
        generations,
        seed,
        checkpoint=checkpoint,
        checkpoint_every=checkpoint_every,
        resume=resume,
        fingerprint=fingerprint,
        ideal=ideal,
        nadir=nadir,
        on_generation=on_generation,
    )
    while not run.done:
        infills = run.ask()
        run.evaluate(infills)
        run.tell(infills)
    return run.result()


class Run:
    """One NSGA-II run stepped from outside, a generation at a time: `ask` for the designs
    of its next generation, evaluate them (`evaluate`, or with other runs' designs in one
    engine call: `SizingProblem.supply`), then `tell` the run. `ask`, `evaluate`, `tell` is
    what pymoo's `Algorithm.next` does; `tell` then merges the front, records the history
    and writes the checkpoint when one is due (every `checkpoint_every` generations and the
    last)."""

    def __init__(
        self,
        problem: SizingProblem,
        population: int,
        generations: int,
        seed: int,
        *,
        checkpoint: Path | None = None,
        checkpoint_every: int = 1,
        resume: bool = False,
        fingerprint: str = "",
        ideal: np.ndarray | None = None,
        nadir: np.ndarray | None = None,
        on_generation: Callable[[Progress], None] | None = None,
        restored: saved.Checkpoint | None = None,
        write_checkpoint: Callable[[Path, saved.Checkpoint], None] = saved.write,
    ):
        if type(checkpoint_every) is not int or checkpoint_every < 1:
            raise ValueError(f"checkpoint_every = {checkpoint_every!r}: a whole number >= 1")
        self.problem = problem
        self.generations = generations
        self.checkpoint, self.checkpoint_every = checkpoint, checkpoint_every
        self.on_generation = on_generation
        self.write_checkpoint = write_checkpoint  # (a worker's sends it to the client)
        integer = problem.space.integer
        self.algorithm = NSGA2(
            pop_size=population,
            repair=WholeCells(integer) if integer.any() else None,
            eliminate_duplicates=True,
        )
        self.algorithm.setup(problem, termination=get_termination("n_gen", generations), seed=seed)
        if resume and checkpoint and (restored is not None or checkpoint.exists()):
            if restored is None:  # else checked already, by `check_checkpoint`
                restored = _read(
                    checkpoint, fingerprint, problem, population, generations, ideal, nadir
                )
            self.state = _restore(self.algorithm, restored)
        else:
            n, m = problem.n_var, problem.n_obj
            self.state = RunState(fingerprint, np.zeros((0, n)), np.zeros((0, m)), ideal, nadir)
        if on_generation and self.state.history:
            on_generation(self.state.history[-1])

    @property
    def done(self) -> bool:
        """Whether the run has made all its generations."""
        return not self.algorithm.has_next()

    def ask(self) -> Population:
        """The designs of the next generation, not yet evaluated."""
        infills = self.algorithm.ask()
        if infills is None:  # NSGA-II always asks; an algorithm that does not is not ours
            raise ValueError("the algorithm asked for no designs to evaluate")
        return infills

    def evaluate(self, infills: Population) -> None:
        """Evaluate `infills` as pymoo's evaluator does (counting the evaluations)."""
        self.algorithm.evaluator.eval(self.problem, infills, algorithm=self.algorithm)

    def tell(self, infills: Population) -> Progress:
        """Give the run its evaluated `infills`: survival, the front, the history, the
        checkpoint when due, and `on_generation`. Returns the generation's progress."""
        algorithm, state = self.algorithm, self.state
        algorithm.tell(infills=infills)
        _absorb(state, algorithm.off)
        g = int(algorithm.n_iter) - 1
        progress = Progress(
            generation=g,
            generations=self.generations,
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
        if self.checkpoint and (g % self.checkpoint_every == 0 or self.done):
            self.write_checkpoint(self.checkpoint, _checkpoint(state, algorithm))
        if self.on_generation:
            self.on_generation(progress)
        return progress

    def result(self) -> Result:
        """The run's front, history and closest infeasible design so far."""
        state = self.state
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


def check_checkpoint(
    path: Path,
    fingerprint: str,
    problem: SizingProblem,
    population: int,
    generations: int,
    ideal: np.ndarray | None = None,
    nadir: np.ndarray | None = None,
) -> saved.Checkpoint | None:
    """The checkpoint in `path` checked as `optimise(resume=True)` checks it, for a `Run` to
    resume from (`restored`); None if there is none; the error the run would raise if it does
    not match (the run `fingerprint` of `problem` with `population` designs, `generations`
    and the study's hypervolume scale `ideal`, `nadir`, None where the run takes its own)."""
    if path.exists() or path.is_symlink():
        return _read(path, fingerprint, problem, population, generations, ideal, nadir)
    return None


def _read(
    path: Path,
    fingerprint: str,
    problem: SizingProblem,
    population: int,
    generations: int,
    ideal: np.ndarray | None,
    nadir: np.ndarray | None,
) -> saved.Checkpoint:
    space = problem.space
    expected = saved.Expected(
        n_obj=problem.n_obj,
        n_constr=problem.n_ieq_constr,
        population=population,
        generations=generations,
        names=space.names,
        lower=space.lower,
        upper=space.upper,
        integer=space.integer,
        ideal=None if ideal is None else np.asarray(ideal, dtype=float),
        nadir=None if nadir is None else np.asarray(nadir, dtype=float),
    )
    restored = saved.read(path, fingerprint, expected)
    _check_evaluated(path, restored, problem)
    return restored


def _check_evaluated(path: Path, c: saved.Checkpoint, problem: SizingProblem) -> None:
    """Evaluate the checkpoint's front, population and closest infeasible design again, in
    one engine call, as pymoo's evaluator does (`Problem.evaluate`, and the violation by
    pymoo's own `calc_cv`), and refuse it unless they give the stored
    objectives, constraint values and violations bit for bit (the engine computes each design
    on its own, whatever else the batch holds) and every front design is feasible: a file
    edited and checksummed again is a forgery the checksum cannot see."""
    parts = {"front": c.front_x, "population": c.pop_x}
    stored: dict[str, dict[str, np.ndarray]] = {
        "front": {"objectives": c.front_f},
        "population": {"objectives": c.pop_f, "constraint values": c.pop_g, "violation": c.pop_cv},
    }
    if c.closest_x is not None and c.closest_g is not None:
        parts["closest"] = c.closest_x[None, :]
        stored["closest"] = {"constraint values": c.closest_g[None, :]}
    x_all = np.vstack(list(parts.values()))
    f, g = problem.evaluate(x_all, return_values_of=["F", "G"])
    cv = calc_cv(G=g, H=np.zeros((len(x_all), 0)))[:, None]  # as pymoo's individuals take it
    start = 0
    for part, x in parts.items():
        rows = slice(start, start + len(x))
        start += len(x)
        again = {"objectives": f[rows], "constraint values": g[rows], "violation": cv[rows]}
        for what, values in stored[part].items():
            differ = np.flatnonzero(~_same(values, again[what]))
            if differ.size:
                k = int(differ[0])
                raise saved.refused(
                    path,
                    f"{part} design {k} ({_design(problem, x[k])}) has {what} "
                    f"{_values(values[k])} stored and {_values(again[what][k])} evaluated again",
                )
    infeasible = np.flatnonzero(~_feasible(g[: len(c.front_x)]))
    if infeasible.size:
        k = int(infeasible[0])
        raise saved.refused(
            path, f"front design {k} ({_design(problem, c.front_x[k])}) is infeasible"
        )


def _same(stored: np.ndarray, again: np.ndarray) -> np.ndarray:
    """Rows of `stored` equal to `again`'s, bit for bit (NaN where both are NaN)."""
    equal = (stored == again) | (np.isnan(stored) & np.isnan(again))
    return equal.all(axis=1)  # rows of (n, m) arrays


def _design(problem: SizingProblem, x: np.ndarray) -> str:
    return ", ".join(f"{n}={v:.6g}" for n, v in zip(problem.space.names, x, strict=True))


def _values(row: np.ndarray) -> str:
    return "[" + ", ".join(repr(float(v)) for v in np.ravel(row)) + "]"


def _checkpoint(state: RunState, algorithm: NSGA2) -> saved.Checkpoint:
    """The checkpoint of a run after its generation `algorithm.n_iter - 1`."""
    pop = algorithm.pop
    x, f, g, cv = pop.get("X", "F", "G", "CV")
    rank, crowding, born = pop.get("rank", "crowding", "n_gen", to_numpy=False)
    if [r is None for r in rank] != [c is None for c in crowding]:
        raise ValueError("pymoo left a rank without a crowding distance, or one without the other")
    return saved.Checkpoint(
        fingerprint=state.fingerprint,
        generation=len(state.history),
        pop_x=x,
        pop_f=f,
        pop_g=g,
        pop_cv=cv,
        pop_rank=np.array([-1 if r is None else r for r in rank]),  # unranked: infeasible
        pop_crowding=np.array([np.nan if c is None else c for c in crowding], dtype=float),
        pop_born=born,
        front_x=state.front_x,
        front_f=state.front_f,
        ideal=state.ideal,
        nadir=state.nadir,
        closest_x=state.closest_x,
        closest_g=state.closest_g,
        history={k: np.array([getattr(p, k) for p in state.history]) for k in _HISTORY},
        rng_state=algorithm.random_state.bit_generator.state,
    )


_HISTORY = tuple(f.name for f in fields(Progress))


def _restore(algorithm: NSGA2, c: saved.Checkpoint) -> RunState:
    """Put the algorithm (set up as for a fresh run) where the checkpointed run was after its
    generation `c.generation`: its survivors as pymoo made them (with the rank and crowding
    the next tournament reads), the evaluation and generation counters, the termination's
    progress and the random generator's state. Returns the rest of the run's state."""
    n = len(c.pop_x)
    pop = Population.new(
        X=c.pop_x,
        F=c.pop_f,
        G=c.pop_g,
        H=np.zeros((n, 0)),
        CV=c.pop_cv,
        rank=[None if r < 0 else int(r) for r in c.pop_rank],
        crowding=[None if r < 0 else v for r, v in zip(c.pop_rank, c.pop_crowding, strict=True)],
        n_gen=[int(b) for b in c.pop_born],
        n_iter=[int(b) for b in c.pop_born],
    )
    for individual in pop:
        individual.evaluated = {"F", "G", "H"}
    history = [
        Progress(**{k: v.item() for k, v in zip(_HISTORY, row, strict=True)})
        for row in zip(*(c.history[k] for k in _HISTORY), strict=True)
    ]
    algorithm.start_time = time.time()
    algorithm.pop = pop
    algorithm.is_initialized = True
    algorithm.evaluator.n_eval = history[-1].evaluations
    algorithm.n_iter = c.generation  # as at the end of that generation's _post_advance:
    algorithm._set_optimum()
    algorithm.termination.update(algorithm)
    algorithm.n_iter = c.generation + 1
    algorithm.random_state.bit_generator.state = c.rng_state
    return RunState(
        c.fingerprint, c.front_x, c.front_f, c.ideal, c.nadir, history, c.closest_x, c.closest_g
    )
