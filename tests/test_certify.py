"""Certifying fronts against ever finer grids (optimisation/certify.py), on a small IWM-SA
design space of the paper study: in this process, in seconds."""

import numpy as np
import pandas as pd
import pytest

from evpowertrain.errors import EvptError
from evpowertrain.optimisation.certify import (
    CHECK_COLUMNS,
    Ladder,
    _extrapolated,
    certify,
    refine,
    within_band,
)
from evpowertrain.optimisation.pareto import hypervolume
from evpowertrain.optimisation.run import front_table, hv_scale, problem_for
from evpowertrain.optimisation.study import load_study
from evpowertrain.optimisation.sweep import sweep
from evpowertrain.parallel import open_executor, place

BOX = {"front_kw": (30.0, 80.0), "battery_kwh": (20.0, 30.0)}
POINTS = {"IWM-SA": {"front_kw": 5, "battery_kwh": 5}}


def _iwm_sa_only(base, **changes):
    """`base` on IWM-SA alone, unladen (its sweep section cut to match)."""
    sweep = {"topologies": ["IWM-SA"], "points": {"IWM-SA": 10}, "cases": ["unladen"]}
    return base.with_changes(
        topologies=["IWM-SA"], cases=[base.cases[0].model_dump()], sweep=sweep, **changes
    )


@pytest.fixture(scope="module")
def small():
    """The paper study on IWM-SA alone, unladen, over a small box around its front."""
    return _iwm_sa_only(load_study("paper"), bounds={"IWM-SA": BOX})


@pytest.fixture(scope="module")
def fronts(small):
    """An 'optimiser' front: the feasible front of a coarse 4 x 4 grid of the box."""
    case = small.cases[0]
    problem = problem_for(small, case, "IWM-SA")
    result = sweep(problem, 4)
    assert len(result.x)
    return front_table(small, case, problem.space, result.x)


@pytest.fixture(scope="module")
def executor():
    with open_executor(place(workers=1)) as ex:
        yield ex


def _run(small, fronts, executor, **options):
    options = {"levels": 3, "points": POINTS, **options}
    return certify(small, fronts, executor, **options)


def test_check_table_has_a_row_per_level_and_the_columns(small, fronts, executor):
    front, check = _run(small, fronts, executor)
    assert list(check.columns) == list(CHECK_COLUMNS)
    assert check["level"].tolist() == [0, 1, 2]
    assert check["finest"].tolist() == [False, False, True]
    assert check["grid_error"].isna().tolist() == [True, False, False]
    assert (check["evaluated"] > 0).all() and check["evaluated_total"].is_monotonic_increasing
    assert check["grid"][0] == "front_kw 5 (12.5 kW); battery_kwh 5 (2.5 kWh)"
    assert len(front) == check["sweep_front_size"].iloc[-1]
    assert set(front["topology"]) == {"IWM-SA"} and front["feasible"].all()
    # The finest row's verdict is the signed difference against it.
    last = check.iloc[-1]
    assert last["within_0_5pct_of_finest"] == (last["difference"] >= -0.005)
    assert not check["within_0_5pct_of_finest"].iloc[:-1].any()


@pytest.mark.parametrize("uniform_limit", [0, 10**6])  # refined, uniform
def test_refinement_never_lowers_the_hypervolume(small, fronts, executor, uniform_limit):
    _, check = _run(small, fronts, executor, levels=4, uniform_limit=uniform_limit)
    assert set(check["method"]) == {"refined" if uniform_limit == 0 else "uniform"}
    hv = check["hv_reference"].to_numpy()
    assert np.all(np.diff(hv) >= 0) and hv[0] > 0
    assert (check["grid_error"].iloc[1:] >= 0).all()


def test_refined_front_lies_between_the_coarse_and_a_fine_uniform_grid(small, fronts, executor):
    """Refining near the front evaluates a subset of the finest level's grid: its front's
    hypervolume is at least level 0's and at most that whole grid's (here equal to it, so
    nothing near the front is missed), and at most a still finer grid's."""
    _, refined = _run(small, fronts, executor, uniform_limit=0)
    _, uniform = _run(small, fronts, executor, uniform_limit=10**6)
    assert refined["evaluated_total"].iloc[-1] < uniform["evaluated_total"].iloc[-1]
    hv_r, hv_u = refined["hv_reference"].to_numpy(), uniform["hv_reference"].to_numpy()
    assert hv_r[0] == hv_u[0]  # level 0 is uniform in both
    assert np.all(hv_r <= hv_u + 1e-12)
    assert hv_r[-1] == pytest.approx(hv_u[-1], rel=1e-3)
    problem = problem_for(small, small.cases[0], "IWM-SA")
    fine = sweep(problem, 41)  # steps a quarter of level 2's
    ideal, nadir = hv_scale(small)
    assert hv_r[-1] <= hypervolume(fine.f, ideal, nadir) + 1e-12


def test_the_same_whatever_the_chunking(small, fronts, executor):
    front_a, check_a = _run(small, fronts, executor, uniform_limit=0)
    front_b, check_b = _run(small, fronts, executor, uniform_limit=0, chunk_rows=7)
    pd.testing.assert_frame_equal(front_a, front_b)
    pd.testing.assert_frame_equal(check_a.drop(columns="seconds"), check_b.drop(columns="seconds"))


def test_a_band_refines_more_designs_and_finds_at_least_as_much(small, fronts, executor):
    _, plain = _run(small, fronts, executor, uniform_limit=0)
    _, banded = _run(small, fronts, executor, uniform_limit=0, band=0.02)
    assert banded["evaluated_total"].iloc[-1] >= plain["evaluated_total"].iloc[-1]
    assert banded["hv_reference"].iloc[-1] >= plain["hv_reference"].iloc[-1] - 1e-12


def test_whole_number_variables_stay_whole(executor):
    study = _iwm_sa_only(
        load_study("paper"), battery="cells", bounds={"IWM-SA": {"front_kw": (30.0, 80.0)}}
    )
    space = study.space("IWM-SA")
    lo, hi = space.variables[-1].lower, space.variables[-1].upper
    problem = problem_for(study, study.cases[0], "IWM-SA")
    ladder = Ladder(space, (4, 6), 4)  # the cells' step falls below one cell
    for level in range(4):
        cells = ladder.axes(level)[1]
        assert np.all(cells == np.round(cells)) and cells[0] >= lo and cells[-1] <= hi
    levels = refine(problem, executor, ladder, method="refined")
    for step in levels:
        assert len(step.x) and np.all(step.x[:, 1] == np.round(step.x[:, 1]))
    hv = [hypervolume(s.f, *hv_scale(study)) for s in levels]
    assert np.all(np.diff(hv) >= 0)
    empty = pd.DataFrame(columns=["case", "topology"])
    front, check = certify(study, empty, executor, levels=3, points={"IWM-SA": {"cells": 6}})
    assert (front["cells"] == np.round(front["cells"])).all()
    assert check["hv_front"].isna().all() and not check["within_0_5pct_of_finest"].any()


@pytest.mark.parametrize(
    ("options", "words"),
    [
        ({"levels": 1}, ["levels = 1", ">= 2"]),
        ({"levels": True}, ["levels = true"]),
        ({"levels": 2.5}, ["levels = 2.5", "whole number"]),
        ({"levels": 9}, ["levels = 9", "at most 8"]),
        ({"levels": {"IWM-SA": 0}}, ["levels.IWM-SA = 0"]),
        ({"band": -0.1}, ["band = -0.1", "0 <= band < 1"]),
        ({"chunk_rows": 0}, ["chunk_rows = 0", ">= 1"]),
        ({"points": {"IWM-SA": {"front_kw": 1}}}, ["points.front_kw = 1", ">= 2"]),
        ({"points": {"IWM-SA": {"rear_kw": 5}}}, ["points = 'rear_kw'", "front_kw, battery_kwh"]),
        ({"topologies": ["SM-SA"]}, ["topologies = 'SM-SA'", "IWM-SA"]),
    ],
)
def test_bad_options_are_one_line(small, fronts, executor, options, words):
    with pytest.raises(EvptError) as err:
        certify(small, fronts, executor, **{"levels": 2, **options})
    message = str(err.value)
    assert "\n" not in message
    for word in words:
        assert word in message


def test_within_band_and_the_extrapolated_error():
    front = np.array([[1.0, 2.0], [2.0, 1.0]])
    f = np.array([[1.05, 2.05], [1.5, 2.5], [3.0, 3.0], [0.5, 0.5]])
    # Within 0.1 of a front point in both objectives, or not dominated at all.
    assert within_band(f, front, np.array([0.1, 0.1])).tolist() == [True, False, False, True]
    assert within_band(f, front, np.array([0.6, 0.6])).tolist() == [True, True, False, True]
    assert within_band(f, front, np.array([0.0, 0.0])).tolist() == [False, False, False, True]
    assert _extrapolated([np.nan, 0.04, 0.02]) == pytest.approx(0.02)  # r = 1/2
    assert np.isnan(_extrapolated([np.nan, 0.02, 0.04]))  # not shrinking
    assert np.isnan(_extrapolated([np.nan, 0.02]))


def test_the_study_command_certifies_every_case_and_topology(tmp_path, capsys, monkeypatch):
    """`evpt optimise STUDY --certify`: sweep_check.csv has a row per case, topology and level
    (the refinement sequence), sweep_front.csv the finest fronts, and the report shows them."""
    from forgery import tiny_study

    from evpowertrain.cli import run
    from evpowertrain.optimisation import certify as certify_module

    monkeypatch.setattr(certify_module, "LEVELS_BY_TOPOLOGY", {"SM-SA": 2, "IWM-SA": 3})
    monkeypatch.setattr(
        certify_module,
        "START_POINTS_BY_TOPOLOGY",
        {"SM-SA": {"front_kw": 4, "front_ratio": 4, "battery_kwh": 4}, "IWM-SA": {}},
    )
    monkeypatch.setattr(certify_module, "START_POINTS", {"front_kw": 5, "battery_kwh": 5})
    study = tiny_study(tmp_path)
    out = tmp_path / "out"
    status = run(["optimise", str(study), "--out", str(out), "--certify", "--workers", "1"])
    _, err = capsys.readouterr()
    assert status == 0, err
    check = pd.read_csv(out / "sweep_check.csv")
    assert list(zip(check["topology"], check["level"], strict=True)) == [
        ("SM-SA", 0),
        ("SM-SA", 1),
        ("IWM-SA", 0),
        ("IWM-SA", 1),
        ("IWM-SA", 2),
    ]
    assert check.groupby("topology")["finest"].sum().to_dict() == {"IWM-SA": 1, "SM-SA": 1}
    finest = check[check["finest"]]
    converged = finest["grid_error"] < 0.001
    assert list(finest["certified"]) == list(finest["within_0_5pct_of_finest"] & converged)
    assert not check.loc[~check["finest"], "certified"].any()
    front = pd.read_parquet(out / "certify_front.parquet")
    assert set(front["topology"]) == {"SM-SA", "IWM-SA"}
    assert not (out / "sweep_front.csv").exists()  # the study has no [sweep]
    report = (out / "report.md").read_text()
    assert "| case | topology | level | method |" in report
