"""The runs of a study stepped in lockstep: each generation, the designs of one case's
topologies are evaluated in one engine call, and every run's front and history are bit for bit
the ones it makes alone."""

import numpy as np
import pandas as pd
import pytest

from evpowertrain.model.design import DesignBatch
from evpowertrain.optimisation import lockstep
from evpowertrain.optimisation.objectives import metrics
from evpowertrain.optimisation.problem import SizingProblem
from evpowertrain.optimisation.run import optimise_topology, problem_for, run_optimisations
from evpowertrain.optimisation.study import load_study

STUDY = """
name = "lockstep"
topologies = ["SM-SA", "DM-DA", "IWM-SA", "IWM-DA"]
objectives = ["energy", "accel", "cost"]
seed = 5
[[constraints]]
metric = "range"
min = 175.0
[[cases]]
name = "unladen"
[[cases]]
name = "heavy"
payload_kg = 395.0
[algorithm]
population = 12
generations = 4
"""


@pytest.fixture(scope="module")
def four(tmp_path_factory):
    """A small study of the four topologies and two cases."""
    path = tmp_path_factory.mktemp("lockstep") / "s.toml"
    path.write_text(STUDY)
    return load_study(path)


def test_lockstep_runs_are_the_runs_made_one_at_a_time(four, tmp_path, monkeypatch):
    calls = {"together": 0, "alone": 0}
    together, alone = lockstep.metrics, SizingProblem.metrics

    def count_together(*args, **kwargs):
        calls["together"] += 1
        return together(*args, **kwargs)

    def count_alone(self, x):
        calls["alone"] += 1
        return alone(self, x)

    monkeypatch.setattr(lockstep, "metrics", count_together)
    monkeypatch.setattr(SizingProblem, "metrics", count_alone)
    fronts, history, _ = run_optimisations(four, tmp_path / "all")
    # one engine call per case and generation, none per run
    assert calls == {"together": 2 * 4, "alone": 0}
    for case in ("unladen", "heavy"):
        for topo in four.topologies:
            run = optimise_topology(four, topo, case)
            mine = (fronts["case"] == case) & (fronts["topology"] == topo)
            assert len(run.pareto) > 0
            pd.testing.assert_frame_equal(
                run.pareto, fronts[mine].reset_index(drop=True), check_exact=True
            )
            rows = history[(history["case"] == case) & (history["topology"] == topo)]
            pd.testing.assert_frame_equal(
                run.history, rows.reset_index(drop=True), check_exact=True
            )
    assert calls["alone"] == 2 * 4 * 4  # the runs made alone evaluate their own


def test_one_batch_of_mixed_topologies_gives_each_design_its_own_metrics(four):
    """The engine computes each design on its own: the metrics of concatenated batches of
    every topology are the concatenation of each batch's, to the bit."""
    rng = np.random.default_rng(7)
    case = four.cases[1]
    problems = [problem_for(four, case, topo) for topo in four.topologies]
    xs = [
        rng.uniform(p.xl, p.xu, size=(n, p.n_var))
        for p, n in zip(problems, (5, 9, 1, 33), strict=True)
    ]
    batches = [p.space.to_batch(x) for p, x in zip(problems, xs, strict=True)]
    p0 = problems[0]
    joined = metrics(
        p0.vehicle, DesignBatch.concatenate(batches), p0.energy_cycle, p0.range_cycle, p0.follow
    )
    start = 0
    for p, x in zip(problems, xs, strict=True):
        own = p.metrics(x)
        assert set(own) == set(joined)
        for key, values in own.items():
            np.testing.assert_array_equal(joined[key][start : start + len(x)], values, key)
        start += len(x)
    assert start == len(DesignBatch.concatenate(batches))


def test_supplied_metrics_are_used_only_for_the_rows_they_belong_to(problem):
    x = np.array([[60.0, 24.0], [90.0, 30.0]])
    own = problem.evaluate(x, return_as_dictionary=True)
    wrong = {k: v + 1.0 for k, v in problem.metrics(x).items()}
    problem.supply(x[::-1], wrong)  # other rows: not used, and not kept for later
    again = problem.evaluate(x, return_as_dictionary=True)
    np.testing.assert_array_equal(again["F"], own["F"])
    problem.supply(x, wrong)  # these rows: used once
    used = problem.evaluate(x, return_as_dictionary=True)
    assert not np.array_equal(used["F"], own["F"])
    np.testing.assert_array_equal(problem.evaluate(x, return_as_dictionary=True)["F"], own["F"])


def test_runs_group_by_the_vehicle_and_cycles_they_share(four, tmp_path):
    from evpowertrain.optimisation.run import _start

    runs = []
    for case in four.cases:
        vehicle = four.vehicle_for(case)
        runs += [_start(four, case, t, None, False, None, vehicle) for t in four.topologies]
    assert lockstep.engine_groups(runs) == [[0, 1, 2, 3], [4, 5, 6, 7]]
    apart = [_start(four, four.cases[0], t, None, False, None) for t in ("SM-SA", "IWM-SA")]
    assert lockstep.engine_groups(apart) == [[0], [1]]  # each its own vehicle object


def test_concatenating_no_batch_is_refused():
    from evpowertrain.errors import EvptError

    with pytest.raises(EvptError, match="at least one batch"):
        DesignBatch.concatenate([])


def test_cases_on_a_local_cluster_give_the_fronts_and_progress_of_one_process(four, tmp_path):
    from evpowertrain.parallel import Place, open_executor

    seen = {1: [], 2: []}
    results = {}
    for workers in (1, 2):
        with open_executor(Place(workers=workers)) as executor:
            assert executor.distributed == (workers == 2)
            results[workers] = run_optimisations(
                four,
                tmp_path / f"p{workers}",
                on_generation=lambda case, topo, p, n=workers: seen[n].append(
                    (case, topo, p.generation, p.hypervolume)
                ),
                executor=executor,
            )
    (fronts1, history1, none1), (fronts2, history2, none2) = results[1], results[2]
    pd.testing.assert_frame_equal(fronts1, fronts2, check_exact=True)
    pd.testing.assert_frame_equal(history1, history2, check_exact=True)
    assert none1 == none2
    # every run's every generation is reported, in each run's own order
    assert sorted(seen[1]) == sorted(seen[2]) and len(seen[2]) == 2 * 4 * 4
    # the workers' checkpoints, written here from what they sent, are the same bytes
    names = sorted(f.name for f in (tmp_path / "p1" / "checkpoints").iterdir())
    assert names and sorted(f.name for f in (tmp_path / "p2" / "checkpoints").iterdir()) == names
    for name in names:
        one, two = (tmp_path / p / "checkpoints" / name for p in ("p1", "p2"))
        assert one.read_bytes() == two.read_bytes()


def test_a_study_splits_its_cases_topologies_to_keep_a_cluster_busy(four):
    from evpowertrain.optimisation.run import task_groups

    topos = list(four.topologies)
    assert task_groups(four, 1) == [(c.name, topos) for c in four.cases]
    assert task_groups(four, 2) == [(c.name, topos) for c in four.cases]
    assert task_groups(four, 4) == [
        (c.name, part) for c in four.cases for part in (topos[:2], topos[2:])
    ]
    assert task_groups(four, 64) == [(c.name, [t]) for c in four.cases for t in topos]


def test_a_raise_in_the_callers_progress_callback_is_raised_to_the_caller(four, tmp_path):
    def stop(case, topo, progress):  # called here, from the workers' reports
        raise RuntimeError(f"stopped at {case} {topo}")

    from evpowertrain.parallel import Place, open_executor

    with open_executor(Place(workers=2)) as executor, pytest.raises(RuntimeError, match="stopped"):
        run_optimisations(four, tmp_path / "out", on_generation=stop, executor=executor)
