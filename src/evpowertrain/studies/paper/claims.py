"""The paper's conclusions, each checked on our numbers: 29 claims, each a function of the
report's fronts, optimum tables and guidelines that returns our values (as text) and whether
the claim holds. A claim whose inputs are missing raises `CannotCheck` and does not hold; any
other error, such as a misspelt column, is a bug and propagates."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import NamedTuple

import numpy as np
import pandas as pd

from evpowertrain.reporting.front_figures import front_2d
from evpowertrain.reporting.guidelines import topology_scores
from evpowertrain.reporting.optima import CASE_STUDY, OPTIMUM
from evpowertrain.studies.paper.reference import (
    ACCEL_BENCHMARK_S,
    FULL_PAYLOAD_CASE,
    PAPER_CASE,
    PAPER_TOPOLOGIES,
)

#: "about X %": within ABOUT_PP percentage points or ABOUT_SHARE of X, whichever is larger.
ABOUT_PP, ABOUT_SHARE = 2.0, 0.25
#: "slightly": within this share of the reference (ratio, cost).
SLIGHTLY = 0.10
#: "not significantly different" / "still significant": hypervolumes within this % of each other.
SIGNIFICANT_PCT = 5.0


class CannotCheck(Exception):
    """A claim's inputs are missing (no such table, optimum, front or guideline row)."""


def _about(ours: float, paper: float) -> bool:
    return bool(abs(ours - paper) <= max(ABOUT_PP, ABOUT_SHARE * abs(paper)))


def _pct(v: float) -> str:
    return f"{v:+.1f} %"


class _Data:
    """Look-ups into the tables the checks read; each raises `CannotCheck` when what it looks
    up is missing."""

    def __init__(
        self,
        fronts: pd.DataFrame,
        tables: Mapping[str, pd.DataFrame],
        guidelines: pd.DataFrame,
    ) -> None:
        self.fronts, self.tables, self.guidelines = fronts, tables, guidelines

    def table(self, name: str) -> pd.DataFrame:
        if name not in self.tables:
            raise CannotCheck(f"no {name} table")
        return self.tables[name]

    def optima(self, name: str, case: str = PAPER_CASE) -> pd.DataFrame:
        """The optima of table `name` by topology: one found for every topology in it and for
        each of the paper's."""
        t = self.table(name)
        rows = t[(t["case"] == case) & (t["design"] == OPTIMUM)].set_index("topology")
        absent = [topo for topo in PAPER_TOPOLOGIES if topo not in rows.index]
        missing = [*rows.index[~rows["found"].astype(bool)], *absent]
        if missing:
            raise CannotCheck(f"{name} {case}: no optimum for {', '.join(missing)}")
        return rows

    def optimum(self, name: str, topology: str, case: str = PAPER_CASE) -> pd.Series:
        """The optimum of `topology` in table `name` (`optima`)."""
        return self.optima(name, case).loc[[topology]].iloc[0]

    def case_study(self, name: str, case: str = PAPER_CASE) -> pd.Series:
        t = self.table(name)
        rows = t[(t["case"] == case) & (t["design"] == CASE_STUDY) & t["found"].astype(bool)]
        if rows.empty:
            raise CannotCheck(f"{name} {case}: no feasible case-study row")
        return rows.iloc[0]

    def guide(self, objectives: str, case: str = PAPER_CASE) -> pd.Series:
        g = self.guidelines
        rows = g[(g["case"] == case) & (g["objectives"] == objectives)]
        if rows.empty:
            raise CannotCheck(f"guidelines: no {objectives} row for {case}")
        return rows.iloc[0]

    def scores(self, objectives: str, case: str, *topologies: str) -> pd.Series:
        """`topology_scores` of 'energy+cost' etc. (hypervolume per topology), with a score
        for each of `topologies`."""
        values, _ = topology_scores(self.fronts, objectives.split("+"), case)
        return _having(values, *topologies, what=f"{case} {objectives} scores")

    def points(self, case: str = PAPER_CASE) -> pd.DataFrame:
        f = self.fronts
        return f[(f["case"] == case) & f["feasible"].astype(bool)]


def _having(values: pd.Series, *topologies: str, what: str) -> pd.Series:
    """`values` (by topology), if it has a value for each of `topologies`."""
    missing = [t for t in topologies if t not in values.index]
    if missing:
        raise CannotCheck(f"{what}: no {', '.join(missing)}")
    return values


#: Our values as text, and whether the claim holds on them.
Verdict = tuple[str, bool]
Check = Callable[[_Data], Verdict]


def _ranking(row: pd.Series) -> str:
    return f"{row['ranking']} ({row['values']})"


def _reach_benchmark(d: _Data) -> Verdict:
    best = d.points().groupby("topology")["accel_0_100_s"].min()
    ours = "; ".join(f"{t} {v:.2f} s" for t, v in best.items())
    every = set(best.index) >= set(PAPER_TOPOLOGIES)
    return ours, bool(every and (best <= ACCEL_BENCHMARK_S).all())


def _power_at_benchmark(d: _Data) -> Verdict:
    kw = d.optima("table6")["total_kw"]
    return "; ".join(f"{t} {v:.1f} kW" for t, v in kw.items()), bool((kw.round() >= 80).all())


def _iwm_da_best_energy(d: _Data) -> Verdict:
    e = d.optima("table6")["energy_kwh_per_100km"]
    ours = "; ".join(f"{t} {v:.2f}" for t, v in e.sort_values().items())
    return ours, e.idxmin() == "IWM-DA"


def _iwm_da_vs_case_study(d: _Data) -> Verdict:
    d.case_study("table6")  # cannot be checked without a feasible case study
    pct = d.optimum("table6", "IWM-DA")["vs_case_study_pct"]
    return f"IWM-DA {_pct(pct)}", bool(pct < -3.0)


def _sm_sa_like_case_study(d: _Data) -> Verdict:
    sm, cs = d.optimum("table6", "SM-SA"), d.case_study("table6")
    kw_ok = abs(sm["front_kw"] / cs["front_kw"] - 1.0) <= 0.05
    ratio_ok = cs["front_ratio"] < sm["front_ratio"] <= (1 + SLIGHTLY) * cs["front_ratio"]
    battery_ok = sm["battery_kwh"] < cs["battery_kwh"]
    ours = (
        f"{sm['front_kw']:.1f} kW (case study {cs['front_kw']:g}), ratio {sm['front_ratio']:.2f} "
        f"({cs['front_ratio']:.2f}), battery {sm['battery_kwh']:.2f} kWh "
        f"({cs['battery_kwh']:.2f})"
    )
    return ours, bool(kw_ok and ratio_ok and battery_ok)


def _best_is(
    objectives: str, best: str, case: str = PAPER_CASE, runner_up: str | None = None
) -> Check:
    def check(d: _Data) -> Verdict:
        row = d.guide(objectives, case)
        ok = row["best"] == best and (runner_up is None or row["runner_up"] == runner_up)
        return _ranking(row), bool(ok)

    return check


def _in_wheel_best(d: _Data) -> Verdict:
    row = d.guide("energy+accel")
    return _ranking(row), row["best"] in ("IWM-SA", "IWM-DA")


def _table7_cheapest(d: _Data) -> Verdict:
    t = d.optima("table7")
    cost = t["cost_usd"].sort_values()
    return "; ".join(f"{k} {v:.0f} US$" for k, v in cost.items()), cost.index[0] == "SM-SA"


def _table7_vs_case_study(topo: str, paper_pct: float, most_expensive: bool = False) -> Check:
    def check(d: _Data) -> Verdict:
        d.case_study("table7")  # cannot be checked without a feasible case study
        t = d.optima("table7")
        pct = d.optimum("table7", topo)["vs_case_study_pct"]
        ok = _about(pct, paper_pct)
        ours = f"{topo} {_pct(pct)}"
        if most_expensive:
            ok = ok and t["cost_usd"].idxmax() == topo
            ours += f"; most expensive: {t['cost_usd'].idxmax()}"
        return ours, bool(ok)

    return check


def _iwm_da_most_expensive_at_benchmark(d: _Data) -> Verdict:
    cost = d.optima("table6")["cost_usd"].sort_values(ascending=False)
    return "; ".join(f"{k} {v:.0f} US$" for k, v in cost.items()), cost.index[0] == "IWM-DA"


def cheapest_by_accel(points: pd.DataFrame, levels: np.ndarray) -> pd.Series:
    """Least cost (US$) of the designs in `points` reaching 100 km/h within each of `levels`
    (s); NaN where none does."""
    front = front_2d(points, ["accel", "cost"]).sort_values("accel_0_100_s")
    front = front.assign(cost_usd=front["cost_usd"].cummin())
    grid = pd.DataFrame({"accel_0_100_s": np.asarray(levels, float)})
    found = pd.merge_asof(grid, front[["accel_0_100_s", "cost_usd"]], on="accel_0_100_s")
    return found.set_index("accel_0_100_s")["cost_usd"]


def _dm_da_cheaper_than_iwm_da(d: _Data, levels: int = 25) -> Verdict:
    pts = d.points()
    dm, iw = pts[pts["topology"] == "DM-DA"], pts[pts["topology"] == "IWM-DA"]
    if dm.empty or iw.empty:
        raise CannotCheck("no DM-DA or IWM-DA front")
    lo = max(dm["accel_0_100_s"].min(), iw["accel_0_100_s"].min())
    hi = min(dm["accel_0_100_s"].max(), iw["accel_0_100_s"].max())
    if not hi >= lo:
        raise CannotCheck("the DM-DA and IWM-DA fronts share no 0-100 km/h range")
    grid = np.linspace(lo, hi, levels)
    saving = cheapest_by_accel(iw, grid) - cheapest_by_accel(dm, grid)
    share = float((saving > 0).mean())
    ours = (
        f"DM-DA cheaper at {share:.0%} of {levels} levels {lo:.2f}-{hi:.2f} s, by "
        f"{saving.min():.0f} to {saving.max():.0f} US$"
    )
    return ours, bool((saving > 0).all())


def _iwm_sa_vs_sm_sa(d: _Data) -> Verdict:
    iw6, sm6 = d.optimum("table6", "IWM-SA"), d.optimum("table6", "SM-SA")
    iw7, sm7 = d.optimum("table7", "IWM-SA"), d.optimum("table7", "SM-SA")
    extra = iw7["cost_usd"] / sm7["cost_usd"] - 1.0
    faster = iw7["accel_0_100_s"] < sm7["accel_0_100_s"]
    leaner = iw6["energy_kwh_per_100km"] < sm6["energy_kwh_per_100km"]
    ours = (
        f"Table 7 cost {_pct(100 * extra)}, 0-100 {iw7['accel_0_100_s']:.2f} s "
        f"vs {sm7['accel_0_100_s']:.2f} s; Table 6 energy "
        f"{iw6['energy_kwh_per_100km']:.2f} vs {sm6['energy_kwh_per_100km']:.2f} kWh/100 km"
    )
    return ours, bool(0 < extra <= SLIGHTLY and faster and leaner)


def cost_at_energy(points: pd.DataFrame, levels: np.ndarray) -> pd.DataFrame:
    """Least powertrain cost (US$) per topology among its front designs that use at most each of
    `levels` (kWh/100 km): the lowest cost achievable for a given energy, as Table 7 takes it
    at 16.45. Rows: levels; columns: topologies; NaN where no design is that lean."""
    out = {}
    for topo, group in points.groupby("topology"):
        front = group.sort_values("energy_kwh_per_100km")
        curve = pd.DataFrame(
            {
                "energy_kwh_per_100km": front["energy_kwh_per_100km"].to_numpy(float),
                "cost_usd": front["cost_usd"].cummin().to_numpy(float),
            }
        )
        grid = pd.DataFrame({"energy_kwh_per_100km": np.asarray(levels, float)})
        found = pd.merge_asof(grid, curve, on="energy_kwh_per_100km")
        out[topo] = found["cost_usd"].to_numpy()
    return pd.DataFrame(out, index=pd.Index(np.asarray(levels, float), name="energy_kwh_per_100km"))


def _cost_at_equal_energy(d: _Data, case: str, *topologies: str) -> tuple[str, pd.Series]:
    """Mean least cost for a given energy over the energy range every topology's front covers
    (20 levels), by topology, cheapest first, as text and as a ranking with a value for each
    of `topologies`."""
    pts = d.points(case)
    spans = pts.groupby("topology")["energy_kwh_per_100km"].agg(["min", "max"])
    lo, hi = spans["min"].max(), spans["max"].min()
    if not hi >= lo:
        raise CannotCheck(f"{case}: the topologies' fronts share no energy range")
    table = cost_at_energy(pts, np.linspace(lo, hi, 20)).dropna()
    mean = _having(table.mean().sort_values(), *topologies, what=f"{case} least costs")
    text = " < ".join(f"{t} {v:.0f}" for t, v in mean.items())
    return f"mean least US$ for a given energy, {lo:.2f}-{hi:.2f} kWh/100 km: {text}", mean


def _sm_sa_best_at_equal_energy(d: _Data) -> Verdict:
    text, mean = _cost_at_equal_energy(d, PAPER_CASE)
    hv = d.guide("energy+cost")
    ok = list(mean.index[:2]) == ["SM-SA", "IWM-SA"]
    return f"{text}; 2-D hypervolume: {_ranking(hv)}", bool(ok)


def _still_significant(d: _Data) -> Verdict:
    text, mean = _cost_at_equal_energy(d, FULL_PAYLOAD_CASE, "SM-SA")
    gap = 100 * (mean["SM-SA"] / mean.min() - 1)
    return f"{text}; SM-SA {gap:.1f} % above the cheapest", bool(gap <= SIGNIFICANT_PCT)


def _not_significantly_different(d: _Data) -> Verdict:
    row = d.guide("accel+cost", FULL_PAYLOAD_CASE)
    hv = d.scores("accel+cost", FULL_PAYLOAD_CASE, "IWM-SA", "SM-SA")
    ranked = row["ranking"].split(" > ")
    gap = 100 * abs(hv["IWM-SA"] - hv["SM-SA"]) / max(hv["IWM-SA"], hv["SM-SA"])
    ok = "IWM-SA" in ranked[:2] and gap <= SIGNIFICANT_PCT
    return f"{_ranking(row)}; IWM-SA and SM-SA {gap:.1f} % apart", bool(ok)


def _all_round(d: _Data) -> Verdict:
    row = d.guide("energy+accel+cost")
    return _ranking(row), {row["best"], row["runner_up"]} == {"IWM-SA", "SM-SA"}


def _payload_changes(d: _Data) -> Verdict:
    g = d.guidelines
    best = g.pivot_table(index="objectives", columns="case", values="best", aggfunc="first")
    for case in (PAPER_CASE, FULL_PAYLOAD_CASE):
        if case not in best or (best[case].fillna("") == "").any():
            raise CannotCheck(f"guidelines: no best topology for {case}")
    changed = best.index[best[PAPER_CASE] != best[FULL_PAYLOAD_CASE]]
    return (
        "best changes for: " + (", ".join(changed) or "none"),
        bool(len(changed)),
    )


def _dm_da_vs_sm_sa(d: _Data) -> Verdict:
    dm6, cs = d.optimum("table6", "DM-DA"), d.case_study("table6")
    dm7, sm7 = d.optimum("table7", "DM-DA"), d.optimum("table7", "SM-SA")
    leaner = dm6["energy_kwh_per_100km"] < cs["energy_kwh_per_100km"]
    faster = dm7["accel_0_100_s"] < sm7["accel_0_100_s"]
    ours = (
        f"Table 6 energy {dm6['energy_kwh_per_100km']:.2f} vs case study "
        f"{cs['energy_kwh_per_100km']:.2f}; Table 7 0-100 {dm7['accel_0_100_s']:.2f} "
        f"vs SM-SA {sm7['accel_0_100_s']:.2f} s"
    )
    return ours, bool(leaner and faster)


def _sm_sa_smallest_machine(d: _Data) -> Verdict:
    pts = d.points()
    sm = pts[pts["topology"] == "SM-SA"]
    if sm.empty:
        raise CannotCheck("no SM-SA front")
    small = sm.iloc[int(sm["front_kw"].argmin())]
    leanest = small["energy_kwh_per_100km"] <= sm["energy_kwh_per_100km"].min() + 1e-9
    slowest = small["accel_0_100_s"] >= sm["accel_0_100_s"].max() - 1e-9
    ours = (
        f"{small['front_kw']:.1f} kW, {small['accel_0_100_s']:.2f} s, "
        f"{small['energy_kwh_per_100km']:.2f} kWh/100 km (SM-SA front: "
        f"{sm['energy_kwh_per_100km'].min():.2f}-{sm['energy_kwh_per_100km'].max():.2f} kWh/100 "
        f"km, {sm['accel_0_100_s'].min():.2f}-{sm['accel_0_100_s'].max():.2f} s)"
    )
    return ours, bool(_about(small["front_kw"], 60.0) and leanest and slowest)


def _sm_sa_cheap_but_slow(d: _Data) -> Verdict:
    text, mean = _cost_at_equal_energy(d, PAPER_CASE)
    quickest = d.points().groupby("topology")["accel_0_100_s"].min().sort_values()
    slow = "; quickest 0-100 per topology: " + ", ".join(
        f"{t} {v:.2f} s" for t, v in quickest.items()
    )
    return text + slow, bool(mean.index[0] == "SM-SA" and quickest.index[-1] == "SM-SA")


def _dm_da_dear_for_energy(d: _Data) -> Verdict:
    text, mean = _cost_at_equal_energy(d, PAPER_CASE, "DM-DA", "SM-SA", "IWM-SA")
    return text, bool(mean["DM-DA"] > mean["SM-SA"] and mean["DM-DA"] > mean["IWM-SA"])


def _table7_sm_sa_like_case_study(d: _Data) -> Verdict:
    sm, cs = d.optimum("table7", "SM-SA"), d.case_study("table7")
    larger = cs["front_kw"] < sm["front_kw"] <= (1 + SLIGHTLY) * cs["front_kw"]
    smaller_battery = sm["battery_kwh"] < cs["battery_kwh"]
    ours = (
        f"{sm['front_kw']:.1f} kW (case study {cs['front_kw']:g}), ratio {sm['front_ratio']:.2f}, "
        f"battery {sm['battery_kwh']:.2f} kWh ({cs['battery_kwh']:.2f})"
    )
    return ours, bool(larger and smaller_battery)


#: Where docs/paper-reproduction.md explains a claim that does not hold here.
WHY = {
    "table6": "docs/paper-reproduction.md section 9",
    "table7": "docs/paper-reproduction.md section 10",
    "fronts": "docs/paper-reproduction.md section 11",
}

WHY_BY_ID = {"sm_sa_smallest_machine": "docs/paper-reproduction.md section 4.9"}


class Claim(NamedTuple):
    """One of the paper's conclusions and how we check it."""

    section: str  # where the paper makes it
    claim: str  # what the paper says
    quantity: str  # what we compute
    check: Check  # -> our values as text, whether it holds
    note: str  # how "best", "about", "slightly" etc. are read


#: The paper's conclusions by id.
CLAIMS: dict[str, Claim] = {
    "sm_sa_smallest_machine": Claim(
        "SM-SA",
        "The smallest SM-SA machine that completes the CADC is 60 kW: poor acceleration, least "
        "energy",
        "SM-SA front design with the smallest machine, unladen",
        _sm_sa_smallest_machine,
        f"about 60 kW = within {ABOUT_SHARE:.0%}; and that design is the SM-SA front's leanest "
        "and slowest",
    ),
    "sm_sa_cheapest_for_efficiency_but_slowest": Claim(
        "Multi-objective optimisation",
        "SM-SA is the cheapest for a given efficiency, but the worst performing",
        "least cost for a given CADC energy; quickest 0-100 km/h per topology, unladen",
        _sm_sa_cheap_but_slow,
        "cheapest = least mean cost for a given energy (as sm_sa_best_energy_vs_cost); worst "
        "performing = the slowest quickest design",
    ),
    "dm_da_dear_for_energy": Claim(
        "DM-DA",
        "DM-DA is relatively expensive for any given energy consumption",
        "least cost for a given CADC energy, unladen",
        _dm_da_dear_for_energy,
        "relatively expensive = dearer than both SM-SA and IWM-SA (as sm_sa_best_energy_vs_cost)",
    ),
    "table7_sm_sa_slightly_larger_motor": Claim(
        "Multi-objective optimisation (Table 7)",
        "The cheapest SM-SA at 16.45 kWh/100 km has a slightly larger motor (84 kW) and a "
        "slightly smaller battery than the case study",
        "SM-SA Table 7 optimum against the case study",
        _table7_sm_sa_like_case_study,
        f"slightly larger = 0 to {SLIGHTLY:.0%} above 80 kW; smaller battery = less nominal kWh",
    ),
    "accel_benchmark_reachable": Claim(
        "Multi-objective optimisation (Fig. 13)",
        "For each topology it is possible to match or improve the 9.9 s 0-100 km/h benchmark",
        "least 0-100 km/h time on each unladen front (s)",
        _reach_benchmark,
        "holds if all four topologies' fronts reach <= 9.9 s",
    ),
    "power_at_benchmark": Claim(
        "Multi-objective optimisation (Table 6)",
        "At 9.9 s every topology's Pareto-optimal design needs a motor of at least 80 kW",
        "total machine power of each Table 6 optimum (kW)",
        _power_at_benchmark,
        "total = per-machine kW x machines; compared after rounding to whole kW (the paper's "
        "precision)",
    ),
    "iwm_da_best_energy_at_benchmark": Claim(
        "Multi-objective optimisation (Table 6)",
        "IWM-DA gives the best energy efficiency at the benchmark acceleration",
        "energy of each Table 6 optimum (kWh/100 km)",
        _iwm_da_best_energy,
        "best = least CADC energy among the unladen Table 6 optima",
    ),
    "iwm_da_3pct_better": Claim(
        "Multi-objective optimisation (Table 6)",
        "IWM-DA improves energy by more than 3 % over the case study",
        "IWM-DA Table 6 energy relative to the case study (%)",
        _iwm_da_vs_case_study,
        "case study = 80 kW SM-SA, ratio 7.94, 96s2p, evaluated by our model; paper -3.3 %",
    ),
    "sm_sa_is_optimised_case_study": Claim(
        "Multi-objective optimisation (Table 6)",
        "The optimised SM-SA keeps the 80 kW motor with a slightly larger gear ratio and a "
        "smaller battery than the case study",
        "SM-SA Table 6 optimum against the case study",
        _sm_sa_like_case_study,
        f"~80 kW = within 5 %; slightly larger ratio = larger by at most {SLIGHTLY:.0%}; "
        "smaller battery = less nominal kWh",
    ),
    "in_wheel_best_energy_vs_accel": Claim(
        "Multi-objective optimisation (Fig. 13)",
        "For maximum efficiency at a given acceleration an in-wheel topology is the best choice",
        "energy-vs-0-100 2-D hypervolume per topology, unladen",
        _in_wheel_best,
        "best = largest 2-D hypervolume (guidelines.csv, energy+accel)",
    ),
    "iwm_da_best_energy_vs_accel": Claim(
        "Multi-objective optimisation; Conclusions",
        "The best energy/acceleration trade-off is obtained with IWM-DA",
        "energy-vs-0-100 2-D hypervolume per topology, unladen",
        _best_is("energy+accel", "IWM-DA"),
        "best = largest 2-D hypervolume (guidelines.csv, energy+accel)",
    ),
    "sm_sa_best_energy_vs_cost": Claim(
        "Multi-objective optimisation (Fig. 14); Conclusions",
        "SM-SA gives the best energy/cost trade-off curve, IWM-SA the second best",
        "least cost for a given CADC energy along each unladen front (Fig. 14)",
        _sm_sa_best_at_equal_energy,
        "best = least mean of the least cost of designs using at most each of 20 energy levels "
        "over the range every front covers; runner-up must be IWM-SA. Not the 2-D hypervolume: "
        "within a topology energy and cost do not conflict in our model (its leanest design is "
        "also its cheapest), so its 2-D front is one design and the hypervolume compares "
        "corner points",
    ),
    "sm_sa_cheapest_at_energy_benchmark": Claim(
        "Multi-objective optimisation (Table 7)",
        "At 16.45 kWh/100 km SM-SA is the cheapest powertrain",
        "cost of each Table 7 optimum (US$)",
        _table7_cheapest,
        "cheapest = least cost among the unladen Table 7 optima",
    ),
    "sm_sa_cost_vs_case_study": Claim(
        "Multi-objective optimisation (Table 7)",
        "The cheapest SM-SA is about 2.4 % cheaper than the case study (text: 2.3 %)",
        "SM-SA Table 7 cost relative to the case study (%)",
        _table7_vs_case_study("SM-SA", -2.4),
        f"about = within {ABOUT_PP:g} percentage points or {ABOUT_SHARE:.0%} of the paper's "
        "value, whichever is larger",
    ),
    "iwm_sa_cost_vs_case_study": Claim(
        "Multi-objective optimisation (Table 7)",
        "IWM-SA is about 1 % more expensive than the case study (table: +0.9 %)",
        "IWM-SA Table 7 cost relative to the case study (%)",
        _table7_vs_case_study("IWM-SA", 0.9),
        f"about = within {ABOUT_PP:g} percentage points of +0.9 %",
    ),
    "iwm_da_cost_vs_case_study": Claim(
        "Multi-objective optimisation (Table 7)",
        "IWM-DA is about 26 % more expensive than the case study, the most expensive",
        "IWM-DA Table 7 cost relative to the case study (%); the dearest Table 7 optimum",
        _table7_vs_case_study("IWM-DA", 26.0, most_expensive=True),
        f"about = within {ABOUT_SHARE:.0%} of +26 % (6.5 points); and the dearest in Table 7",
    ),
    "iwm_da_most_expensive_at_accel_benchmark": Claim(
        "Multi-objective optimisation (Table 6); IWM-DA",
        "IWM-DA, best for energy at 9.9 s, is also the most expensive powertrain",
        "cost of each Table 6 optimum (US$)",
        _iwm_da_most_expensive_at_benchmark,
        "most expensive = highest cost among the unladen Table 6 optima",
    ),
    "dm_da_improves_on_sm_sa": Claim(
        "DM-DA",
        "DM-DA improves energy and acceleration over the baseline and SM-SA",
        "DM-DA Table 6 energy vs the case study; Table 7 0-100 km/h vs SM-SA",
        _dm_da_vs_sm_sa,
        "at 9.9 s less energy than the case study, and at 16.45 kWh/100 km faster than SM-SA",
    ),
    "dm_da_cheaper_than_iwm_da_for_accel": Claim(
        "DM-DA",
        "DM-DA is much cheaper than IWM-DA for a given acceleration",
        "least cost reaching each 0-100 km/h level, DM-DA vs IWM-DA fronts (unladen)",
        _dm_da_cheaper_than_iwm_da,
        "levels spaced evenly over the 0-100 range both fronts cover; holds if DM-DA's least "
        "cost is below IWM-DA's at every level",
    ),
    "iwm_sa_vs_sm_sa": Claim(
        "IWM-SA",
        "IWM-SA is slightly more expensive than SM-SA, with better energy and acceleration",
        "IWM-SA vs SM-SA: Table 7 cost and 0-100 km/h, Table 6 energy",
        _iwm_sa_vs_sm_sa,
        f"slightly = 0 to {SLIGHTLY:.0%} dearer at 16.45 kWh/100 km (Table 7), faster there, "
        "and less energy at 9.9 s (Table 6)",
    ),
    "guide_pure_energy": Claim(
        "Conclusions (Fig. 15)",
        "For pure energy efficiency IWM-DA is the best",
        "least CADC energy on each unladen front (kWh/100 km)",
        _best_is("energy", "IWM-DA"),
        "best = least value over the front (guidelines.csv, energy)",
    ),
    "guide_pure_performance": Claim(
        "Conclusions (Fig. 15)",
        "For pure driving performance DM-DA is the best",
        "least 0-100 km/h time on each unladen front (s)",
        _best_is("accel", "DM-DA"),
        "best = least value over the front (guidelines.csv, accel)",
    ),
    "guide_cheap": Claim(
        "Conclusions (Fig. 15)",
        "For a cheap vehicle SM-SA is the best",
        "least powertrain cost on each unladen front (US$)",
        _best_is("cost", "SM-SA"),
        "best = least value over the front (guidelines.csv, cost)",
    ),
    "guide_cheap_performance": Claim(
        "Conclusions (Fig. 15)",
        "For a cheap vehicle with good performance IWM-SA is the best",
        "cost-vs-0-100 2-D hypervolume per topology, unladen",
        _best_is("accel+cost", "IWM-SA"),
        "best = largest 2-D hypervolume (guidelines.csv, accel+cost)",
    ),
    "guide_all_round": Claim(
        "IWM-DA (Fig. 15)",
        "For a general all-round vehicle IWM-SA and SM-SA are likely the best",
        "3-D hypervolume per topology (energy, 0-100, cost), unladen",
        _all_round,
        "holds if IWM-SA and SM-SA have the two largest 3-D hypervolumes (guidelines.csv, "
        "energy+accel+cost)",
    ),
    "payload_changes_results": Claim(
        "Robustness of solutions; Conclusions",
        "With the full payload the results change significantly",
        "best topology per objective set, unladen vs full payload",
        _payload_changes,
        "holds if the best topology of at least one objective set differs (guidelines.csv)",
    ),
    "payload_iwm_sa_best_energy_vs_accel": Claim(
        "Robustness of solutions (Fig. 16)",
        "With full payload IWM-SA is best for efficiency vs driveability, IWM-DA second",
        "energy-vs-0-100 2-D hypervolume per topology, full payload",
        _best_is("energy+accel", "IWM-SA", FULL_PAYLOAD_CASE, runner_up="IWM-DA"),
        "best = largest 2-D hypervolume (guidelines.csv, full_payload energy+accel)",
    ),
    "payload_sm_sa_still_energy_vs_cost": Claim(
        "Robustness of solutions (Fig. 17)",
        "With full payload SM-SA is still significant for efficiency vs cost",
        "least cost for a given CADC energy along each full-payload front (Fig. 17)",
        _still_significant,
        f"significant = SM-SA's mean least cost within {SIGNIFICANT_PCT:g} % of the cheapest "
        "topology's (or the cheapest); levels as for sm_sa_best_energy_vs_cost",
    ),
    "payload_iwm_sa_like_sm_sa_accel_vs_cost": Claim(
        "Robustness of solutions",
        "With full payload IWM-SA is still good for driveability vs cost but not significantly "
        "different from SM-SA",
        "cost-vs-0-100 2-D hypervolume per topology, full payload",
        _not_significantly_different,
        f"good = IWM-SA in the top two; not significantly different = hypervolumes within "
        f"{SIGNIFICANT_PCT:g} % of the larger",
    ),
}


def conclusions(
    fronts: pd.DataFrame,
    tables: Mapping[str, pd.DataFrame],
    guidelines: pd.DataFrame,
    claims: Mapping[str, Claim] = CLAIMS,
) -> pd.DataFrame:
    """Each of `claims` checked on our numbers, one row each: id, section, claim, quantity, ours
    (our values), holds, a note defining the test and why_not (where the docs explain a claim
    that does not hold). `tables` are the report's optimum tables by name (table6, table7, with
    the case-study rows), `guidelines` its guideline table of every case. A claim whose inputs
    are missing (`CannotCheck`) does not hold."""
    data = _Data(fronts, tables, guidelines)
    rows = []
    for key, (section, claim, quantity, check, note) in claims.items():
        try:
            ours, holds = check(data)
        except CannotCheck as exc:
            ours, holds, note = "-", False, f"cannot be checked: {exc}; {note}"
        source = (
            "table7"
            if "table7" in key or "Table 7" in section
            else "table6"
            if "Table 6" in section or key.startswith(("power_at", "iwm_da_best_energy_at"))
            else "fronts"
        )
        rows.append(
            {
                "id": key,
                "section": section,
                "claim": claim,
                "quantity": quantity,
                "ours": ours,
                "holds": bool(holds),
                "note": note,
                "why_not": "" if holds else WHY_BY_ID.get(key, WHY[source]),
            }
        )
    return pd.DataFrame(rows)
