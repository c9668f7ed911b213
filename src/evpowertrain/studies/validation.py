"""Validation against the US fleet's dynamometer tests: every configuration of an EPA test car
list simulated over the city (UDDS) and highway (HWFET) tests, its wall energy set beside
the measured one; at most three fleet-wide parameters fitted (`fleet/test_car.py`).

`run(...)` writes, to its folder: `results.csv` (one row per configuration and test),
`excluded.csv`, `notes.csv`, `summary.csv`, `by_make.csv`, `parameters.json`, the figure
`simulated_vs_measured` (PNG, SVG) and `report.md` (docs/validation.md explains each).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from numpy.typing import ArrayLike
from scipy.optimize import least_squares

from evpowertrain import engine
from evpowertrain import files as atomic
from evpowertrain.errors import EvptError
from evpowertrain.evaluation import (
    energy_kwh_per_100km,
    engine_inputs,
    failure_reason,
    wall_energy_kwh_per_100km,
)
from evpowertrain.fleet import test_car
from evpowertrain.fleet.drivetrains import read_drivetrains
from evpowertrain.fleet.epa import CITY, HIGHWAY, TestCarList
from evpowertrain.fleet.parameters import BOUNDS, START, FleetParameters, parameters_json
from evpowertrain.fleet.test_car import DEFAULT_RULES, BuildRules
from evpowertrain.model import sizing
from evpowertrain.model.cycles import load_cycle
from evpowertrain.model.vehicle import load_vehicle
from evpowertrain.parallel import Executor
from evpowertrain.reporting.front_figures import save
from evpowertrain.reporting.markdown import markdown_table, md

CYCLES = {CITY: "udds", HIGHWAY: "hwfet"}
PARTS_PER_SLOT = 2  # tasks of configurations a slot of a cluster gets, each simulation
RESULT_COLUMNS = (
    "config_id",
    "make",
    "model",
    "test",
    "cycle",
    "measured_wall_kwh_per_100km",
    "simulated_wall_kwh_per_100km",
    "error_percent",
    "simulated_battery_kwh_per_100km",
    "feasible",
    "infeasible_reason",
    "gear_rule",
    "machine_drag_share",
    "drivetrain_rule",
    "label_value",
)


@dataclass(frozen=True)
class ValidationResult:
    results: pd.DataFrame
    summary: pd.DataFrame
    parameters: FleetParameters
    fitted: bool
    report: str
    files: list[Path]


def simulate_fleet(
    cars: pd.DataFrame,
    parameters: FleetParameters,
    rules: BuildRules = DEFAULT_RULES,
    executor: Executor | None = None,
) -> pd.DataFrame:
    """One row per configuration and test (`RESULT_COLUMNS`): measured and simulated wall
    energy (kWh/100 km), the error (%), the simulated energy from the battery's cells,
    whether the design follows the test (with the reason where it does not, or where no
    vehicle could be built from the row), the gear rule used, the share of the machines'
    drag taken off the coast-down curve, the drivetrain facts used (`fleet/test_car.py`) and
    whether the row looks like a label value (`fleet/epa.py`, rule 10). With an `executor` on
    a cluster, the configurations go in parts (`PARTS_PER_SLOT` a slot), the rows put
    together in the list's order: the same table."""
    # read here, not by each worker from a path of this machine's
    table = read_drivetrains(rules.drivetrain_table) if rules.drivetrain_facts else None
    if executor is not None and executor.distributed and len(cars) > 1:
        parts = min(len(cars), PARTS_PER_SLOT * executor.slots)
        bounds = np.linspace(0, len(cars), parts + 1).round().astype(int)
        jobs = [(cars.iloc[a:b],) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        tables = executor.map(_simulate_cars, jobs, parameters, rules, table)
        return pd.concat(tables, ignore_index=True)
    return _simulate_cars(cars, parameters, rules, table)


def _simulate_cars(
    cars: pd.DataFrame, parameters: FleetParameters, rules: BuildRules, table
) -> pd.DataFrame:
    """`simulate_fleet`'s rows of `cars`, with the drivetrain `table` read already (a task)."""
    cycles = {test: load_cycle(name) for test, name in CYCLES.items()}
    base = load_vehicle()  # the cells, gearbox and settings every car shares: read once
    rows = []
    for _, car in cars.iterrows():
        try:
            vehicle, gear_rule, drag_share, drivetrain = test_car.build_vehicle(
                car, parameters, rules, base, table
            )
        except EvptError as exc:  # a row the reader took but no vehicle can be built from
            for test in CYCLES:
                rows.append(_row(car, test, math.nan, math.nan, False, f"no vehicle: {exc}"))
            continue
        inputs = engine_inputs(vehicle, sizing.case_study_batch(vehicle))
        for test, cycle in cycles.items():
            run = engine.run_cycle(inputs, cycle)
            rows.append(
                _row(
                    car,
                    test,
                    float(wall_energy_kwh_per_100km(vehicle, run)[0]),
                    float(energy_kwh_per_100km(run)[0]),
                    bool(run.status[0] == engine.OK),
                    failure_reason(run, 0),
                    gear_rule,
                    drag_share,
                    drivetrain,
                )
            )
    return pd.DataFrame(rows, columns=list(RESULT_COLUMNS))


def _row(
    car, test, wall, battery, feasible, reason, gear_rule="", drag_share=math.nan, drivetrain=""
):
    measured = float(car[f"{test}_wall_kwh_per_100km"])
    return {
        "config_id": car["config_id"],
        "make": car["make"],
        "model": car["model"],
        "test": test,
        "cycle": CYCLES[test],
        "measured_wall_kwh_per_100km": measured,
        "simulated_wall_kwh_per_100km": wall,
        "error_percent": 100.0 * (wall / measured - 1.0),
        "simulated_battery_kwh_per_100km": battery,
        "feasible": feasible,
        "infeasible_reason": reason,
        "gear_rule": gear_rule,
        "machine_drag_share": drag_share,
        "drivetrain_rule": drivetrain,
        "label_value": bool(car.get("label_value", False)),
    }


def test_results(cars: pd.DataFrame) -> pd.DataFrame:
    """The configurations whose results are test results: all but those that look like label
    values (`label_value`, fleet/epa.py rule 10)."""
    return cars[~labelled(cars)]


def labelled(table: pd.DataFrame) -> pd.Series:
    """Which rows of a configurations or results table look like label values (True only
    where `label_value` is True; none where the table has no such column)."""
    if "label_value" not in table:
        return pd.Series(False, index=table.index)
    return table["label_value"].eq(True)


#: The fewest test results (configuration x test) that follow their test which the fit of
#: the three fleet parameters takes: more than it has parameters (docs/validation.md).
MIN_FIT_RESULTS = 4


def check_simulated(results: pd.DataFrame, when: str) -> None:
    """Refuse `results` (`simulate_fleet`'s rows) in which no configuration follows any test
    (no vehicle can be built from any, or none follows its test): there is nothing to compare
    with the measured energy. The error gives the first configuration's reason."""
    if results["feasible"].any():
        return
    if results.empty:
        raise EvptError(f"no configuration can be simulated {when}: the list has none")
    first = results.iloc[0]
    configurations = results["config_id"].nunique()
    raise EvptError(
        f"no configuration can be simulated {when} ({configurations} configuration"
        f"{'s' if configurations != 1 else ''}; the first, {first['config_id']}, "
        f"{first['test']}: {first['infeasible_reason']})"
    )


def fit_parameters(
    cars: pd.DataFrame,
    rules: BuildRules = DEFAULT_RULES,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
) -> tuple[FleetParameters, dict]:
    """The fleet parameters that minimise the squared relative errors of every configuration's
    city and highway wall energy, 100 % for a test the design cannot follow (scipy's bounded
    trust-region least squares, from `parameters.START`); and what the fit did (a dict for
    parameters.json).

    An `EvptError`, and no parameters, when the fit cannot fix them: no test result follows
    its test at the start values (the message gives the first configuration's reason), fewer
    than `MIN_FIT_RESULTS` do, a parameter changes no residual (every machine of the rating
    of the map leaves beta without effect), or the solver stops before it converges."""
    step = progress or (lambda message: None)
    calls = [0]

    def residuals(x: np.ndarray) -> np.ndarray:
        calls[0] += 1
        step(f"fitting the fleet parameters: simulation {calls[0]}")
        table = simulate_fleet(cars, FleetParameters.from_array(x), rules, executor)
        if calls[0] == 1:  # at the start values, before the solver moves them
            check_simulated(table, "at the fit's start values")
            followed = int(table["feasible"].sum())
            if followed < MIN_FIT_RESULTS:
                raise EvptError(
                    f"{followed} test results that follow their test is not allowed: the fit "
                    f"of {len(BOUNDS[0])} fleet parameters needs at least {MIN_FIT_RESULTS} "
                    "(say, two configurations over both tests); add cars, or evaluate these "
                    "with --parameters"
                )
        error = table["error_percent"].to_numpy() / 100.0
        # A test the design cannot follow counts as a 100 % error, so that no parameter set
        # gains by making a car fail.
        return np.where(table["feasible"].to_numpy(), error, 1.0)

    start = START.as_array()
    low, high = (np.array(b, dtype=float) for b in BOUNDS)
    fit = least_squares(
        residuals,
        start,
        bounds=(low, high),
        x_scale=np.array([0.05, 200.0, 0.2]),
        diff_step=1e-3,
        xtol=1e-4,
        ftol=1e-6,
    )
    if fit.status <= 0:  # -1: bad input; 0: out of evaluations
        raise EvptError(
            f"the fit of the fleet parameters did not converge in {calls[0]} simulations "
            f"({fit.message}): its values are not a fit's"
        )
    unmoved = [
        name
        for name, column in zip(FleetParameters.model_fields, fit.jac.T, strict=True)
        if not np.any(column)
    ]
    if unmoved:
        raise EvptError(
            f"the test cars do not determine {unmoved[0]}: no residual changes with it (e.g. "
            "beta, when every machine has the map's rating); add cars, or evaluate with "
            "--parameters"
        )
    parameters = FleetParameters.from_array(fit.x)
    info = {
        "method": "scipy.optimize.least_squares (trf), relative errors of city and highway",
        "start": START.model_dump(),
        "bounds": {
            name: [lo, hi]
            for name, lo, hi in zip(FleetParameters.model_fields, low, high, strict=True)
        },
        "simulations": calls[0],
        "rms_error_percent": float(100.0 * np.sqrt(np.mean(fit.fun**2))),
        "status": fit.message,
        "at_bound": [
            name
            for name, x, lo, hi in zip(FleetParameters.model_fields, fit.x, low, high, strict=True)
            if math.isclose(x, lo, rel_tol=1e-6, abs_tol=1e-9) or math.isclose(x, hi, rel_tol=1e-6)
        ],
    }
    return parameters, info


def summary_table(results: pd.DataFrame) -> pd.DataFrame:
    """Per test: configurations, mean absolute error, bias and worst case (%), and the
    least-squares slope of simulated on measured wall energy (1: the model reproduces the
    car-to-car spread; below 1, less of it); and the error of the city/highway ratio, which
    does not depend on the charger efficiency. Where some rows look like label values
    (`label_value`), the same rows again without them ("city, label values left out")."""
    rows = _summary_rows(results, "")
    if labelled(results).any():
        rows += _summary_rows(results[~labelled(results)], LEFT_OUT)
    return pd.DataFrame(rows)


#: How the summary names its rows without the label values.
LEFT_OUT = ", label values left out"


def least_squares_slope(measured: ArrayLike, simulated: ArrayLike) -> float:
    """The slope b of simulated = a + b measured fitted by least squares (NaN for fewer than
    two distinct measured values)."""
    x, y = np.asarray(measured, dtype=float), np.asarray(simulated, dtype=float)
    if x.size < 2 or np.ptp(x) == 0.0:
        return math.nan
    dx = x - x.mean()
    return float(np.sum(dx * (y - y.mean())) / np.sum(dx * dx))


def _summary_rows(results: pd.DataFrame, suffix: str) -> list[dict]:
    ok = results[results["feasible"]]
    rows = []
    for test in CYCLES:
        part = ok[ok["test"] == test]
        at = int(part["error_percent"].abs().to_numpy().argmax()) if len(part) else -1
        worst = part.iloc[at] if len(part) else None
        row = _summary_row(test + suffix, part["error_percent"], worst)
        row["slope"] = least_squares_slope(
            part["measured_wall_kwh_per_100km"], part["simulated_wall_kwh_per_100km"]
        )
        rows.append(row)
    city = ok[ok["test"] == CITY].set_index("config_id")
    highway = ok[ok["test"] == HIGHWAY].set_index("config_id")
    both = city.index.intersection(highway.index)
    sim = (
        city.loc[both, "simulated_wall_kwh_per_100km"]
        / highway.loc[both, "simulated_wall_kwh_per_100km"]
    )
    measured = (
        city.loc[both, "measured_wall_kwh_per_100km"]
        / highway.loc[both, "measured_wall_kwh_per_100km"]
    )
    ratio_error = 100.0 * (sim / measured - 1.0)
    worst = None
    if len(both):
        at = ratio_error.abs().idxmax()
        worst = pd.Series({"config_id": at, "error_percent": float(ratio_error.loc[at])})
    row = _summary_row("city/highway ratio" + suffix, ratio_error, worst)
    row["slope"] = least_squares_slope(measured, sim)
    rows.append(row)
    return rows


def by_make_table(results: pd.DataFrame) -> pd.DataFrame:
    """Per make and test, of the configurations that follow the test and whose results are
    test results (not label values): how many, the mean error (%, the make's bias) and the
    mean absolute error (%)."""
    ok = results[results["feasible"]]
    ok = ok[~labelled(ok)]  # a make's bias is of its test results
    table = (
        ok.groupby(["make", "test"])["error_percent"]
        .agg(
            configurations="size",
            mean_error_percent="mean",
            mean_absolute_error_percent=lambda e: e.abs().mean(),
        )
        .reset_index()
    )
    return table.sort_values(["test", "make"], kind="stable", ignore_index=True)


def _summary_row(test: str, errors: pd.Series, worst: pd.Series | None) -> dict:
    return {
        "test": test,
        "configurations": int(errors.size),
        "mean_absolute_error_percent": float(errors.abs().mean()) if errors.size else math.nan,
        "bias_percent": float(errors.mean()) if errors.size else math.nan,
        "worst_error_percent": float(worst["error_percent"]) if worst is not None else math.nan,
        "worst_config_id": str(worst["config_id"]) if worst is not None else "",
    }


def draw_simulated_vs_measured(results: pd.DataFrame) -> Figure:
    """Simulated against measured wall energy (kWh/100 km), city and highway, with the 1:1
    line and +-5 % lines."""
    figure = Figure(figsize=(6.4, 6.0), layout="constrained")
    ax = figure.add_subplot()
    ok = results[results["feasible"]]
    for test, marker in ((CITY, "o"), (HIGHWAY, "s")):
        part = ok[ok["test"] == test]
        ax.scatter(
            part["measured_wall_kwh_per_100km"],
            part["simulated_wall_kwh_per_100km"],
            marker=marker,
            alpha=0.75,
            label=f"{test} ({CYCLES[test].upper()}), {len(part)} configurations",
        )
    values = ok[["measured_wall_kwh_per_100km", "simulated_wall_kwh_per_100km"]].to_numpy()
    low, high = (float(values.min()) * 0.9, float(values.max()) * 1.1) if values.size else (0, 1)
    line = np.array([low, high])
    ax.plot(line, line, color="black", linewidth=1.0, label="1:1")
    for factor in (0.95, 1.05):
        ax.plot(line, line * factor, color="grey", linewidth=0.8, linestyle="--")
    ax.set_xlim(low, high)
    ax.set_ylim(low, high)
    ax.set_aspect("equal")
    ax.set_xlabel("measured energy from the wall (kWh/100 km), EPA unadjusted")
    ax.set_ylabel("simulated energy from the wall (kWh/100 km)")
    ax.set_title("EPA dynamometer tests: simulated against measured (dashed: +-5 %)")
    ax.legend(loc="upper left", fontsize="small")
    ax.grid(alpha=0.3)
    return figure


def run(
    out_dir: Path,
    cars: TestCarList,
    fixed: tuple[FleetParameters, str | None, str] | None = None,
    rules: BuildRules = DEFAULT_RULES,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
) -> ValidationResult:
    """Fit the fleet parameters on the test car list `cars` (`read_test_car_list`), or take
    `fixed` ones (parameters, the list they were fitted on, the file they came from:
    `parameters.read_parameters` and its path), simulate every configuration and write the
    tables, figure and report to `out_dir`, locked for the run. An `EvptError`, and nothing
    written, when no configuration can be simulated (with the first one's reason) or the
    fit cannot fix the parameters (`fit_parameters`): no values are ever written as fitted
    that a fit did not make."""
    step = progress or (lambda message: None)
    if cars.configurations.empty:
        first = cars.excluded["reason"].iloc[0] if len(cars.excluded) else "no rows"
        raise EvptError(
            f"test car list {cars.source}: no configuration can be simulated "
            f"({len(cars.excluded)} excluded; the first: {first})"
        )
    out_dir = atomic.output_folder(out_dir, field="--out")
    with atomic.folder_lock(out_dir):
        if fixed is None:
            try:  # label values are no test results: not fitted on
                parameters, fit = fit_parameters(
                    test_results(cars.configurations), rules, step, executor
                )
            except EvptError as exc:
                raise EvptError(f"test car list {cars.source}: {exc}") from None
            fitted_on: str | None = str(cars.source)
        else:
            parameters, fitted_on, origin = fixed
            fit = {"method": f"fixed, read from {origin}", "evaluated_on": str(cars.source)}
        step("simulating every configuration with the fleet parameters")
        results = simulate_fleet(cars.configurations, parameters, rules, executor)
        where = "with the fitted parameters" if fixed is None else f"with those of {origin}"
        try:
            check_simulated(results, where)
        except EvptError as exc:
            raise EvptError(f"test car list {cars.source}: {exc}") from None
        summary = summary_table(results)
        makes = by_make_table(results)
        report = report_markdown(cars, results, summary, parameters, fit, rules, makes)
        files = [
            atomic.write_csv(out_dir / "results.csv", results, float_format="%.6g"),
            atomic.write_csv(out_dir / "excluded.csv", cars.excluded),
            atomic.write_csv(out_dir / "notes.csv", cars.notes),
            atomic.write_csv(out_dir / "summary.csv", summary, float_format="%.6g"),
            atomic.write_csv(out_dir / "by_make.csv", makes, float_format="%.6g"),
            atomic.write_text(
                out_dir / "parameters.json",
                # a fit's values: this run's fit, or a file that says they are a fit's
                parameters_json(parameters, fitted_on, fit, fitted=fitted_on is not None),
            ),
        ]
        files += save(draw_simulated_vs_measured(results), out_dir / "simulated_vs_measured")
        files.append(atomic.write_text(out_dir / "report.md", report))
    return ValidationResult(results, summary, parameters, fixed is None, report, files)


#: The targets the report checks (issue 20; docs/validation.md): the share of configurations
#: simulated, the mean absolute error of the wall energy on each test, the least-squares
#: slope of simulated on measured on each test, and the largest bias of a make in the city.
TARGET_SIMULATED_SHARE = 0.95
TARGET_ERROR_PERCENT = {CITY: 5.0, HIGHWAY: 4.0}
TARGET_SLOPE = 0.85
TARGET_MAKE_BIAS_PERCENT = 10.0


def targets_markdown(
    n_ok: int, n_all: int, results: pd.DataFrame, summary: pd.DataFrame, makes: pd.DataFrame
) -> list[str]:
    """Lines saying, for each target, the value reached and whether it is met (on every row,
    and, where some look like label values, without them)."""

    def verdict(ok: bool) -> str:
        return "**met**" if ok else "**missed**"

    share = n_ok / n_all
    lines = [
        "## Against the targets",
        "",
        f"- configurations simulated: {n_ok} of {n_all} ({100.0 * share:.0f} %), target "
        f">= {100.0 * TARGET_SIMULATED_SHARE:.0f} %: {verdict(share >= TARGET_SIMULATED_SHARE)}",
    ]
    for row in summary.itertuples(index=False):
        test = str(row.test).removesuffix(LEFT_OUT)
        if test not in TARGET_ERROR_PERCENT:
            continue
        mae, slope = float(row.mean_absolute_error_percent), float(row.slope)  # type: ignore[arg-type]
        target = TARGET_ERROR_PERCENT[test]
        ok = bool(np.isfinite(mae) and mae <= target)
        good_slope = bool(np.isfinite(slope) and slope >= TARGET_SLOPE)
        lines.append(
            f"- {md(row.test)}: mean absolute error {mae:.2f} %, target <= {target:g} %: "
            f"{verdict(ok)}; slope of simulated on measured {slope:.2f}, target >= "
            f"{TARGET_SLOPE:g}: {verdict(good_slope)}"
        )
    city = makes[makes["test"] == CITY]
    if len(city):
        worst = city.iloc[int(city["mean_error_percent"].abs().to_numpy().argmax())]
        bias = float(worst["mean_error_percent"])
        lines.append(
            f"- largest city bias of a make: {md(worst['make'])} {bias:+.2f} %, target within "
            f"+-{TARGET_MAKE_BIAS_PERCENT:g} %: {verdict(abs(bias) <= TARGET_MAKE_BIAS_PERCENT)}"
        )
    by_config = results.groupby("config_id").agg(
        feasible=("feasible", "all"), worst=("error_percent", lambda e: e.abs().max())
    )
    within = int((by_config["feasible"] & (by_config["worst"] <= TARGET_ERROR_PERCENT[CITY])).sum())
    lines.append(
        f"- configurations within {TARGET_ERROR_PERCENT[CITY]:g} % on both tests: {within} of "
        f"{len(by_config)}"
    )
    return lines


def _formatted(table: pd.DataFrame) -> pd.DataFrame:
    """A table for Markdown: numbers to 2 decimals, a missing value as "n/a"."""
    return table.round(2).astype(object).where(table.notna(), "n/a")


def report_markdown(
    cars: TestCarList,
    results: pd.DataFrame,
    summary: pd.DataFrame,
    parameters: FleetParameters,
    fit: dict,
    rules: BuildRules,
    makes: pd.DataFrame,
) -> str:
    """The validation report: what was simulated, the fleet parameters, the errors, the
    figure, the largest errors, and the excluded configurations with their reasons."""
    n_ok = len(cars.configurations)
    n_all = n_ok + len(cars.excluded)
    lines = [
        "# Validation against EPA dynamometer tests",
        "",
        f"Test car list: {md(cars.source, code=True)}. {n_ok} of {n_all} vehicle configurations "
        "simulated "
        f"({100.0 * n_ok / n_all:.0f} %); {len(cars.excluded)} excluded (below), "
        f"{len(cars.notes)} notes on the data (`notes.csv`). Rules: docs/validation.md.",
        "",
        "Energies are from the wall, kWh/100 km, as EPA's unadjusted charge-depleting UDDS "
        "(city) and highway results; the simulated energy from the battery's cells is in "
        "`results.csv` too.",
        "",
        "## Fleet parameters",
        "",
        f"{'Fitted on this file' if 'simulations' in fit else 'Fixed'}: {md(fit.get('method'))}."
        + (f" {fit['simulations']} simulations of the fleet." if "simulations" in fit else ""),
        "",
        *markdown_table(
            pd.DataFrame(
                [
                    ("charger efficiency (wall to cells)", f"{parameters.charger_efficiency:.3f}"),
                    ("auxiliary power (W)", f"{parameters.auxiliary_power_w:.0f}"),
                    ("machine loss size exponent beta", f"{parameters.loss_size_exponent:.3f}"),
                ],
                columns=["parameter", "value"],
            )
        ),
        "",
    ]
    if fit.get("at_bound"):
        lines += [f"At a bound of the fit: {', '.join(map(md, fit['at_bound']))}.", ""]
    if rules.describe():
        lines += [" ".join(rules.describe()), ""]
    lines += [
        "## Errors",
        "",
        *markdown_table(_formatted(summary), text=("test", "worst_config_id")),
        "",
        *targets_markdown(n_ok, n_all, results, summary, makes),
        "",
        "![simulated against measured](simulated_vs_measured.png)",
        "",
        "## By make",
        "",
        "A make's mean error is its bias. The three fleet parameters cannot remove a bias that "
        "belongs to one make (its machines, drive and auxiliary loads): every car shares one "
        "model of those.",
        "",
        *markdown_table(_formatted(makes), text=("make", "test")),
        "",
        "## Largest errors",
        "",
    ]
    ok = results[results["feasible"]].copy()
    ok["abs"] = ok["error_percent"].abs()
    worst = ok.sort_values("abs", ascending=False).head(10)
    columns = [
        "config_id",
        "test",
        "measured_wall_kwh_per_100km",
        "simulated_wall_kwh_per_100km",
        "error_percent",
    ]
    worst_lines = markdown_table(_formatted(worst[columns]), text=("config_id", "test"))
    lines += [*(worst_lines if len(worst) else ["None."]), ""]
    infeasible = results[~results["feasible"]]
    if len(infeasible):
        lines += ["## Designs that cannot follow a test", ""]
        columns = ["config_id", "test", "infeasible_reason"]
        lines += [*markdown_table(infeasible[columns], text=columns), ""]
    lines += ["## Excluded configurations", ""]
    lines += (
        markdown_table(cars.excluded[["config_id", "reason"]], text=("config_id", "reason"))
        if len(cars.excluded)
        else ["None."]
    )
    lines.append("")
    return "\n".join(lines)
