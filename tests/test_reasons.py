"""The result table's failure reasons (issue 11 item 4): built per failure code and step, the
same text as for one design, present where asked (the default, and every caller that shows
them) and not built at all where not asked (`reasons=False`, the optimiser)."""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import evpowertrain as evpt
from evpowertrain import engine, evaluation
from evpowertrain.optimisation import objectives

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
from throughput import design_batch  # noqa: E402


@pytest.fixture(scope="module")
def mixed(leaf):
    """A batch with feasible and infeasible designs of several kinds (SM-SA and DM-DA)."""
    return {p: design_batch(leaf, p, 300, seed=5) for p in ("SM-SA", "DM-DA")}


def _run(cycle, rows):
    """A made-up run over `cycle`: rows of (status, fail_step, fail_value, fail_limit)."""
    values = np.zeros((len(rows), len(engine.RESULT_COLUMNS)))
    values[:, engine.FAIL_VALUE] = [r[2] for r in rows]
    values[:, engine.FAIL_LIMIT] = [r[3] for r in rows]
    status = np.array([r[0] for r in rows], dtype=np.int64)
    fail_step = np.array([r[1] for r in rows], dtype=np.int64)
    return engine.CycleRun(cycle, values, status, fail_step)


def test_every_failure_code_has_its_text_with_values_and_place():
    cadc = evpt.load_cycle("cadc")
    k = 100
    t0, t1 = cadc.time_s[k], cadc.time_s[k + 1]
    v0, v1 = cadc.speed_mps[k] * 3.6, cadc.speed_mps[k + 1] * 3.6
    place = f"in the step t = {t0:g}-{t1:g} s ({v0:.1f}-{v1:.1f} km/h) of {cadc.name}"
    run = _run(
        cadc,
        [
            (engine.OK, -1, 0.0, 0.0),
            (engine.TORQUE, k, 301.25, 280.0),
            (engine.SPEED, k, 1200.0, 1099.0),
            (engine.BATTERY_POWER, k, 95_000.0, 80_500.0),
            (engine.DEPLETED, k, 0.01, 0.0),
            (engine.OVERCHARGED, k, 1.01, 1.0),
            (engine.AXLES_TORQUE, k, 3456.4, 3000.2),
            (engine.ADHESION, k, 7001.0, 6500.0),
            (engine.TORQUE, k, 290.04, 280.0),
        ],
    )
    rpm = 60.0 / (2.0 * np.pi)
    expected = [
        "",
        f"machine torque 301.2 N m needed, above its limit 280.0 N m, {place}",
        f"machine speed {1200 * rpm:.0f} rpm, above its limit {1099 * rpm:.0f} rpm, {place}",
        "battery power 95.0 kW needed, above the 80.5 kW the pack can give "
        f"(eq. 13 has no real root), {place}",
        f"battery empty (state of charge below 0) {place}",
        f"battery overcharged (state of charge above 1) {place}",
        f"wheel torque 3456 N m needed, above the 3000 N m both axles give, {place}",
        "tractive force 7001 N needed, above the 6500 N the driven axles can transmit "
        f"(tyre adhesion), {place}",
        f"machine torque 290.0 N m needed, above its limit 280.0 N m, {place}",
    ]
    assert list(evaluation.failure_reasons(run, np.arange(9))) == expected
    # A subset, out of order: each row is its own design's reason.
    rows = np.array([8, 0, 3, 1])
    assert list(evaluation.failure_reasons(run, rows)) == [expected[i] for i in rows]
    assert [evaluation.failure_reason(run, i) for i in range(9)] == expected


def test_battery_power_in_kw_as_the_one_design_text_had_it():
    # 350 W / 1000 is 0.35 exactly enough to print 0.3; 350 W * 0.001 prints 0.4.
    cadc = evpt.load_cycle("cadc")
    run = _run(cadc, [(engine.BATTERY_POWER, 3, 350.0, 350.0)])
    assert evaluation.failure_reasons(run, np.array([0]))[0].startswith(
        "battery power 0.3 kW needed, above the 0.3 kW"
    )


def test_places_follow_each_designs_own_failing_step():
    cadc = evpt.load_cycle("cadc")
    steps = [5, 900, 5, 1700, 900]
    run = _run(cadc, [(engine.TORQUE, k, 300.0, 200.0) for k in steps])
    reasons = evaluation.failure_reasons(run, np.arange(len(steps)))
    for reason, k in zip(reasons, steps, strict=True):
        assert f"t = {cadc.time_s[k]:g}-{cadc.time_s[k + 1]:g} s" in reason


def test_reasons_join_the_runs_with_semicolons():
    parts = [np.array(p, dtype=object) for p in (["a", "", "", "d"], ["", "b", "", "e"])]
    third = np.array(["c1", "c2", "", ""], dtype=object)
    assert list(evaluation.join_reasons(*parts, third)) == ["a; c1", "b; c2", "", "d; e"]


def test_table_reasons_match_the_one_design_path(leaf, mixed):
    cadc, nedc = evpt.load_cycle("cadc"), evpt.load_cycle("nedc")
    for batch in mixed.values():
        table = evpt.evaluate(leaf, batch, cadc, nedc)
        infeasible = ~table["feasible"].to_numpy()
        assert 0 < infeasible.sum() < len(table)  # both kinds in the batch
        inputs = evaluation.engine_inputs(leaf, batch)
        main, ranged = engine.run_cycle(inputs, cadc), engine.run_cycle(inputs, nedc)
        _, status, reached = engine.accel_time(inputs)
        for i, reason in enumerate(table["infeasible_reason"]):
            parts = (
                evaluation.failure_reason(main, i),
                evaluation.failure_reason(ranged, i),
                evaluation.accel_reason(int(status[i]), float(reached[i]), leaf),
            )
            want = "; ".join(p for p in parts if p) if infeasible[i] else ""
            assert reason == want
            assert bool(reason) == infeasible[i]


def test_without_reasons_the_column_is_absent_and_the_rest_identical(leaf, mixed):
    for batch in mixed.values():
        full = evpt.evaluate(leaf, batch)
        lean = evpt.evaluate(leaf, batch, reasons=False)
        assert "infeasible_reason" in full and "infeasible_reason" not in lean
        pd.testing.assert_frame_equal(full.drop(columns="infeasible_reason"), lean)


def _refuse(*args, **kwargs):
    raise AssertionError("a failure reason was built where none was asked for")


def test_reasons_are_not_built_where_not_asked(leaf, mixed, monkeypatch):
    monkeypatch.setattr(evaluation, "failure_reasons", _refuse)
    monkeypatch.setattr(evaluation, "accel_reasons", _refuse)
    monkeypatch.setattr(evaluation, "accel_reason", _refuse)
    batch = mixed["SM-SA"]
    table = evpt.evaluate(leaf, batch, reasons=False)
    assert not table["feasible"].all()
    cadc, nedc = evpt.load_cycle("cadc"), evpt.load_cycle("nedc")
    out = objectives.metrics(leaf, batch, cadc, nedc)  # the optimiser's path
    assert np.isnan(out["energy"]).any()
    with pytest.raises(AssertionError, match="where none was asked"):
        evpt.evaluate(leaf, batch)  # the default builds them


def test_callers_that_show_reasons_keep_them(leaf):
    weak = evpt.default_design(leaf, "SM-SA", total_kw=20)
    assert "machine torque" in evpt.evaluate(leaf, weak).iloc[0]["infeasible_reason"]
    summary = evpt.simulate(leaf, weak).summary  # evpt simulate's output
    assert "machine torque" in summary["infeasible_reason"]
