"""Reports from saved fronts: constrained optima, topology guidelines, the paper's conclusions
and report.md, on small hand-made fronts whose answers are known."""

import numpy as np
import pandas as pd
import pytest

from evpowertrain.optimisation.study import Constraint, Optimum, load_study
from evpowertrain.reporting import guidelines, optima, report
from evpowertrain.reporting.front_figures import benchmarks, front_2d, pairs
from evpowertrain.studies import paper
from evpowertrain.studies.paper import claims, reference

TABLE6 = Optimum(
    name="table6", minimise="energy", constraints=[Constraint(metric="accel", max=9.9)]
)
TABLE7 = Optimum(
    name="table7", minimise="cost", constraints=[Constraint(metric="energy", max=16.45)]
)
CENTRAL = {"SM-SA": (True, False), "DM-DA": (True, True), "IWM-SA": (False, False)}


def designs(topo, accel, energy, cost, case="unladen", **columns) -> pd.DataFrame:
    """Front rows of one topology: 0-100 km/h (s), energy (kWh/100 km), cost (US$) arrays."""
    accel = np.atleast_1d(np.asarray(accel, float))
    n = len(accel)
    front_central, rear_central = CENTRAL.get(topo, (False, False))
    two_axles = topo.endswith("-DA")
    rows = {
        "case": case,
        "payload_kg": 0.0 if case == "unladen" else 395.0,
        "topology": topo,
        "front_kw": 40.0,
        "front_ratio": 7.9 if front_central else np.nan,
        "rear_kw": 20.0 if two_axles else np.nan,
        "rear_ratio": 7.9 if rear_central else np.nan,
        "battery_kwh": 22.0,
        "energy_kwh_per_100km": np.broadcast_to(energy, n),
        "accel_0_100_s": accel,
        "cost_usd": np.broadcast_to(cost, n),
        "range_nedc_km": 180.0,
        "mass_kg": 1500.0,
        "feasible": True,
        "on_bound": "",
    }
    rows |= columns
    return pd.DataFrame({k: np.broadcast_to(v, n) for k, v in rows.items()})


def curve(topo, energy_at_10, cost_at_10, case="unladen", accel=(4.0, 6.0, 8.0, 9.9, 12.0)):
    """A trade-off curve: quicker costs more energy and money."""
    t = np.asarray(accel)
    return designs(topo, t, energy_at_10 + 4.0 / t - 0.4, cost_at_10 + 8000.0 / t - 800, case)


# ---- optimum_table ----


def test_optimum_picks_least_energy_within_the_accel_cap():
    fronts = pd.concat(
        [
            designs("SM-SA", [10.5, 9.8, 9.0], [16.0, 16.2, 16.4], 9000.0),
            # infeasible rows never count, however good
            designs("SM-SA", 8.0, 15.0, 8000.0, feasible=False),
        ],
        ignore_index=True,
    )
    table = optima.optimum_table(fronts, TABLE6)
    row = table.iloc[0]
    assert bool(row["found"]) and row["reason"] == ""
    assert row["energy_kwh_per_100km"] == 16.2 and row["accel_0_100_s"] == 9.8
    assert bool(row["meets_accel"])
    assert row["candidates"] == 2 and row["front_size"] == 3


def test_optimum_not_found_when_no_design_meets_the_cap():
    fronts = designs("SM-SA", [10.5, 11.0], [16.0, 15.9], 9000.0)
    table = optima.optimum_table(fronts, TABLE6, topologies=["SM-SA", "IWM-DA"]).set_index(
        "topology"
    )
    assert not table.loc["SM-SA", "found"]
    assert "accel_0_100_s = 10.5" in table.loc["SM-SA", "reason"]
    assert np.isnan(table.loc["SM-SA", "energy_kwh_per_100km"])
    assert not table.loc["IWM-DA", "found"]
    assert table.loc["IWM-DA", "reason"] == "no feasible design on the front"


def test_optimum_total_power_and_bound_flag():
    fronts = designs(
        "IWM-DA", 9.0, 16.0, 9800.0, front_kw=29.0, rear_kw=17.0, on_bound="rear_kw=min"
    )
    row = optima.optimum_table(fronts, TABLE6).iloc[0]
    assert row["total_kw"] == pytest.approx(2 * 29 + 2 * 17)
    assert row["on_bound"] == "rear_kw=min"


def test_optimum_reads_fronts_back_from_csv(tmp_path):
    fronts = pd.concat([curve("SM-SA", 16.4, 8700), curve("IWM-SA", 16.0, 8900)])
    fronts.to_csv(tmp_path / "fronts.csv", index=False)
    again = optima.optimum_table(pd.read_csv(tmp_path / "fronts.csv"), TABLE7)
    pd.testing.assert_frame_equal(again, optima.optimum_table(fronts, TABLE7), check_dtype=False)
    assert (again["on_bound"] == "").all()


# ---- guideline_table ----


def test_guidelines_rank_a_dominating_topology_first_with_margins():
    fronts = pd.concat([curve("IWM-SA", 15.0, 8000), curve("DM-DA", 16.0, 9000)])
    g = guidelines.guideline_table(fronts, ["energy", "accel", "cost"], "unladen").set_index(
        "objectives"
    )
    assert list(g.index) == [
        "energy",
        "accel",
        "cost",
        "energy+accel",
        "energy+cost",
        "accel+cost",
        "energy+accel+cost",
    ]
    # same 0-100 times: a tie, kept in topology order
    assert g.loc["accel", "margin_pct"] == pytest.approx(0.0)
    for objectives in ("energy", "cost", "energy+accel", "energy+cost", "energy+accel+cost"):
        assert g.loc[objectives, "best"] == "IWM-SA"
        assert g.loc[objectives, "runner_up"] == "DM-DA"
        assert g.loc[objectives, "margin_pct"] > 0
    least = 15.0 + 4.0 / 12.0 - 0.4
    assert g.loc["energy", "best_value"] == pytest.approx(least)
    assert g.loc["energy", "margin_pct"] == pytest.approx(100 * 1.0 / least)
    assert g.loc["energy+accel", "best_value"] > g.loc["energy+accel", "runner_up_value"]
    assert g.loc["energy+accel", "ranking"] == "IWM-SA > DM-DA"
    assert g.loc["energy+accel", "best_front_size"] == 5


def test_guidelines_pair_is_the_2d_hypervolume_on_the_union():
    # B is better in energy-vs-accel, A in cost-vs-accel.
    fronts = pd.concat(
        [
            designs("SM-SA", [5.0, 10.0], [17.0, 16.0], [9000.0, 8000.0]),
            designs("IWM-DA", [5.0, 10.0], [16.0, 15.0], [11000.0, 10000.0]),
        ]
    )
    g = guidelines.guideline_table(fronts, ["energy", "accel", "cost"], "unladen").set_index(
        "objectives"
    )
    assert g.loc["energy+accel", "best"] == "IWM-DA"
    assert g.loc["accel+cost", "best"] == "SM-SA"
    # normalised on the union (energy 15-17, accel 5-10): IWM-DA at (0.5, 0) and (0, 1) with
    # the reference point at 1.1: 0.6 x 1.1 + 1.1 x 0.1 - 0.6 x 0.1
    assert g.loc["energy+accel", "best_value"] == pytest.approx(0.71)
    assert g.loc["energy+accel", "runner_up_value"] == pytest.approx(0.11 + 0.06 - 0.01)


def test_front_2d_is_the_non_dominated_subset():
    rows = designs("SM-SA", [5.0, 6.0, 7.0], [17.0, 16.0, 16.5], 9000.0)
    front = front_2d(rows, ["accel", "energy"])
    assert list(front["accel_0_100_s"]) == [5.0, 6.0]
    assert pairs(["energy", "accel", "cost"]) == [
        ("accel", "energy"),
        ("energy", "cost"),
        ("accel", "cost"),
    ]
    assert benchmarks([TABLE6, TABLE7]) == {"accel": 9.9, "energy": 16.45}


# ---- the paper's values and conclusions ----


def test_paper_twins_convert_the_battery_and_the_deviation():
    table = optima.optimum_table(designs("SM-SA", 9.8, 16.4 * 1.01, 8600.0), TABLE6)
    out = reference.with_paper(table, "table6").iloc[0]
    assert out["paper_battery_kwh"] == 23.0
    assert out["paper_battery_kwh_at_3v7"] == pytest.approx(23.0 * 3.7 / 3.8)
    assert out["energy_kwh_per_100km_diff_pct"] == pytest.approx(1.0)
    assert out["paper_vs_case_study_pct"] == -0.5
    # the paper's tables are for the unladen case only
    laden = optima.optimum_table(designs("SM-SA", 9.8, 16.4, 8600.0, case="full_payload"), TABLE6)
    assert reference.with_paper(laden, "table6")["paper_cost_usd"].isna().all()
    assert reference.with_paper(table, "mine") is table


def _checks(fronts):
    g = pd.concat(
        guidelines.guideline_table(fronts, ["energy", "accel", "cost"], c)
        for c in fronts["case"].unique()
    )
    tables = {o.name: optima.optimum_table(fronts, o) for o in (TABLE6, TABLE7)}
    return claims.conclusions(fronts, tables, g).set_index("id")


def test_conclusion_comes_out_false_on_data_that_contradicts_it():
    leaner_sm_sa = pd.concat(
        [curve("IWM-DA", 16.3, 9500), curve("SM-SA", 15.5, 8500), curve("DM-DA", 16.2, 9000)]
    )
    checks = _checks(leaner_sm_sa)
    assert not checks.loc["guide_pure_energy", "holds"]
    assert checks.loc["guide_cheap", "holds"]
    assert checks.loc["dm_da_cheaper_than_iwm_da_for_accel", "holds"]
    assert "SM-SA" in checks.loc["guide_pure_energy", "ours"].split(" > ")[0]

    leaner_iwm_da = pd.concat([curve("IWM-DA", 15.5, 9500), curve("SM-SA", 16.3, 8500)])
    assert _checks(leaner_iwm_da).loc["guide_pure_energy", "holds"]


#: The paper's conclusions, in the order of conclusions.csv (docs/paper-reproduction.md §11).
PAPER_CLAIMS = [
    "sm_sa_smallest_machine",
    "sm_sa_cheapest_for_efficiency_but_slowest",
    "dm_da_dear_for_energy",
    "table7_sm_sa_slightly_larger_motor",
    "accel_benchmark_reachable",
    "power_at_benchmark",
    "iwm_da_best_energy_at_benchmark",
    "iwm_da_3pct_better",
    "sm_sa_is_optimised_case_study",
    "in_wheel_best_energy_vs_accel",
    "iwm_da_best_energy_vs_accel",
    "sm_sa_best_energy_vs_cost",
    "sm_sa_cheapest_at_energy_benchmark",
    "sm_sa_cost_vs_case_study",
    "iwm_sa_cost_vs_case_study",
    "iwm_da_cost_vs_case_study",
    "iwm_da_most_expensive_at_accel_benchmark",
    "dm_da_improves_on_sm_sa",
    "dm_da_cheaper_than_iwm_da_for_accel",
    "iwm_sa_vs_sm_sa",
    "guide_pure_energy",
    "guide_pure_performance",
    "guide_cheap",
    "guide_cheap_performance",
    "guide_all_round",
    "payload_changes_results",
    "payload_iwm_sa_best_energy_vs_accel",
    "payload_sm_sa_still_energy_vs_cost",
    "payload_iwm_sa_like_sm_sa_accel_vs_cost",
]


def test_conclusions_without_their_inputs_do_not_hold():
    # one unladen SM-SA front: no other topology, no case-study rows, no full payload
    checks = _checks(curve("SM-SA", 16.3, 8500))
    assert list(checks.index) == PAPER_CLAIMS and len(PAPER_CLAIMS) == 29
    assert list(checks.columns) == [
        "section", "claim", "quantity", "ours", "holds", "note", "why_not"
    ]  # fmt: skip
    for column in ("section", "claim", "quantity", "ours", "note"):
        assert checks[column].str.len().gt(0).all(), column
    assert checks["holds"].map(type).eq(bool).all()
    assert (checks["why_not"] == "").equals(checks["holds"])
    # what reads only the unladen fronts and guidelines is judged; the rest cannot be checked
    judged = {
        "sm_sa_smallest_machine", "sm_sa_cheapest_for_efficiency_but_slowest",
        "accel_benchmark_reachable", "in_wheel_best_energy_vs_accel",
        "iwm_da_best_energy_vs_accel", "sm_sa_best_energy_vs_cost", "guide_pure_energy",
        "guide_pure_performance", "guide_cheap", "guide_cheap_performance", "guide_all_round",
    }  # fmt: skip
    unchecked = checks["note"].str.startswith("cannot be checked: ")
    assert set(checks.index[~unchecked]) == judged
    assert (checks.loc[unchecked, "ours"] == "-").all()
    assert not checks.loc[unchecked, "holds"].any()
    assert checks.loc["iwm_da_3pct_better", "note"].startswith(
        "cannot be checked: table6 unladen: no feasible case-study row; "
    )
    assert checks.loc["power_at_benchmark", "note"].startswith(
        "cannot be checked: table6 unladen: no optimum for DM-DA, IWM-SA, IWM-DA; "
    )
    # the one front reaches 4 s, but not every topology has a front
    assert not checks.loc["accel_benchmark_reachable", "holds"]
    assert checks.loc["accel_benchmark_reachable", "ours"] == "SM-SA 4.00 s"


# ---- write_report ----


def synthetic_run():
    topologies = {"SM-SA": (16.3, 8600), "DM-DA": (16.4, 9300), "IWM-SA": (16.0, 8800)}
    topologies["IWM-DA"] = (15.9, 9700)
    fronts = pd.concat(
        curve(t, e + (0.8 if case == "full_payload" else 0), c, case)
        for case in ("unladen", "full_payload")
        for t, (e, c) in topologies.items()
    )
    # the unladen SM-SA Table 6 optimum (least energy within 9.9 s) sits on a bound
    at_cap = (fronts["case"] == "unladen") & (fronts["topology"] == "SM-SA")
    fronts.loc[at_cap & (fronts["accel_0_100_s"] == 9.9), "on_bound"] = "battery_kwh=min"
    history = pd.DataFrame(
        [
            {"case": case, "topology": t, "generation": g, "generations": 3,
             "evaluations": 12 * g, "feasible_share": 0.5, "front_size": 5,
             "hypervolume": 0.1 * g}
            for case in ("unladen", "full_payload")
            for t in topologies
            for g in (1, 2, 3)
        ]
    )  # fmt: skip
    return fronts.reset_index(drop=True), history


@pytest.fixture(scope="module")
def paper_study():
    return load_study("paper")


def test_write_report_writes_what_it_says_and_links_the_figures(tmp_path, paper_study):
    fronts, history = synthetic_run()
    sweep = pd.DataFrame(
        {"case": ["unladen"], "topology": ["SM-SA"], "hv_front": [0.5], "hv_reference": [0.49]}
    ).assign(difference=lambda d: d.hv_front - d.hv_reference)
    files = report.write_report(
        tmp_path, paper_study, fronts, history, sweep, seconds=12.5, extension=paper.REPORT
    )
    names = {f.name for f in files}
    assert all(f.is_file() for f in files)
    assert {"table6.csv", "table7.csv", "guidelines.csv", "conclusions.csv", "report.md"} <= names
    for stem in (
        "fig13_energy_vs_accel_unladen",
        "fig14_cost_vs_energy_unladen",
        "cost_vs_accel_unladen",
        "fig16_energy_vs_accel_full_payload",
        "fig17_cost_vs_energy_full_payload",
        "hypervolume",
    ):
        assert {f"{stem}.png", f"{stem}.svg"} <= names
    text = (tmp_path / "report.md").read_text()
    for name in names - {"report.md"}:
        if name.endswith(".png"):
            assert f"]({name})" in text
    assert "paper Figure 13" in text and "paper Table 6" in text
    assert "## Topology guidelines (paper Figure 15)" in text and "| paper's best |" in text
    assert "hv_reference" in text and "Run time: 12.5 s" in text
    checks = pd.read_csv(tmp_path / "conclusions.csv")
    assert list(checks["id"]) == PAPER_CLAIMS
    assert f"{checks['holds'].sum()} of 29 claims hold (`conclusions.csv`)" in text
    assert "Optima on a design bound" in text and "unladen SM-SA: battery_kwh=min" in text
    assert "| **battery_kwh=min** |" in text
    table6 = pd.read_csv(tmp_path / "table6.csv")
    assert {
        "paper_battery_kwh",
        "paper_battery_kwh_at_3v7",
        "energy_kwh_per_100km_diff_pct",
    } <= set(table6.columns)
    case_study = table6[(table6["design"] == "case study") & (table6["case"] == "unladen")]
    assert case_study["vs_case_study_pct"].iloc[0] == pytest.approx(0.0)
    assert case_study["total_kw"].iloc[0] == pytest.approx(80.0)
    flagged = table6[table6["on_bound"].notna()]
    assert flagged[["case", "topology", "design"]].values.tolist() == [
        ["unladen", "SM-SA", "optimum"]
    ]


def test_a_user_study_gets_no_paper_columns(tmp_path, paper_study):
    fronts, history = synthetic_run()
    study = paper_study.with_changes(name="mine", description="")
    files = report.write_report(tmp_path, study, fronts, history)
    names = {f.name for f in files}
    assert "conclusions.csv" not in names and "energy_vs_accel_unladen.png" in names
    assert not any(c.startswith("paper_") for c in pd.read_csv(tmp_path / "table6.csv").columns)
    assert not any("diff_pct" in c for c in pd.read_csv(tmp_path / "table6.csv").columns)
    assert {"paper_best", "agrees"}.isdisjoint(pd.read_csv(tmp_path / "guidelines.csv").columns)
    text = (tmp_path / "report.md").read_text()
    assert "paper" not in text.lower() and "claims" not in text
    assert "## Topology guidelines\n" in text


def test_report_from_a_tiny_real_run(tmp_path, paper_study):
    from evpowertrain.workflow import run_study

    study = paper_study.with_changes(
        algorithm={"population": 12, "generations": 3}, topologies=["SM-SA", "IWM-SA"],
        bounds={k: v for k, v in paper_study.bounds.items() if k in ("SM-SA", "IWM-SA")},
        sweep={"topologies": ["SM-SA"], "points": 2, "cases": ["unladen"]},
    )  # fmt: skip
    result = run_study(study, tmp_path / "run")
    # the paper's study with two of its topologies: what needs all four cannot be checked
    checks = pd.read_csv(tmp_path / "run" / "conclusions.csv", keep_default_na=False)
    checks = checks.set_index("id")
    assert list(checks.index) == PAPER_CLAIMS
    note = checks.loc["power_at_benchmark", "note"]
    assert note.startswith("cannot be checked: table6 unladen: no optimum for ")
    assert "DM-DA, IWM-DA; " in note
    fronts = pd.read_csv(tmp_path / "run" / "fronts.csv")
    history = pd.read_csv(tmp_path / "run" / "hypervolume.csv")
    assert len(fronts) == len(result.pareto)
    files = report.write_report(tmp_path / "report", study, fronts, history)
    assert all(f.is_file() for f in files)
    table6 = pd.read_csv(tmp_path / "report" / "table6.csv")
    assert set(table6["topology"]) == {"SM-SA", "IWM-SA"}


def test_cost_for_a_given_energy_is_the_least_cost_at_or_below_it():
    from evpowertrain.studies.paper.claims import cost_at_energy

    points = pd.DataFrame(
        {
            "topology": ["A", "A", "A", "B", "B"],
            "energy_kwh_per_100km": [16.00, 16.02, 16.30, 16.01, 16.29],
            "cost_usd": [9000.0, 8500.0, 9900.0, 8800.0, 9200.0],
        }
    )
    table = cost_at_energy(points, np.array([15.90, 16.01, 16.03, 16.30]))
    assert table.loc[15.90].isna().all()  # nobody is that lean
    assert table.loc[16.01, "A"] == 9000.0 and table.loc[16.01, "B"] == 8800.0
    assert table.loc[16.03, "A"] == 8500.0  # the 16.02 design is cheaper than the 16.00 one
    assert table.loc[16.30, "A"] == 8500.0 and table.loc[16.30, "B"] == 8800.0
