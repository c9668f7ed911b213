"""The fixed-power study's explorer page: written by `evpt study fixed-power` (run once, some
80 s), its data checked against table5.csv and operating_points.csv, the one-line errors of
half-written folders, and the page in headless Chromium: the tables, every operating point
drawn, the topology and colour controls. A screenshot is written ($EVPT_SCREENSHOT_DIR to
keep it)."""

import pandas as pd
import pytest
from browser import (
    browser_fixture,  # noqa: F401 (the fixture `browser`)
    open_file,
    page_fixture,  # noqa: F401 (the fixture `page`)
    screenshot,
)
from explorer_pages import assert_self_contained, copy_results, page_data

from evpowertrain.cli import run
from evpowertrain.explorer import EXPLORER_FILE
from evpowertrain.explorer.fixed_power import METRICS
from evpowertrain.studies.fixed_power import PAPER_TABLE5


@pytest.fixture(scope="module")
def fixed_power_run(tmp_path_factory):
    """`evpt study fixed-power` on the packaged LEAF: its output folder and printed output."""
    from typer.testing import CliRunner

    from evpowertrain.cli import app

    out = tmp_path_factory.mktemp("fixed-power-explorer") / "out"
    done = CliRunner().invoke(app, ["study", "fixed-power", "--out", str(out)])
    assert done.exit_code == 0, done.output
    return out, done.output


@pytest.fixture(scope="module")
def points(fixed_power_run):
    return pd.read_csv(fixed_power_run[0] / "operating_points.csv")


def test_the_study_writes_a_self_contained_page(fixed_power_run):
    out, printed = fixed_power_run
    page = (out / EXPLORER_FILE).read_text(encoding="utf-8")
    assert str(out / EXPLORER_FILE) in printed.replace("\n", "")  # listed with the files
    assert_self_contained(page)
    assert str(out) not in page  # the same results give the same page wherever they lie
    assert page_data(out / EXPLORER_FILE)["kind"] == "fixed-power"


def test_the_page_holds_table5_and_every_operating_point(fixed_power_run, points):
    data = page_data(fixed_power_run[0] / EXPLORER_FILE)
    t5 = pd.read_csv(fixed_power_run[0] / "table5.csv")
    assert [r["topology"] for r in data["table5"]] == t5["topology"].tolist() == list(PAPER_TABLE5)
    for row, (_, expected) in zip(data["table5"], t5.iterrows(), strict=True):
        for _, _, _, ours, paper, diff, _ in METRICS:
            for column in (ours, paper, diff):
                assert row[column] == pytest.approx(expected[column]), (row["topology"], column)
    rows = points.groupby("topology").size().to_dict()
    assert data["point_counts"] == rows
    traces = [t for t in data["figures"]["points"]["data"] if t["meta"]["role"] == "points"]
    drawn: dict[str, int] = {}
    for t in traces:
        drawn[t["meta"]["topology"]] = drawn.get(t["meta"]["topology"], 0) + len(t["x"])
        assert len(t["x"]) == len(t["y"]) == len(t["customdata"])
    assert drawn == rows
    bars = [t for t in data["figures"]["table5"]["data"] if t["meta"]["role"] == "table5"]
    assert len(bars) == len(METRICS) * len(t5)
    colours = {t["meta"]["topology"]: t["marker"]["color"] for t in bars}
    assert colours == {t: s["colour"] for t, s in data["topologies"].items()}
    assert len(set(colours.values())) == len(colours)


def _copy(fixed_power_run, tmp_path):
    return copy_results(fixed_power_run[0], tmp_path / "copy")


def test_evpt_explore_writes_the_page_again(fixed_power_run, tmp_path, capsys):
    copy = _copy(fixed_power_run, tmp_path)
    assert run(["explore", str(copy)]) == 0
    assert "explorer written" in capsys.readouterr().out
    assert page_data(copy / EXPLORER_FILE)["kind"] == "fixed-power"


@pytest.mark.parametrize(
    ("damage", "needle"),
    [
        ("no operating points", "operating_points.csv missing"),
        ("table5 header only", "table5.csv (it has no rows"),
        ("table5 garbage", "cannot read table5.csv"),
        ("envelopes bad flag", "follows_cadc at line 2"),
        ("operating points cut off", "operating_points.csv (it is cut off"),
    ],
)
def test_half_written_results_are_one_line_exit_2(
    fixed_power_run, tmp_path, capsys, damage, needle
):
    broken = _copy(fixed_power_run, tmp_path)
    t5 = broken / "table5.csv"
    if damage == "no operating points":
        (broken / "operating_points.csv").unlink()
    elif damage == "table5 header only":
        t5.write_text(t5.read_text().splitlines()[0] + "\n")
    elif damage == "table5 garbage":
        t5.write_text("garbage")
    elif damage == "operating points cut off":
        points = broken / "operating_points.csv"
        points.write_bytes(points.read_bytes()[:400].rstrip(b"\n"))
    else:
        envelopes = broken / "envelopes.csv"
        envelopes.write_text(envelopes.read_text().replace(",True,", ",sometimes,", 1))
    assert run(["explore", str(broken)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert needle in err, err
    assert not (broken / EXPLORER_FILE).exists()


# In headless Chromium.


@pytest.fixture
def explorer(page, fixed_power_run):
    open_file(page, fixed_power_run[0] / EXPLORER_FILE)
    return page


def test_the_page_draws_the_tables_and_every_point_without_errors(
    explorer, fixed_power_run, points, tmp_path
):
    rows = points.groupby("topology").size().to_dict()
    assert explorer.evaluate("window.evpt.pointCounts()") == rows
    shown = explorer.locator("#table5 tbody tr")
    assert [shown.nth(k).get_attribute("data-topology") for k in range(shown.count())] == list(
        PAPER_TABLE5
    )
    assert "CADC energy (kWh/100 km)" in explorer.text_content("#table5 thead")
    envelopes = pd.read_csv(fixed_power_run[0] / "envelopes.csv")
    assert explorer.locator("#envelopes tbody tr").count() == len(envelopes)
    bars = explorer.evaluate(
        """() => document.getElementById('table5-bars')._fullData
          .filter(t => t.meta && t.meta.role === 'table5').length"""
    )
    assert bars == len(METRICS) * len(PAPER_TABLE5)
    assert explorer.console_errors == []
    assert screenshot(explorer, "explorer-fixed-power", tmp_path).stat().st_size > 10_000


def test_picking_a_topology_and_colouring_by_efficiency(explorer, points, tmp_path):
    rows = points.groupby("topology").size().to_dict()
    explorer.select_option("#points-topology", "DM-DA")
    explorer.wait_for_function("window.evpt.state.topology === 'DM-DA'")
    explorer.wait_for_function("Object.keys(window.evpt.pointCounts()).length === 1")
    assert explorer.evaluate("window.evpt.pointCounts()") == {"DM-DA": rows["DM-DA"]}
    explorer.select_option("#points-colour", "efficiency")
    explorer.wait_for_function("window.evpt.state.colour === 'efficiency'")
    scales = explorer.evaluate(
        """() => document.getElementById('points')._fullData
          .filter(t => t.visible === true).map(t => [t.marker.showscale, t.marker.color.length])"""
    )
    assert scales == [[True, rows["DM-DA"] // 2], [False, rows["DM-DA"] // 2]]  # front, rear
    assert explorer.locator("#points .colorbar").count() == 1
    explorer.select_option("#points-topology", "")
    explorer.wait_for_function("Object.keys(window.evpt.pointCounts()).length === 4")
    assert explorer.console_errors == []
    screenshot(explorer, "explorer-fixed-power-efficiency", tmp_path)
