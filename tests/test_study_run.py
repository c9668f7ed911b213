"""A whole study from the command line on a small budget: every file it promises, a report
made again from the saved results, and `evpt sweep` against the run's front."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from evpowertrain.optimisation.run import front_table, objective_matrix
from evpowertrain.optimisation.study import load_study
from evpowertrain.workflow import report_from

SMALL = """
name = "small"
topologies = ["SM-SA", "IWM-SA"]
objectives = ["energy", "accel", "cost"]
seed = 2
[[constraints]]
metric = "range"
min = 175.0
[[cases]]
name = "unladen"
[[cases]]
name = "heavy"
payload_kg = 200.0
[algorithm]
population = 16
generations = 4
[[optima]]
name = "quickest_cheap"
minimise = "accel"
constraints = [{ metric = "cost", max = 9000.0 }]
[sweep]
topologies = ["IWM-SA"]
points = 6
"""


def _evpt(*args):
    code = "from evpowertrain.cli import main; main()"
    return subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=600
    )


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("study")
    (folder / "small.toml").write_text(SMALL)
    done = _evpt("optimise", str(folder / "small.toml"), "--out", str(folder / "out"))
    assert done.returncode == 0, done.stderr
    return folder


def test_a_study_writes_what_it_promises(run):
    out = run / "out"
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


def test_the_report_is_made_again_from_saved_results(run):
    out = run / "out"
    before = (out / "report.md").read_text()
    (out / "report.md").unlink()
    (out / "quickest_cheap.csv").unlink()
    report_from(out)
    after = (out / "report.md").read_text()
    assert after.rstrip() == before.split("Run time")[0].rstrip()
    assert (out / "quickest_cheap.csv").is_file()


def test_front_rows_are_the_designs_they_name(run):
    """fronts.csv's design variables, evaluated again, give its metrics."""
    study = load_study(run / "small.toml")
    fronts = pd.read_csv(run / "out" / "fronts.csv")
    rows = fronts[(fronts["case"] == "heavy") & (fronts["topology"] == "IWM-SA")]
    space = study.space("IWM-SA")
    again = front_table(study, study.case("heavy"), space, rows[list(space.names)].to_numpy())
    np.testing.assert_allclose(
        objective_matrix(study, again), objective_matrix(study, rows), rtol=1e-8
    )


def test_evpt_sweep_compares_with_the_run(run):
    out = run / "out"
    done = _evpt(
        "sweep", str(run / "small.toml"), "--topology", "iwm-sa", "--points", "5",
        "--resolution", "front_kw=20", "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "hypervolume: optimiser" in done.stdout
    table = pd.read_csv(out / "sweep_front.csv")
    assert set(np.round(table["front_kw"], 6)) <= {10.0, 30.0, 50.0, 70.0, 90.0, 110.0, 125.0}
    bad = _evpt("sweep", str(run / "small.toml"), "--topology", "DM-DA", "--out", str(out))
    assert bad.returncode == 2
    assert bad.stderr.startswith("error: --topology = 'DM-DA' is not allowed")


def test_evpt_report_refuses_a_folder_without_results(tmp_path):
    done = _evpt("report", str(tmp_path))
    assert done.returncode == 2
    assert "written by evpt optimise" in done.stderr


def test_evpt_report_refuses_half_written_results(run, tmp_path):
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(run / "out", broken, ignore=shutil.ignore_patterns("*.png", "*.svg"))
    (broken / "study.json").write_text((broken / "study.json").read_text()[:40])
    done = _evpt("report", str(broken))
    assert done.returncode == 2 and "cannot read its results" in done.stderr
    assert "Traceback" not in done.stderr
    (broken / "study.json").write_text((run / "out" / "study.json").read_text())
    (broken / "fronts.csv").write_text("")
    done = _evpt("report", str(broken))
    assert done.returncode == 2 and "Traceback" not in done.stderr
