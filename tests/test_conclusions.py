"""Every conclusion of the paper that `studies.paper.claims.conclusions` checks can come out
both ways (no check that cannot fail): on small hand-made fronts where all of them hold, and
after an edit of a few designs that contradicts one. The tables and guidelines are built as
`report.write_report` builds them (`report.study_tables`), with the real case-study rows. A
claim whose inputs are missing cannot be checked; any other error propagates."""

from __future__ import annotations

import pandas as pd
import pytest

from evpowertrain.optimisation.study import load_study
from evpowertrain.reporting import optima, report
from evpowertrain.studies import paper
from evpowertrain.studies.paper.claims import CLAIMS, CannotCheck, Claim, conclusions
from evpowertrain.studies.paper.reference import PAPER_TOPOLOGIES

NAN = float("nan")
COLUMNS = (
    "point",
    "topology",
    "front_kw",
    "rear_kw",
    "front_ratio",
    "rear_ratio",
    "battery_kwh",
    "energy_kwh_per_100km",
    "accel_0_100_s",
    "cost_usd",
)
#: Short names the scenarios use for fronts.csv columns.
ALIAS = {
    "kw": "front_kw",
    "ratio": "front_ratio",
    "battery": "battery_kwh",
    "energy": "energy_kwh_per_100km",
    "accel": "accel_0_100_s",
    "cost": "cost_usd",
}

# The paper's world in miniature, unladen. kW per machine (IWM-SA has two, IWM-DA four),
# energy kWh/100 km, 0-100 km/h s, cost US$. The case study (our model) is 80 kW, ratio 7.94,
# 23.51 kWh, 16.50 kWh/100 km, 8894 US$. Table 6 (least energy within 9.9 s) and Table 7
# (least cost within 16.45 kWh/100 km) pick s2, m1, i1 and d1. Every front covers 16.40-16.60
# kWh/100 km, where the least cost for a given energy is SM-SA 8600 < IWM-SA 8900 < DM-DA
# 9300 < IWM-DA 10900; DM-DA and IWM-DA share 5.5-9.0 s.
# fmt: off
UNLADEN = [
    # point, topology, front kW, rear kW, front ratio, rear ratio, battery, energy, 0-100, cost
    ("s1", "SM-SA", 60, NAN, 7.0, NAN, 22.0, 16.10, 12.0, 8700),  # smallest, leanest, slowest
    ("s2", "SM-SA", 82, NAN, 8.2, NAN, 23.0, 16.30, 9.8, 8600),  # Tables 6 and 7
    ("s3", "SM-SA", 100, NAN, 8.5, NAN, 23.0, 16.60, 8.0, 8900),
    ("m1", "DM-DA", 45, 40, 8.0, 8.0, 23.0, 16.40, 9.0, 9300),  # Tables 6 and 7
    ("m2", "DM-DA", 70, 60, 8.0, 8.0, 23.0, 16.80, 5.0, 10200),  # the quickest of all
    ("i1", "IWM-SA", 40, NAN, NAN, NAN, 21.0, 15.90, 9.6, 8900),  # Tables 6 and 7
    ("i2", "IWM-SA", 60, NAN, NAN, NAN, 21.0, 16.35, 6.5, 9200),
    ("i3", "IWM-SA", 70, NAN, NAN, NAN, 21.0, 16.70, 6.0, 9500),
    ("d1", "IWM-DA", 25, 15, NAN, NAN, 22.0, 15.70, 9.7, 10900),  # Tables 6 and 7
    ("d2", "IWM-DA", 40, 20, NAN, NAN, 22.0, 16.20, 6.0, 11500),
    ("d3", "IWM-DA", 45, 25, NAN, NAN, 22.0, 16.70, 5.5, 12000),
]
# With the full payload: about 1.5 kWh/100 km and 2 s more; IWM-DA loses more energy, so
# IWM-SA leads energy vs 0-100, and SM-SA's quick s3 draws level with IWM-SA on cost vs 0-100.
FULL_PAYLOAD = [
    ("s1", "SM-SA", 60, NAN, 7.0, NAN, 22.0, 17.60, 14.0, 8700),
    ("s2", "SM-SA", 82, NAN, 8.2, NAN, 23.0, 17.80, 11.8, 8600),
    ("s3", "SM-SA", 100, NAN, 8.5, NAN, 23.0, 18.10, 8.5, 8900),
    ("m1", "DM-DA", 45, 40, 8.0, 8.0, 23.0, 17.90, 11.0, 9300),
    ("m2", "DM-DA", 70, 60, 8.0, 8.0, 23.0, 18.30, 7.0, 10200),
    ("i1", "IWM-SA", 40, NAN, NAN, NAN, 21.0, 17.40, 11.6, 8900),
    ("i2", "IWM-SA", 60, NAN, NAN, NAN, 21.0, 17.85, 8.5, 9200),
    ("i3", "IWM-SA", 70, NAN, NAN, NAN, 21.0, 18.20, 8.0, 9500),
    ("d1", "IWM-DA", 25, 15, NAN, NAN, 22.0, 17.65, 11.7, 10900),
    ("d2", "IWM-DA", 40, 20, NAN, NAN, 22.0, 18.10, 8.0, 11500),
    ("d3", "IWM-DA", 45, 25, NAN, NAN, 22.0, 18.60, 7.5, 12000),
]
# fmt: on
PAYLOAD_KG = {"unladen": 0.0, "full_payload": 395.0}


def base_fronts() -> pd.DataFrame:
    """fronts.csv rows of the two lists above (extra column `point` names each design)."""
    parts = []
    for case, rows in (("unladen", UNLADEN), ("full_payload", FULL_PAYLOAD)):
        part = pd.DataFrame(rows, columns=list(COLUMNS))
        part[list(COLUMNS[2:])] = part[list(COLUMNS[2:])].astype(float)
        part.insert(0, "case", case)
        part.insert(1, "payload_kg", PAYLOAD_KG[case])
        parts.append(part)
    fronts = pd.concat(parts, ignore_index=True)
    return fronts.assign(range_nedc_km=180.0, mass_kg=1500.0, feasible=True, on_bound="")


Edits = dict[str, dict | None]


def _set(frame: pd.DataFrame, rows: pd.Series, changes: dict) -> None:
    for name, value in changes.items():
        column = ALIAS.get(name, name)
        if callable(value):
            frame.loc[rows, column] = value(frame.loc[rows, column])
        else:
            frame.loc[rows, column] = value


def edited(
    fronts: pd.DataFrame, case_study: pd.DataFrame, edits: Edits
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """`fronts` and `case_study` with `edits`: {key: changes}. A key is a point ('s1'), a
    topology ('IWM-SA': all its designs) or 'case study', unladen unless prefixed
    'full_payload/'. Changes map a column (or an `ALIAS`) to a value or a function of the old
    values; None drops the designs; a new point needs 'like' (a point to copy)."""
    fronts, case_study = fronts.copy(), case_study.copy()
    for key, changes in edits.items():
        case, _, name = key.rpartition("/")
        case = case or "unladen"
        if name == "case study":
            _set(case_study, case_study["case"] == case, changes)
            continue
        in_case = fronts["case"] == case
        rows = in_case & ((fronts["point"] == name) | (fronts["topology"] == name))
        if changes is None:
            fronts = fronts[~rows].reset_index(drop=True)
        elif rows.any():
            _set(fronts, rows, changes)
        else:
            changes = dict(changes)
            like = fronts[in_case & (fronts["point"] == changes.pop("like"))].assign(point=name)
            assert len(like) == 1, key
            fronts = pd.concat([fronts, like], ignore_index=True)
            _set(fronts, fronts.index == fronts.index[-1], changes)
    return fronts, case_study


def inputs(fronts: pd.DataFrame, case_study: pd.DataFrame, study):
    """The fronts, optimum tables and guidelines the paper's checks read, built from `fronts`
    as `report.write_report` builds them, with `case_study` (`optima.case_study_table`)."""
    fronts = optima.tidy_fronts(fronts)
    tables, guidelines = report.study_tables(study, fronts, case_study, paper.REPORT)
    return fronts, tables, guidelines


def conclusions_of(fronts: pd.DataFrame, case_study: pd.DataFrame, study) -> pd.DataFrame:
    """The paper's conclusions (`paper.REPORT.checks`) indexed by id, on `inputs`."""
    assert paper.REPORT.checks is conclusions
    return conclusions(*inputs(fronts, case_study, study)).set_index("id")


@pytest.fixture(scope="module")
def study():
    return load_study("paper")


@pytest.fixture(scope="module")
def case_study(study):
    """The case-study vehicle evaluated by the real model, once for the module."""
    return optima.case_study_table(study)


@pytest.fixture(scope="module")
def check(study, case_study):
    """check(edits) -> the conclusions on the baseline fronts after `edits`."""

    def run(edits: Edits | None = None) -> pd.DataFrame:
        fronts, cs = edited(base_fronts(), case_study, edits or {})
        return conclusions_of(fronts, cs, study)

    return run


@pytest.fixture(scope="module")
def baseline(check):
    return check()


# ---- the baseline: every claim holds, each exactly once ----


def test_the_scenarios_rest_on_the_case_study_as_the_model_evaluates_it(case_study):
    # the numbers in UNLADEN are set around these; if the model moves, revisit them
    cs = case_study.set_index("case")
    assert cs.loc["unladen", "feasible"]
    assert cs.loc["unladen", "front_kw"] == 80.0
    assert cs.loc["unladen", "front_ratio"] == pytest.approx(7.94, abs=0.01)
    assert cs.loc["unladen", "battery_kwh"] == pytest.approx(23.51, abs=0.01)
    assert cs.loc["unladen", "energy_kwh_per_100km"] == pytest.approx(16.50, abs=0.02)
    assert cs.loc["unladen", "cost_usd"] == pytest.approx(8894, abs=5)


def test_every_claim_appears_once(baseline):
    assert list(baseline.index) == list(CLAIMS)
    assert baseline.index.is_unique
    assert baseline["holds"].map(type).eq(bool).all()


@pytest.mark.parametrize("claim", list(CLAIMS))
def test_claim_holds_on_the_baseline(baseline, claim):
    row = baseline.loc[claim]
    assert row["holds"], row["ours"]
    assert row["why_not"] == ""
    assert not row["note"].startswith("cannot be checked")


# ---- one edit each that contradicts a claim (some also show what a claim does not read) ----

SCENARIOS = [
    # a 40 kW SM-SA is not "about 60 kW"
    pytest.param({"s1": {"kw": 40}}, {"sm_sa_smallest_machine": False}, id="smallest-40kW"),
    # the smallest machine uses more energy than s2
    pytest.param(
        {"s1": {"energy": 16.35}}, {"sm_sa_smallest_machine": False}, id="smallest-not-leanest"
    ),
    # the 100 kW s3 becomes the slowest SM-SA
    pytest.param(
        {"s3": {"accel": 12.5}}, {"sm_sa_smallest_machine": False}, id="smallest-not-slowest"
    ),
    # IWM-SA's i1 at 8500 undercuts SM-SA for every energy and on the cheapest design
    pytest.param(
        {"i1": {"cost": 8500}},
        {
            "sm_sa_cheapest_for_efficiency_but_slowest": False,
            "sm_sa_best_energy_vs_cost": False,
            "sm_sa_cheapest_at_energy_benchmark": False,
            "iwm_sa_vs_sm_sa": False,
            "guide_cheap": False,
            "dm_da_dear_for_energy": True,
        },
        id="iwm-sa-cheapest",
    ),
    # a quick SM-SA (5.8 s) leaves IWM-SA (6.0 s) the slowest when quickest
    pytest.param(
        {"s3": {"accel": 5.8}},
        {"sm_sa_cheapest_for_efficiency_but_slowest": False},
        id="sm-sa-not-slowest",
    ),
    # DM-DA at 8700 for 16.40 kWh/100 km: between SM-SA and IWM-SA for a given energy
    pytest.param(
        {"m1": {"cost": 8700}},
        {
            "dm_da_dear_for_energy": False,
            "sm_sa_best_energy_vs_cost": False,
            "sm_sa_cheapest_for_efficiency_but_slowest": True,
        },
        id="dm-da-second-cheapest",
    ),
    # SM-SA's Table 7 optimum has the case study's 80 kW: not larger (but within 5 %)
    pytest.param(
        {"s2": {"kw": 80}},
        {"table7_sm_sa_slightly_larger_motor": False, "sm_sa_is_optimised_case_study": True},
        id="sm-sa-80kW",
    ),
    # 90 kW is more than 10 % (and 5 %) above 80
    pytest.param(
        {"s2": {"kw": 90}},
        {"table7_sm_sa_slightly_larger_motor": False, "sm_sa_is_optimised_case_study": False},
        id="sm-sa-90kW",
    ),
    # 88 kW: "slightly larger" for Table 7 still, but not "keeps the 80 kW" for Table 6
    pytest.param(
        {"s2": {"kw": 88}},
        {"table7_sm_sa_slightly_larger_motor": True, "sm_sa_is_optimised_case_study": False},
        id="sm-sa-88kW",
    ),
    # a 24 kWh pack is larger than the case study's 23.51 kWh
    pytest.param(
        {"s2": {"battery": 24.0}},
        {"table7_sm_sa_slightly_larger_motor": False, "sm_sa_is_optimised_case_study": False},
        id="sm-sa-larger-battery",
    ),
    # a ratio below the case study's 7.94, and one more than 10 % above it
    pytest.param({"s2": {"ratio": 7.5}}, {"sm_sa_is_optimised_case_study": False}, id="ratio-7.5"),
    pytest.param({"s2": {"ratio": 9.0}}, {"sm_sa_is_optimised_case_study": False}, id="ratio-9"),
    # IWM-SA 4 s slower throughout: its quickest takes 10 s
    pytest.param(
        {"IWM-SA": {"accel": lambda a: a + 4.0}},
        {"accel_benchmark_reachable": False},
        id="iwm-sa-misses-9.9s",
    ),
    # IWM-DA's Table 6 optimum has 2 x 20 + 2 x 15 = 70 kW
    pytest.param({"d1": {"kw": 20}}, {"power_at_benchmark": False}, id="iwm-da-70kW"),
    # 2 x 24.8 + 2 x 15 = 79.6 kW rounds to 80 (the paper's precision)
    pytest.param({"d1": {"kw": 24.8}}, {"power_at_benchmark": True}, id="iwm-da-79.6kW"),
    # IWM-SA's Table 6 optimum is leaner than IWM-DA's
    pytest.param(
        {"i1": {"energy": 15.6}},
        {
            "iwm_da_best_energy_at_benchmark": False,
            "guide_pure_energy": False,
            "iwm_sa_vs_sm_sa": True,
        },
        id="iwm-sa-leanest-at-9.9s",
    ),
    # a lean but slow (11 s) IWM-SA: best for pure energy, but not in Table 6
    pytest.param(
        {"i0": {"like": "i1", "energy": 15.5, "accel": 11.0, "cost": 8800}},
        {"guide_pure_energy": False, "iwm_da_best_energy_at_benchmark": True},
        id="iwm-sa-leanest-but-slow",
    ),
    # IWM-DA at 16.10 is only 2.4 % leaner than the case study
    pytest.param({"d1": {"energy": 16.1}}, {"iwm_da_3pct_better": False}, id="iwm-da-2.4pct"),
    # DM-DA leaner than everything at every speed: neither in-wheel topology is best
    pytest.param(
        {"m1": {"energy": 15.0}, "m2": {"energy": 15.5}},
        {"in_wheel_best_energy_vs_accel": False, "iwm_da_best_energy_vs_accel": False},
        id="dm-da-best-energy-vs-accel",
    ),
    # IWM-SA leaner by 0.6-0.8 kWh/100 km: still in-wheel, but not IWM-DA
    pytest.param(
        {"i1": {"energy": 15.3}, "i2": {"energy": 15.6}, "i3": {"energy": 15.9}},
        {"in_wheel_best_energy_vs_accel": True, "iwm_da_best_energy_vs_accel": False},
        id="iwm-sa-best-energy-vs-accel",
    ),
    # a cheap thirsty IWM-SA (16.9 kWh/100 km): cheapest design, but not in Table 7
    pytest.param(
        {"i4": {"like": "i1", "energy": 16.9, "accel": 12.0, "cost": 8400}},
        {"guide_cheap": False, "sm_sa_cheapest_at_energy_benchmark": True},
        id="iwm-sa-cheapest-but-thirsty",
    ),
    # SM-SA's Table 7 optimum 6.7 % cheaper than the case study; and 0.2 % (s1 out of the way)
    pytest.param({"s2": {"cost": 8300}}, {"sm_sa_cost_vs_case_study": False}, id="sm-sa-6.7pct"),
    pytest.param(
        {"s1": {"cost": 9000}, "s2": {"cost": 8880}},
        {"sm_sa_cost_vs_case_study": False},
        id="sm-sa-0.2pct",
    ),
    # IWM-SA 3.2 % dearer than the case study, and 1.6 % cheaper
    pytest.param({"i1": {"cost": 9180}}, {"iwm_sa_cost_vs_case_study": False}, id="iwm-sa-3.2pct"),
    pytest.param(
        {"i1": {"cost": 8750}}, {"iwm_sa_cost_vs_case_study": False}, id="iwm-sa-minus-1.6pct"
    ),
    # IWM-DA only 12 % dearer than the case study (still the dearest)
    pytest.param({"d1": {"cost": 10000}}, {"iwm_da_cost_vs_case_study": False}, id="iwm-da-12pct"),
    # DM-DA's optimum (both tables) dearer than IWM-DA's
    pytest.param(
        {"m1": {"cost": 11000}},
        {"iwm_da_cost_vs_case_study": False, "iwm_da_most_expensive_at_accel_benchmark": False},
        id="dm-da-dearest",
    ),
    # a lean dear DM-DA becomes its Table 6 optimum only (Table 7 still picks m1)
    pytest.param(
        {"m3": {"like": "m1", "energy": 16.35, "accel": 9.5, "cost": 11000}},
        {"iwm_da_most_expensive_at_accel_benchmark": False, "iwm_da_cost_vs_case_study": True},
        id="dm-da-dearest-at-9.9s",
    ),
    # the case study at 16.35 is leaner than DM-DA's Table 6 optimum (16.40); no DM-DA design
    # could be both Table 7's (<= 16.45) and slower than 9.9 s yet quicker than SM-SA's 9.8 s
    pytest.param(
        {"case study": {"energy": 16.35}},
        {"dm_da_improves_on_sm_sa": False},
        id="case-study-leaner-than-dm-da",
    ),
    # DM-DA's Table 7 optimum (9.85 s) slower than SM-SA's (9.8 s)
    pytest.param({"m1": {"accel": 9.85}}, {"dm_da_improves_on_sm_sa": False}, id="dm-da-slower"),
    # the quick DM-DA costs 12500: more than IWM-DA's 12000 at 5.5 s (cheaper elsewhere)
    pytest.param(
        {"m2": {"cost": 12500}},
        {"dm_da_cheaper_than_iwm_da_for_accel": False},
        id="dm-da-dearer-when-quick",
    ),
    # SM-SA's Table 7 optimum at 8000: IWM-SA's 8900 is 11 % dearer, not slightly
    pytest.param({"s2": {"cost": 8000}}, {"iwm_sa_vs_sm_sa": False}, id="iwm-sa-11pct-dearer"),
    # IWM-SA's Table 7 optimum (9.85 s) slower than SM-SA's (9.8 s)
    pytest.param({"i1": {"accel": 9.85}}, {"iwm_sa_vs_sm_sa": False}, id="iwm-sa-slower"),
    # i1 at 16.40: IWM-SA's Table 6 optimum is i2 (16.35), thirstier than SM-SA's 16.30
    pytest.param({"i1": {"energy": 16.4}}, {"iwm_sa_vs_sm_sa": False}, id="iwm-sa-thirstier"),
    # SM-SA quickest (4.5 s)
    pytest.param({"s3": {"accel": 4.5}}, {"guide_pure_performance": False}, id="sm-sa-quickest"),
    # IWM-SA 1000 US$ dearer throughout: DM-DA leads cost vs 0-100
    pytest.param(
        {"IWM-SA": {"cost": lambda c: c + 1000}},
        {"guide_cheap_performance": False},
        id="iwm-sa-dearer",
    ),
    # IWM-DA 2000 US$ cheaper throughout: among the two best all-round
    pytest.param(
        {"IWM-DA": {"cost": lambda c: c - 2000}},
        {"guide_all_round": False},
        id="iwm-da-cheaper",
    ),
    # the full payload's designs perform as unladen: no best topology changes
    pytest.param(
        {f"full_payload/{p}": {"energy": e, "accel": a} for p, *_, e, a, _ in UNLADEN},
        {"payload_changes_results": False},
        id="payload-changes-nothing",
    ),
    # with the full payload IWM-DA stays lean: best energy vs 0-100
    pytest.param(
        {"full_payload/IWM-DA": {"energy": lambda e: e - 0.5}},
        {"payload_iwm_sa_best_energy_vs_accel": False},
        id="payload-iwm-da-best",
    ),
    # with the full payload IWM-DA falls behind SM-SA: IWM-SA best, but IWM-DA not second
    pytest.param(
        {"full_payload/IWM-DA": {"energy": lambda e: e + 0.5}},
        {"payload_iwm_sa_best_energy_vs_accel": False},
        id="payload-iwm-da-not-second",
    ),
    # with the full payload SM-SA 1000 US$ dearer: 8 % above IWM-SA for a given energy
    pytest.param(
        {"full_payload/SM-SA": {"cost": lambda c: c + 1000}},
        {"payload_sm_sa_still_energy_vs_cost": False},
        id="payload-sm-sa-8pct-dearer",
    ),
    # with the full payload IWM-SA 200 US$ dearer: still second on cost vs 0-100, but its
    # hypervolume 7.7 % below SM-SA's
    pytest.param(
        {"full_payload/IWM-SA": {"cost": lambda c: c + 200}},
        {"payload_iwm_sa_like_sm_sa_accel_vs_cost": False},
        id="payload-iwm-sa-apart",
    ),
    # with the full payload DM-DA 600 US$ cheaper: it leads cost vs 0-100, IWM-SA is third
    # (still within 2 % of SM-SA)
    pytest.param(
        {"full_payload/DM-DA": {"cost": lambda c: c - 600}},
        {"payload_iwm_sa_like_sm_sa_accel_vs_cost": False},
        id="payload-iwm-sa-third",
    ),
]


@pytest.mark.parametrize(("edits", "expected"), SCENARIOS)
def test_an_edit_decides_the_claim(check, edits, expected):
    checks = check(edits)
    for claim, holds in expected.items():
        row = checks.loc[claim]
        assert row["holds"] == holds, f"{claim}: {row['ours']}"
        assert not row["note"].startswith("cannot be checked"), row["note"]
        assert (row["why_not"] == "") is holds


def test_every_claim_is_shown_to_fail():
    failing = {c for p in SCENARIOS for c, holds in p.values[1].items() if not holds}
    assert failing == set(CLAIMS)


# ---- missing inputs ----

NEEDS_TABLES = [
    "table7_sm_sa_slightly_larger_motor",
    "power_at_benchmark",
    "iwm_da_best_energy_at_benchmark",
    "iwm_da_3pct_better",
    "sm_sa_is_optimised_case_study",
    "sm_sa_cheapest_at_energy_benchmark",
    "sm_sa_cost_vs_case_study",
    "iwm_sa_cost_vs_case_study",
    "iwm_da_cost_vs_case_study",
    "iwm_da_most_expensive_at_accel_benchmark",
    "dm_da_improves_on_sm_sa",
    "iwm_sa_vs_sm_sa",
]
NO_FULL_PAYLOAD = {f"full_payload/{t}": None for t in PAPER_TOPOLOGIES}


MISSING = [
    # no DM-DA front: no DM-DA optimum, nothing to compare with it; the claims that rank
    # the fronts rank the others (DM-DA is not the quickest, not every topology reaches
    # 9.9 s)
    pytest.param(
        {"DM-DA": None, "full_payload/DM-DA": None},
        [*NEEDS_TABLES, "dm_da_dear_for_energy", "dm_da_cheaper_than_iwm_da_for_accel"],
        ["accel_benchmark_reachable", "guide_pure_performance"],
        id="no-dm-da",
    ),
    # no SM-SA front unladen
    pytest.param(
        {"SM-SA": None},
        [*NEEDS_TABLES, "sm_sa_smallest_machine", "dm_da_dear_for_energy"],
        [
            "sm_sa_cheapest_for_efficiency_but_slowest",
            "sm_sa_best_energy_vs_cost",
            "guide_cheap",
            "guide_all_round",
        ],
        id="no-sm-sa",
    ),
    # the case study cannot complete its runs unladen: every claim measured against it
    pytest.param(
        {"case study": {"feasible": False}},
        [
            "table7_sm_sa_slightly_larger_motor",
            "sm_sa_is_optimised_case_study",
            "dm_da_improves_on_sm_sa",
            "iwm_da_3pct_better",
            "sm_sa_cost_vs_case_study",
            "iwm_sa_cost_vs_case_study",
            "iwm_da_cost_vs_case_study",
        ],
        [],
        id="no-case-study",
    ),
    # IWM-DA's designs all leaner than DM-DA's leanest (16.40): no energy range in common
    pytest.param(
        {"d2": {"energy": 15.8}, "d3": {"energy": 15.9}},
        [
            "sm_sa_cheapest_for_efficiency_but_slowest",
            "dm_da_dear_for_energy",
            "sm_sa_best_energy_vs_cost",
        ],
        [],
        id="no-shared-energy",
    ),
    # no full-payload design: nothing to rank with the full payload
    pytest.param(
        NO_FULL_PAYLOAD,
        [
            "payload_sm_sa_still_energy_vs_cost",
            "payload_iwm_sa_like_sm_sa_accel_vs_cost",
            "payload_changes_results",
        ],
        ["payload_iwm_sa_best_energy_vs_accel"],
        id="no-full-payload",
    ),
]


@pytest.mark.parametrize(("edits", "unchecked", "does_not_hold"), MISSING)
def test_a_claim_without_its_inputs_does_not_hold(check, edits, unchecked, does_not_hold):
    checks = check(edits)
    assert list(checks.index) == list(CLAIMS)
    for claim in unchecked:
        row = checks.loc[claim]
        assert not row["holds"], claim
        assert row["note"].startswith("cannot be checked"), f"{claim}: {row['note']}"
        assert row["ours"] == "-"
        assert row["why_not"] != ""
    for claim in does_not_hold:  # false, whether or not it says it cannot be checked
        assert not checks.loc[claim, "holds"], claim
    others = checks.drop(index=[*unchecked, *does_not_hold])
    assert not others["note"].str.startswith("cannot be checked").any()


# ---- inputs that leave a claim unchecked ----


def test_fronts_with_no_common_0_100_range_cannot_be_checked(check):
    # IWM-DA's designs all slower (9.4-9.7 s) than DM-DA's slowest (9.0 s)
    row = check({"d2": {"accel": 9.5}, "d3": {"accel": 9.4}}).loc[
        "dm_da_cheaper_than_iwm_da_for_accel"
    ]
    assert not row["holds"] and row["note"].startswith("cannot be checked")


def test_payload_changes_needs_full_payload_designs(check):
    assert not check(NO_FULL_PAYLOAD).loc["payload_changes_results", "holds"]


def test_claims_relative_to_the_case_study_need_the_case_study(check):
    checks = check({"case study": {"feasible": False}})
    for claim in (
        "iwm_da_3pct_better",
        "sm_sa_cost_vs_case_study",
        "iwm_sa_cost_vs_case_study",
        "iwm_da_cost_vs_case_study",
    ):
        assert checks.loc[claim, "note"].startswith("cannot be checked"), claim


# ---- what cannot be checked, and what is a bug ----


def test_a_missing_table_or_optimum_cannot_be_checked(study, case_study):
    fronts, tables, guidelines = inputs(base_fronts(), case_study, study)
    without_table7 = {k: v for k, v in tables.items() if k != "table7"}
    checks = conclusions(fronts, without_table7, guidelines).set_index("id")
    row = checks.loc["sm_sa_cheapest_at_energy_benchmark"]
    assert not row["holds"] and row["note"].startswith("cannot be checked: no table7 table; ")
    assert checks.loc["guide_cheap", "holds"]  # reads the guidelines only
    # a study without IWM-DA: no IWM-DA optimum to compare
    three = study.with_changes(
        topologies=["SM-SA", "DM-DA", "IWM-SA"],
        bounds={k: v for k, v in study.bounds.items() if k != "IWM-DA"},
    )
    fronts, tables, guidelines = inputs(base_fronts(), case_study, three)
    row = conclusions(fronts, tables, guidelines).set_index("id").loc["iwm_da_3pct_better"]
    assert not row["holds"]
    assert row["note"].startswith("cannot be checked: table6 unladen: no optimum for IWM-DA; ")


def test_a_claim_that_raises_cannot_check_is_reported_and_any_other_error_propagates(
    study, case_study
):
    data = inputs(base_fronts(), case_study, study)

    def needs_table8(d):
        return "", bool(d.optima("table8").empty)

    def misspelt(d):
        return "", bool(d.optima("table6")["energy_kwh_per_100kn"].min() > 0)

    def unchecked(d):
        raise CannotCheck("no such front")

    claims = {
        "needs_table8": Claim("Table 8", "a claim", "a quantity", needs_table8, "a note"),
        "unchecked": Claim("Fig. 1", "a claim", "a quantity", unchecked, "a note"),
    }
    checks = conclusions(*data, claims=claims).set_index("id")
    assert checks.loc["needs_table8", "note"] == "cannot be checked: no table8 table; a note"
    assert checks.loc["unchecked", "note"] == "cannot be checked: no such front; a note"
    assert not checks["holds"].any() and (checks["ours"] == "-").all()
    typo = {"misspelt": Claim("Table 6", "a claim", "a quantity", misspelt, "a note")}
    with pytest.raises(KeyError, match="energy_kwh_per_100kn"):
        conclusions(*data, claims=typo)
    assert not issubclass(CannotCheck, KeyError)
