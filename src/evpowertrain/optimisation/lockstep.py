"""Several NSGA-II runs stepped together, generation by generation.

Each round, every run that is not done is asked for its next generation's designs; the
designs of the runs that share a vehicle and cycles (the topologies of one payload case) are
evaluated in one engine call, which is parallel over designs, so one batch of 400 keeps both
cores busier than four batches of 100; then each run is told its own. Every run keeps its own
algorithm and random stream, and the engine computes each design on its own, so a run's front
is the one it makes alone (`nsga2.optimise`), bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence

from evpowertrain.model.design import DesignBatch
from evpowertrain.optimisation.nsga2 import Run
from evpowertrain.optimisation.objectives import metrics


def run_together(runs: Sequence[Run]) -> None:
    """Step `runs` to their ends, evaluating each round's designs of runs that share the
    vehicle and cycles (the same objects) in one engine call."""
    while live := [run for run in runs if not run.done]:
        asked = [run.ask() for run in live]
        for members in engine_groups(live):
            supply_together([live[i] for i in members], [asked[i] for i in members])
        for run, infills in zip(live, asked, strict=True):
            run.evaluate(infills)
            run.tell(infills)


def engine_groups(runs: Sequence[Run]) -> list[list[int]]:
    """Indices of `runs` grouped by what one engine call needs to share: the vehicle and the
    energy, range and follow cycles (compared by identity), in their first run's order."""
    groups: dict[tuple[int, ...], list[int]] = {}
    for i, run in enumerate(runs):
        p = run.problem
        key = (id(p.vehicle), id(p.energy_cycle), id(p.range_cycle), *map(id, p.follow))
        groups.setdefault(key, []).append(i)
    return list(groups.values())


def supply_together(runs: Sequence[Run], asked: Sequence) -> None:
    """Compute the metrics of the designs `asked` of `runs` (which share vehicle and cycles)
    in one call, and give each run's problem its own rows (`SizingProblem.supply`)."""
    xs = [infills.get("X") for infills in asked]
    batch = DesignBatch.concatenate(
        [run.problem.space.to_batch(x) for run, x in zip(runs, xs, strict=True)]
    )
    first = runs[0].problem
    m = metrics(first.vehicle, batch, first.energy_cycle, first.range_cycle, first.follow)
    start = 0
    for run, x in zip(runs, xs, strict=True):
        end = start + len(x)
        run.problem.supply(x, {k: v[start:end] for k, v in m.items()})
        start = end
