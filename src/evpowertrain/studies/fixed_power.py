"""The paper's fixed-power comparison (Tables 4 and 5): each topology with 80 kW of machines in
total, the case study's gear ratio and battery, simulated over the CADC."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from evpowertrain import engine
from evpowertrain import files as atomic
from evpowertrain.evaluation import engine_inputs, evaluate, trace_table
from evpowertrain.model import sizing
from evpowertrain.model.cycles import load_cycle
from evpowertrain.model.design import DesignBatch, default_design
from evpowertrain.model.topology import PRESETS, AxleDrive, topology
from evpowertrain.model.vehicle import Vehicle
from evpowertrain.parallel import Executor
from evpowertrain.reporting.map_figures import operating_points_figure
from evpowertrain.reporting.markdown import md

#: Paper, Table 4: machines and powertrain mass difference from the LEAF (kg).
PAPER_TABLE4 = {
    "SM-SA": ("One motor at 80 kW and 64.16 kg", "No motor", "As case study", 0.0),
    "DM-DA": (
        "One motor at 40 kW and 42.88 kg",
        "One motor at 40 kW and 42.88 kg",
        "30 kg added (rear gearbox)",
        51.6,
    ),
    "IWM-SA": ("Two motors each at 40 kW and 42.88 kg", "No motor", "25% reduction", 0.16),
    "IWM-DA": (
        "Two motors each at 20 kW and 32.24 kg",
        "Two motors each at 20 kW and 32.24 kg",
        "25% reduction",
        32.6,
    ),
}
#: Paper, Table 5: vehicle mass (kg), 0-100 km/h (s), cost (US$), energy (kWh/100 km).
PAPER_TABLE5 = {
    "SM-SA": (1520, 9.9, 8900, 16.5),
    "DM-DA": (1570, 10.5, 9300, 16.6),
    "IWM-SA": (1520, 11.2, 9300, 16.0),
    "IWM-DA": (1550, 11.5, 10100, 16.1),
}
#: Acceptance tolerances against Table 5.
TOLERANCE = {"mass_kg": 10.0, "cost_pct": 2.0, "accel_s": 0.5, "energy_pct": 4.0}
PAPER_SMALLEST_KW = 60.0
#: The two envelopes of the LEAF's fitted map (docs/motor-map.md): label -> packaged map.
ENVELOPE_MAPS = {
    "constant power at the measured 77.2 kW": "leaf_em57",
    "constant power at the nameplate 80 kW": "leaf_em57_nameplate",
    "voltage-limited (digitised)": "leaf_em57_voltage_limited",
}


@dataclass(frozen=True)
class FixedPowerResult:
    table4: pd.DataFrame
    table5: pd.DataFrame
    smallest_machine_kw: float  # SM-SA over `cadc` (motorway 150 km/h)
    smallest_machine_kw_cadc130: float  # SM-SA over `cadc130` (motorway 130 km/h)
    baseline_range_km: float
    envelopes: pd.DataFrame  # envelope_evidence: which envelope the paper's figures support
    summary: str
    files: list[Path]


def fixed_power_batch(vehicle: Vehicle) -> DesignBatch:
    """The four presets with the case study's total machine power, ratio and battery."""
    return DesignBatch.from_designs([default_design(vehicle, name) for name in PRESETS])


def table4(vehicle: Vehicle, batch: DesignBatch) -> pd.DataFrame:
    """Machines, their masses and the powertrain mass difference from the case study."""
    each = sizing.motor_mass_kg(batch.machine_kw, vehicle.sizing)
    delta = sizing.powertrain_mass_kg(batch, vehicle) - sizing.case_study_powertrain_mass_kg(
        vehicle
    )
    rows = []
    for i, name in enumerate(batch.names):
        extra = sizing.extra_gearboxes(batch)[i]
        in_wheel = AxleDrive.IN_WHEEL in batch.drive[i]
        transmission = (
            "as case study"
            if not extra and not in_wheel
            else f"{extra * vehicle.sizing.extra_gearbox_mass_kg:g} kg added (rear gearbox)"
            if extra
            else f"{(1 - vehicle.sizing.in_wheel_mass_factor) * 100:g}% reduction"
        )
        row: dict[str, object] = {"topology": name}
        for a, axle in enumerate(("front", "rear")):
            row[f"{axle}_machines"] = int(batch.machines[i, a])
            row[f"{axle}_kw"] = float(batch.machine_kw[i, a]) if batch.machines[i, a] else np.nan
            row[f"{axle}_machine_mass_kg"] = float(each[i, a]) if batch.machines[i, a] else np.nan
        row["transmission"] = transmission
        row["powertrain_mass_kg"] = float(sizing.powertrain_mass_kg(batch, vehicle)[i])
        row["mass_diff_kg"] = round(float(delta[i]), 6)
        paper = PAPER_TABLE4.get(name)
        row["paper_front"], row["paper_rear"], row["paper_transmission"] = (
            paper[:3] if paper else ("", "", "")
        )
        row["paper_mass_diff_kg"] = paper[3] if paper else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


def table5(results: pd.DataFrame) -> pd.DataFrame:
    """Our Table 5 beside the paper's, with the differences and the acceptance checks."""
    out = results[
        [
            "topology",
            "mass_kg",
            "accel_0_100_s",
            "cost_usd",
            "energy_kwh_per_100km",
            "energy_terminal_kwh_per_100km",
            "range_nedc_km",
            "cycle",
            "feasible",
        ]
    ].copy()
    paper = pd.DataFrame.from_dict(
        PAPER_TABLE5,
        orient="index",
        columns=[
            "paper_mass_kg",
            "paper_accel_0_100_s",
            "paper_cost_usd",
            "paper_energy_kwh_per_100km",
        ],
    )
    out = out.merge(paper, left_on="topology", right_index=True, how="left")
    out["mass_diff_kg"] = out["mass_kg"] - out["paper_mass_kg"]
    out["accel_diff_s"] = out["accel_0_100_s"] - out["paper_accel_0_100_s"]
    out["cost_diff_pct"] = 100 * (out["cost_usd"] / out["paper_cost_usd"] - 1)
    out["energy_diff_pct"] = 100 * (
        out["energy_kwh_per_100km"] / out["paper_energy_kwh_per_100km"] - 1
    )
    out["within_tolerance"] = (
        (out["mass_diff_kg"].abs() <= TOLERANCE["mass_kg"])
        & (out["cost_diff_pct"].abs() <= TOLERANCE["cost_pct"])
        & (out["accel_diff_s"].abs() <= TOLERANCE["accel_s"])
        & (out["energy_diff_pct"].abs() <= TOLERANCE["energy_pct"])
    )
    return out


def smallest_machine_kw(
    vehicle: Vehicle,
    topo: str = "SM-SA",
    cycle: str = "cadc",
    lo: float = 5.0,
    hi: float = 200.0,
    tol: float = 0.1,
) -> float:
    """Smallest machine rating (kW, per machine) of `topo`, otherwise sized like the case study,
    that can follow `cycle`; found on a grid and refined by bisection to `tol`."""
    cyc = load_cycle(cycle)

    def follows(kw: np.ndarray) -> np.ndarray:
        designs = [default_design(vehicle, topo, total_kw=k * topology(topo).machines) for k in kw]
        inputs = engine_inputs(vehicle, DesignBatch.from_designs(designs))
        return engine.run_cycle(inputs, cyc).status == engine.OK

    grid = np.linspace(lo, hi, 40)
    ok = follows(grid)
    if not ok.any():
        return float("nan")
    first = int(np.argmax(ok))
    if first == 0:
        return float(lo)
    low, high = grid[first - 1], grid[first]
    while high - low > tol:
        mid = np.linspace(low, high, 9)
        ok = follows(mid)
        first = int(np.argmax(ok))  # mid[-1] == high follows, so there is one
        if first == 0:  # feasibility is not monotonic in kW here: keep the bracket's top
            break
        high, low = mid[first], mid[first - 1]
    return float(high)


def envelope_evidence(vehicle: Vehicle, maps: dict[str, str] | None = None) -> pd.DataFrame:
    """Which machine envelope the paper's own figures support: for each map (label -> map
    name or file; default `ENVELOPE_MAPS`), the vehicle with that map (nothing else changed)
    gives Table 5's 0-100 km/h times and whether each topology follows the CADC, and the
    smallest SM-SA machine that follows the CADC and the CADC130; beside the paper's 9.9-11.5 s
    and 60 kW.
    One row per (map, topology), plus the mean absolute 0-100 km/h error of each map."""
    rows = []
    for label, map_name in (maps or ENVELOPE_MAPS).items():
        changed = vehicle.with_changes(machine={"map_file": map_name})
        results = evaluate(changed, fixed_power_batch(changed), "cadc", "nedc")
        smallest = smallest_machine_kw(changed, "SM-SA", "cadc", hi=250.0)
        smallest_130 = smallest_machine_kw(changed, "SM-SA", "cadc130", hi=250.0)
        for _, r in results.iterrows():
            paper_accel = PAPER_TABLE5[r["topology"]][1]
            rows.append(
                {
                    "envelope": label,
                    "map": map_name,
                    "topology": r["topology"],
                    "accel_0_100_s": r["accel_0_100_s"],
                    "paper_accel_0_100_s": paper_accel,
                    "accel_diff_s": r["accel_0_100_s"] - paper_accel,
                    "follows_cadc": bool(r["feasible"]),
                    "cadc_failure": r["infeasible_reason"],
                    "energy_kwh_per_100km": r["energy_kwh_per_100km"],
                    "smallest_sm_sa_kw": smallest,
                    "smallest_sm_sa_kw_cadc130": smallest_130,
                    "paper_smallest_sm_sa_kw": PAPER_SMALLEST_KW,
                }
            )
    out = pd.DataFrame(rows)
    out["mean_abs_accel_diff_s"] = out.groupby("envelope")["accel_diff_s"].transform(
        lambda d: d.abs().mean()
    )
    return out


def operating_points(vehicle: Vehicle, batch: DesignBatch, cycle: str = "cadc") -> pd.DataFrame:
    """Every machine's speed and torque at every step of `cycle`, one row per machine-step."""
    cyc = load_cycle(cycle)
    inputs = engine_inputs(vehicle, batch)
    frames = []
    for i, name in enumerate(batch.names):
        raw, _ = engine.trace_cycle(inputs, i, cyc)
        trace = trace_table(cyc, raw)
        for a, axle in enumerate(("front", "rear")):
            if batch.machines[i, a] == 0:
                continue
            frames.append(
                pd.DataFrame(
                    {
                        "topology": name,
                        "axle": axle,
                        "drive": AxleDrive(batch.drive[i, a]).label,
                        "machine_kw": batch.machine_kw[i, a],
                        "time_s": trace["time_s"],
                        "machine_speed_rpm": trace[f"{axle}_machine_speed_rpm"],
                        "machine_torque_nm": trace[f"{axle}_machine_torque_nm"],
                        "machine_efficiency": trace[f"{axle}_machine_efficiency"],
                    }
                )
            )
    return pd.concat(frames, ignore_index=True)


def run(
    vehicle: Vehicle, out_dir: Path, progress=None, executor: Executor | None = None
) -> FixedPowerResult:
    """Run the study and write table4.csv, table5.csv, operating_points.csv, envelopes.csv,
    summary.md and the operating-point figure (PNG and SVG) to `out_dir`, locked for the run
    (`files.folder_lock`), each file atomically once every table is made. With an `executor`
    on a cluster, its independent searches (the smallest machines, the envelope evidence) are
    its tasks: the same tables."""
    step = progress or (lambda message: None)
    out_dir = atomic.output_folder(out_dir, field="--out")
    with atomic.folder_lock(out_dir):
        return _run_locked(vehicle, out_dir, step, executor)


#: The study's independent searches: (function, its arguments after the vehicle).
SEARCHES = (
    ("smallest SM-SA machine that follows the CADC", "smallest_machine_kw", ("SM-SA", "cadc")),
    ("and the CADC at 130 km/h", "smallest_machine_kw", ("SM-SA", "cadc130")),
    ("which machine envelope the paper's figures support", "envelope_evidence", ()),
)


def _search(function: str, args: tuple, vehicle: Vehicle):
    """A task: one of `SEARCHES` (named, so that a worker looks the function up here)."""
    if function == "smallest_machine_kw":
        return smallest_machine_kw(vehicle, *args)
    return envelope_evidence(vehicle, *args)


def _run_locked(vehicle: Vehicle, out_dir: Path, step, executor=None) -> FixedPowerResult:
    """The work of `run` in its locked folder: every table first, then the files."""
    batch = fixed_power_batch(vehicle)
    step("sizing (Table 4)")
    t4 = table4(vehicle, batch)
    step("simulating CADC, NEDC and 0-100 km/h (Table 5)")
    results = evaluate(vehicle, batch, "cadc", "nedc")
    t5 = table5(results)
    jobs = [(function, args) for _, function, args in SEARCHES]
    if executor is not None and executor.distributed:
        step("the smallest machines and the envelope evidence, on the cluster")
        smallest, smallest_130, envelopes = executor.map(_search, jobs, vehicle)
    else:
        found = []
        for (message, _, _), job in zip(SEARCHES, jobs, strict=True):
            step(message)
            found.append(_search(*job, vehicle))
        smallest, smallest_130, envelopes = found
    step("operating points and figure")
    points = operating_points(vehicle, batch, "cadc")
    baseline_range = float(t5.loc[t5["topology"] == "SM-SA", "range_nedc_km"].iloc[0])
    text = summary_markdown(vehicle, t4, t5, smallest, smallest_130, baseline_range)
    text += envelope_markdown(envelopes)
    files = [out_dir / "table4.csv", out_dir / "table5.csv", out_dir / "operating_points.csv"]
    atomic.write_csv(files[0], t4)
    atomic.write_csv(files[1], t5)
    atomic.write_csv(files[2], points, float_format="%.6g")
    files.append(atomic.write_csv(out_dir / "envelopes.csv", envelopes))
    files += operating_points_figure(vehicle, points, out_dir / "operating_points")
    atomic.write_text(out_dir / "summary.md", text)
    files.append(out_dir / "summary.md")
    return FixedPowerResult(t4, t5, smallest, smallest_130, baseline_range, envelopes, text, files)


def envelope_markdown(envelopes: pd.DataFrame) -> str:
    """The envelope evidence (`envelope_evidence`) as a Markdown section."""
    lines = [
        "",
        "## Which machine envelope the paper's figures support",
        "",
        "Each packaged LEAF map has the same fitted loss model and a different torque envelope; "
        "the vehicle is otherwise unchanged (docs/paper-reproduction.md section 4.13).",
        "",
        "| envelope | map | SM-SA s (9.9) | DM-DA s (10.5) | IWM-SA s (11.2) | IWM-DA s (11.5) "
        "| mean abs. 0-100 error s | all follow the CADC "
        "| smallest SM-SA kW, CADC / CADC130 (60) |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | :---: | ---: |",
    ]
    for label, rows in envelopes.groupby("envelope", sort=False):
        t = dict(zip(rows["topology"], rows["accel_0_100_s"], strict=True))
        failing = rows.loc[~rows["follows_cadc"], "topology"].tolist()
        lines.append(
            f"| {md(label)} | {md(rows['map'].iloc[0], code=True)} | "
            + " | ".join(f"{t[name]:.2f}" for name in PAPER_TABLE5)
            + f" | {rows['mean_abs_accel_diff_s'].iloc[0]:.2f} | "
            + ("yes" if not failing else "no: " + ", ".join(map(md, failing)))
            + f" | {rows['smallest_sm_sa_kw'].iloc[0]:.1f} / "
            + f"{rows['smallest_sm_sa_kw_cadc130'].iloc[0]:.1f} |"
        )
    return "\n".join([*lines, ""]) + "\n"


def orderings(t5: pd.DataFrame) -> dict[str, bool]:
    """The paper's qualitative findings of Table 5, checked on our numbers."""
    e = dict(zip(t5["topology"], t5["energy_kwh_per_100km"], strict=True))
    return {
        "IWM-SA uses less energy than SM-SA": e["IWM-SA"] < e["SM-SA"],
        "IWM-DA uses less energy than SM-SA": e["IWM-DA"] < e["SM-SA"],
        "DM-DA uses more energy than SM-SA": e["DM-DA"] > e["SM-SA"],
    }


def summary_markdown(
    vehicle: Vehicle,
    t4: pd.DataFrame,
    t5: pd.DataFrame,
    smallest: float,
    smallest_130: float,
    baseline_range: float,
) -> str:
    """A short report of the study, with our numbers beside the paper's."""
    lines = [
        "# Fixed-power comparison (paper Tables 4 and 5)",
        "",
        f"Vehicle: {md(vehicle.name)}. Cycle: CADC = urban + rural + motorway 150 km/h "
        f"({load_cycle('cadc').distance_km:.2f} km); range over the NEDC.",
        "",
        "## Table 4: machines and powertrain mass difference from the case study (kg)",
        "",
        "| topology | front | rear | transmission | ours | paper |",
        "| --- | --- | --- | --- | ---: | ---: |",
    ]
    for _, r in t4.iterrows():

        def axle(prefix: str, row=r) -> str:
            n = row[f"{prefix}_machines"]
            if not n:
                return "no motor"
            return f"{n} x {row[f'{prefix}_kw']:g} kW at {row[f'{prefix}_machine_mass_kg']:.2f} kg"

        lines.append(
            f"| {md(r.topology)} | {axle('front')} | {axle('rear')} | {md(r.transmission)} | "
            f"{r.mass_diff_kg:+.2f} | {r.paper_mass_diff_kg:+.2f} |"
        )
    lines += [
        "",
        "## Table 5: the four topologies at 80 kW in total",
        "",
        "| topology | mass kg (paper) | 0-100 km/h s (paper) | cost US$ (paper) | "
        "energy kWh/100 km (paper) | within tolerance |",
        "| --- | ---: | ---: | ---: | ---: | :---: |",
    ]
    for _, r in t5.iterrows():
        lines.append(
            f"| {md(r.topology)} | {r.mass_kg:.1f} ({r.paper_mass_kg:g}) | {r.accel_0_100_s:.2f} "
            f"({r.paper_accel_0_100_s:g}) | {r.cost_usd:.0f} ({r.paper_cost_usd:g}) | "
            f"{r.energy_kwh_per_100km:.2f} ({r.paper_energy_kwh_per_100km:g}) | "
            f"{'yes' if r.within_tolerance else 'NO'} |"
        )
    lines += [
        "",
        f"Tolerances: mass {TOLERANCE['mass_kg']:g} kg, cost {TOLERANCE['cost_pct']:g} %, "
        f"0-100 km/h {TOLERANCE['accel_s']:g} s, energy {TOLERANCE['energy_pct']:g} %.",
        "",
    ]
    lines += [
        f"- {claim}: {'holds' if ok else 'does NOT hold'}" for claim, ok in orderings(t5).items()
    ]
    lines += [
        f"- Baseline (SM-SA) NEDC range: {baseline_range:.1f} km (Nissan and the paper: 175 km).",
        f"- Smallest SM-SA machine that follows the CADC: {smallest:.1f} kW "
        f"(the paper found {PAPER_SMALLEST_KW:g} kW); over `cadc130`, the CADC with the "
        f"130 km/h motorway part: {smallest_130:.1f} kW.",
        "",
        "Deviations from the paper and how the model was calibrated: docs/paper-reproduction.md.",
        "",
    ]
    return "\n".join(lines)
