"""A study's reference values plug into its report through `ReportExtension`: every entry of
the registry fits its packaged study, a study of one's own gets none, and an extension that is
not the paper's puts its values, numbers and claims where the report promises."""

from itertools import chain, combinations

import pandas as pd
import pytest
from test_report import synthetic_run

from evpowertrain.optimisation.study import PACKAGED_STUDIES, load_study
from evpowertrain.reporting.extension import ReportExtension
from evpowertrain.reporting.front_figures import figure_stem, pairs
from evpowertrain.reporting.optima import case_study_table
from evpowertrain.reporting.report import study_tables, write_report
from evpowertrain.studies import REPORT_EXTENSIONS, paper, report_extension


@pytest.mark.parametrize("name", list(REPORT_EXTENSIONS))
def test_every_registered_extension_fits_its_packaged_study(name):
    assert name in PACKAGED_STUDIES
    study = load_study(name)
    ext = report_extension(study)
    assert ext is REPORT_EXTENSIONS[name]
    cases = [c.name for c in study.cases]
    stems = {figure_stem(x, y, c) for c in cases for x, y in pairs(study.objectives)}
    assert set(ext.figures) <= stems | {"guidelines"}
    assert set(ext.tables) <= {o.name for o in study.optima}
    sets = [combinations(study.objectives, n) for n in range(1, len(study.objectives) + 1)]
    objective_sets = {"+".join(s) for s in chain(*sets)}
    for case, best in ext.best_topologies.items():
        assert case in cases
        assert set(best) <= objective_sets and set(best.values()) <= set(study.topologies)
    # every value the report shows in brackets is a column of the tables the study has
    fronts, _ = synthetic_run()
    tables, _ = study_tables(study, fronts, case_study_table(study), ext)
    for optimum in ext.tables:
        assert set(ext.shown) | set(ext.shown.values()) <= set(tables[optimum].columns)


def test_the_paper_extension_is_the_papers():
    assert REPORT_EXTENSIONS == {"paper": paper.REPORT}
    assert paper.REPORT.source == "paper" and paper.REPORT.checks is not None
    assert paper.REPORT.figure_file("energy_vs_accel_unladen") == "fig13_energy_vs_accel_unladen"
    assert paper.REPORT.cite(paper.REPORT.tables["table6"]) == " (paper Table 6)"


def test_a_study_of_ones_own_has_no_extension():
    assert report_extension(load_study("paper").with_changes(name="mine")) is None


def _vendor_values(table: pd.DataFrame, optimum: str) -> pd.DataFrame:
    out = table.drop(columns="on_bound")
    out["vendor_cost_usd"] = 9999.0 if optimum == "table6" else float("nan")
    return out.assign(on_bound=table["on_bound"])


def _vendor_checks(fronts, tables, guidelines) -> pd.DataFrame:
    cheapest = tables["table6"].query("design == 'optimum'")["cost_usd"].min()
    return pd.DataFrame(
        [{"id": "cheap", "claim": "an optimum under 9000 US$", "holds": bool(cheapest < 9000)}]
    )


def test_any_study_can_bring_its_own_reference(tmp_path):
    study = load_study("paper").with_changes(name="mine", description="")
    vendor = ReportExtension(
        source="vendor",
        with_reference=_vendor_values,
        shown={"cost_usd": "vendor_cost_usd"},
        table_note="Ours with the vendor's cost in brackets.",
        best_topologies={"unladen": {"energy": "SM-SA"}},
        tables={"table6": "Sheet 2"},
        figures={"energy_vs_accel_unladen": 3, "guidelines": 4},
        checks=_vendor_checks,
        checks_title="The vendor's claims",
    )
    fronts, history = synthetic_run()
    names = {f.name for f in write_report(tmp_path, study, fronts, history, extension=vendor)}
    assert {"fig3_energy_vs_accel_unladen.png", "cost_vs_energy_unladen.png"} <= names
    text = (tmp_path / "report.md").read_text()
    assert "paper" not in text.lower()
    assert "(vendor Sheet 2)\n\nOurs with the vendor's cost in brackets.\n" in text
    assert " (9999) |" in text and "(vendor Figure 3)" in text
    assert "## Topology guidelines (vendor Figure 4)" in text and "| vendor's best |" in text
    assert "## The vendor's claims\n\n1 of 1 claims hold (`conclusions.csv`)." in text
    table7 = pd.read_csv(tmp_path / "table7.csv")
    assert table7["vendor_cost_usd"].isna().all() and table7.columns[-1] == "on_bound"
    guidelines = pd.read_csv(tmp_path / "guidelines.csv", keep_default_na=False)
    guidelines = guidelines.set_index(["case", "objectives"])
    energy = guidelines.loc[("unladen", "energy")]
    assert energy["vendor_best"] == "SM-SA" and energy["best"] == "IWM-DA"
    assert not energy["agrees"]
    others = guidelines.drop(index=[("unladen", "energy")])
    assert (others["vendor_best"] == "").all() and not others["agrees"].any()
    assert pd.read_csv(tmp_path / "conclusions.csv")["holds"].tolist() == [True]
