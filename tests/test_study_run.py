"""A whole study from the command line on a small budget: every file it promises, a report
made again from the saved results, and `evpt sweep` (`workflow.sweep_study`) against the run's
front. The commands run in-process: typer's CliRunner, or `cli.run` for the error path."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from evpowertrain.cli import app, run
from evpowertrain.errors import EvptError
from evpowertrain.optimisation.run import front_table, objective_matrix
from evpowertrain.optimisation.study import load_study
from evpowertrain.workflow import plan_sweep, report_from, sweep_study

SMALL = """
name = "small"
topologies = ["SM-SA", "IWM-SA"]
objectives = ["energy", "accel", "cost"]
seed = 1
[[constraints]]
metric = "range"
min = 175.0
[[cases]]
name = "unladen"
[[cases]]
name = "heavy"
payload_kg = 200.0
[algorithm]
population = 12
generations = 3
[[optima]]
name = "quickest_cheap"
minimise = "accel"
constraints = [{ metric = "cost", max = 9000.0 }]
[sweep]
topologies = ["IWM-SA"]
points = 6
"""


@pytest.fixture(scope="module")
def study_run(tmp_path_factory):
    """The small study optimised by `evpt optimise`, its algorithm and seed set on the command
    line (population 16, 4 generations, seed 2)."""
    folder = tmp_path_factory.mktemp("study")
    (folder / "small.toml").write_text(SMALL)
    done = CliRunner().invoke(app, [
        "optimise", str(folder / "small.toml"), "--out", str(folder / "out"),
        "--population", "16", "--generations", "4", "--seed", "2",
    ])  # fmt: skip
    assert done.exit_code == 0, done.output
    assert "finished in" in done.stdout and "fronts.csv" in done.stdout
    return folder


def test_the_command_line_sets_the_algorithm_and_seed(study_run):
    saved = json.loads((study_run / "out" / "study.json").read_text())
    assert saved["algorithm"] == {"population": 16, "generations": 4, "checkpoint_every": 10}
    assert saved["seed"] == 2


def test_a_study_writes_what_it_promises(study_run):
    out = study_run / "out"
    for name in (
        "fronts.csv",
        "hypervolume.csv",
        "study.json",
        "sweep_front.csv",
        "sweep_check.csv",
        "quickest_cheap.csv",
        "guidelines.csv",
        "energy_vs_accel_unladen.png",
        "cost_vs_energy_heavy.svg",
        "hypervolume.png",
        "report.md",
    ):
        assert (out / name).is_file(), name
    fronts = pd.read_csv(out / "fronts.csv")
    assert set(fronts["case"]) == {"unladen", "heavy"}
    assert set(fronts["topology"]) == {"SM-SA", "IWM-SA"}
    assert fronts["feasible"].all()
    assert (fronts["range_nedc_km"] >= 175.0).all()
    assert (fronts.loc[fronts["case"] == "heavy", "payload_kg"] == 200.0).all()
    sweep = pd.read_csv(out / "sweep_front.csv")
    assert list(sweep.columns) == list(fronts.columns)
    history = pd.read_csv(out / "hypervolume.csv")
    assert len(history) == 2 * 2 * 4
    assert not (out / "conclusions.csv").exists()  # the paper's checks are for its study only
    report = (out / "report.md").read_text()
    assert "quickest_cheap.csv" in report and "energy_vs_accel_unladen.png" in report


def test_the_report_is_made_again_from_saved_results(study_run):
    out = study_run / "out"
    before = (out / "report.md").read_text()
    (out / "report.md").unlink()
    (out / "quickest_cheap.csv").unlink()
    report_from(out)
    after = (out / "report.md").read_text()
    assert after.rstrip() == before.split("Run time")[0].rstrip()
    assert (out / "quickest_cheap.csv").is_file()


def test_front_rows_are_the_designs_they_name(study_run):
    """fronts.csv's design variables, evaluated again, give its metrics."""
    study = load_study(study_run / "small.toml")
    fronts = pd.read_csv(study_run / "out" / "fronts.csv")
    rows = fronts[(fronts["case"] == "heavy") & (fronts["topology"] == "IWM-SA")]
    space = study.space("IWM-SA")
    again = front_table(study, study.case("heavy"), space, rows[list(space.names)].to_numpy())
    np.testing.assert_allclose(
        objective_matrix(study, again), objective_matrix(study, rows), rtol=1e-8
    )


def test_evpt_sweep_compares_with_the_run(study_run, capsys):
    out = study_run / "out"
    done = CliRunner().invoke(app, [
        "sweep", str(study_run / "small.toml"), "--topology", "iwm-sa", "--points", "5",
        "--resolution", "front_kw=20", "--out", str(out),
    ])  # fmt: skip
    assert done.exit_code == 0, done.output
    assert "hypervolume: optimiser" in done.stdout
    table = pd.read_csv(out / "sweep_front.csv")
    assert set(np.round(table["front_kw"], 6)) <= {10.0, 30.0, 50.0, 70.0, 90.0, 110.0, 125.0}
    status = run(["sweep", str(study_run / "small.toml"), "--topology", "DM-DA", "--out", str(out)])
    assert status == 2
    assert capsys.readouterr().err.startswith("error: --topology = 'DM-DA' is not allowed")


def test_evpt_report_refuses_a_folder_without_results(tmp_path, capsys):
    assert run(["report", str(tmp_path)]) == 2
    assert "written by evpt optimise" in capsys.readouterr().err


def test_evpt_report_refuses_half_written_results(study_run, tmp_path, capsys):
    broken = tmp_path / "broken"
    shutil.copytree(study_run / "out", broken, ignore=shutil.ignore_patterns("*.png", "*.svg"))
    (broken / "study.json").write_text((broken / "study.json").read_text()[:40])
    assert run(["report", str(broken)]) == 2  # a traceback would be raised, not returned
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "cannot read its results" in err
    (broken / "study.json").write_text((study_run / "out" / "study.json").read_text())
    (broken / "fronts.csv").write_text("")
    assert run(["report", str(broken)]) == 2
    assert capsys.readouterr().err.startswith("error: results folder")


def test_sweep_study_keeps_other_rows_and_compares_with_the_front(study_run, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(study_run / "out", out, ignore=shutil.ignore_patterns("*.png", "*.svg"))
    before = pd.read_csv(out / "sweep_front.csv")
    study = load_study(study_run / "small.toml")
    plan = plan_sweep(study, "sm-sa", case="heavy", points=3, out=out)
    assert (plan.topology, plan.case.name, plan.designs) == ("SM-SA", "heavy", 27)
    batches = []
    outcome = sweep_study(plan, on_batch=lambda done, total: batches.append((done, total)))
    assert batches[-1] == (27, 27) and outcome.result.evaluated == 27
    after = pd.read_csv(outcome.path)
    assert outcome.path == out / "sweep_front.csv"
    mine = (after["case"] == "heavy") & (after["topology"] == "SM-SA")
    assert mine.sum() == len(outcome.front) == len(outcome.result.x) > 0
    pd.testing.assert_frame_equal(after[~mine].reset_index(drop=True), before)
    assert outcome.no_feasible is None
    hv = outcome.hypervolume
    assert hv is not None and hv.sweep > 0
    assert hv.difference == pytest.approx((hv.optimiser - hv.sweep) / hv.sweep)


def test_sweep_study_names_the_closest_design_when_none_is_feasible(study_run, tmp_path):
    study = load_study(study_run / "small.toml")
    study = study.with_changes(constraints=[{"metric": "range", "min": 5000.0}])
    outcome = sweep_study(plan_sweep(study, "IWM-SA", points=3, out=tmp_path))
    assert outcome.result.feasible == 0 and len(outcome.front) == 0
    assert outcome.no_feasible.startswith("no feasible design on the grid; the closest (front_kw=")
    assert "range>=5000 by" in outcome.no_feasible
    assert outcome.hypervolume is None  # no fronts.csv here, and nothing to compare
    assert len(pd.read_csv(tmp_path / "sweep_front.csv")) == 0


def test_a_sweep_is_checked_before_it_runs(study_run, tmp_path, study):
    small = load_study(study_run / "small.toml")
    with pytest.raises(EvptError, match=r"^topology = 'DM-DA' is not allowed: one of the study"):
        plan_sweep(small, "DM-DA", points=3)
    (tmp_path / "file").write_text("")
    with pytest.raises(EvptError, match=r"^out = .* is not allowed: a folder \(this is a file\)"):
        plan_sweep(small, "IWM-SA", points=3, out=tmp_path / "file")
    with pytest.raises(EvptError, match=r"^case = 'laden' is not allowed"):
        plan_sweep(small, "IWM-SA", case="laden", points=3)
    # The grid is sized as the sweep will run it: with the paper study's battery resolution.
    with pytest.raises(EvptError, match=r"front_ratio 1000 x battery_kwh 201\)"):
        plan_sweep(study, "SM-SA", points=1000)


def test_an_unreadable_sweep_front_fails_before_the_grid_runs(study_run, tmp_path):
    plan = plan_sweep(load_study(study_run / "small.toml"), "IWM-SA", points=3, out=tmp_path)
    sweep_study(plan)
    (tmp_path / "sweep_front.csv").write_text("")  # damaged after the sweep wrote it
    batches = []
    with pytest.raises(EvptError, match=r"sweep_front.csv: cannot read it as a results table"):
        sweep_study(plan, on_batch=lambda done, total: batches.append(done))
    assert batches == [] and (tmp_path / "sweep_front.csv").read_text() == ""
