"""The validation study's explorer page: written by `evpt study validation` (a few cars, fixed
parameters, one car no vehicle can be built from, one the reader excludes), its data checked
against results.csv, the one-line errors of half-written folders, and the page in headless
Chromium: every point drawn, a clicked point's rows shown. A screenshot is written
($EVPT_SCREENSHOT_DIR to keep it)."""

import json
import re

import pandas as pd
import pytest
from browser import (
    browser_fixture,  # noqa: F401 (the fixture `browser`)
    open_file,
    page_fixture,  # noqa: F401 (the fixture `page`)
    screenshot,
)
from epa_rows import packaged_rows, rows
from explorer_pages import assert_self_contained, copy_results, page_data

from evpowertrain.cli import run
from evpowertrain.explorer import EXPLORER_FILE, write_explorer
from evpowertrain.explorer.validation import is_validation_folder

BMW_I4 = "bmw-i4-edrive-40-gran-coupe-18-wheels-fk96502-0"
KONA = "hyundai-kona-electric-os9f6eu03ac-0"
PARAMETERS = {"charger_efficiency": 0.9, "auxiliary_power_w": 450.0, "loss_size_exponent": 0.6}


@pytest.fixture(scope="module")
def validation_run(tmp_path_factory):
    """`evpt study validation` on five cars of four makes (the BMW given 200,000 hp, past any
    machine, so that no vehicle can be built from it) and the Kona, which the reader
    excludes; fixed parameters, no fit. Its output folder and printed output."""
    from typer.testing import CliRunner

    from evpowertrain.cli import app

    folder = tmp_path_factory.mktemp("validation-explorer")
    epa = packaged_rows()
    bmw = rows(epa, 'i4 eDrive 40 Gran Coupe (18" Wheels)')
    bmw["Rated Horsepower"] = "200000"
    cars = pd.concat(
        [
            rows(epa, "LEAF", "KWB115", 0),
            rows(epa, "Model 3 RWD"),
            rows(epa, "Model Y AWD"),
            rows(epa, "R1T", "Cinnamon", 3),
            bmw,
            rows(epa, "Kona Electric"),
        ]
    )
    cars.to_csv(folder / "cars.csv", index=False)
    (folder / "p.json").write_text(json.dumps({"parameters": PARAMETERS}))
    out = folder / "out"
    args = ["study", "validation", "--out", str(out), "--vehicles", str(folder / "cars.csv")]
    done = CliRunner().invoke(app, [*args, "--parameters", str(folder / "p.json")])
    assert done.exit_code == 0, done.output
    return out, done.output


@pytest.fixture(scope="module")
def results(validation_run):
    return pd.read_csv(
        validation_run[0] / "results.csv", keep_default_na=False, dtype={"feasible": str}
    )


def test_the_study_writes_a_self_contained_page(validation_run):
    out, printed = validation_run
    page = (out / EXPLORER_FILE).read_text(encoding="utf-8")
    assert str(out / EXPLORER_FILE) in printed.replace("\n", "")  # listed with the files
    assert_self_contained(page)
    assert str(out) not in page  # the same results give the same page wherever they lie
    assert page_data(out / EXPLORER_FILE)["kind"] == "validation"


def test_the_page_has_one_point_per_row_and_test(validation_run, results):
    data = page_data(validation_run[0] / EXPLORER_FILE)
    assert len(data["rows"]) == len(results)
    assert [c["column"] for c in data["columns"]] == list(results.columns)
    traces = [t for t in data["figures"]["simulated"]["data"] if t["meta"]["role"] == "points"]
    for test, part in results.groupby("test"):
        feasible = part[part["feasible"] == "True"]
        mine = [t for t in traces if t["meta"]["test"] == test]
        rows_drawn = [c[0] for t in mine for c in t["customdata"]]
        assert sorted(rows_drawn) == sorted(feasible.index.tolist()), test
        for t in mine:
            for x, y, c in zip(t["x"], t["y"], t["customdata"], strict=True):
                row = results.loc[c[0]]
                assert (c[1], row["make"]) == (row["config_id"], t["meta"]["make"])
                assert x == pytest.approx(float(row["measured_wall_kwh_per_100km"]))
                assert y == pytest.approx(float(row["simulated_wall_kwh_per_100km"]))
    assert {t["meta"]["make"] for t in traces} == {"Nissan", "Tesla", "Rivian"}


def test_the_infeasible_and_excluded_cars_are_listed_with_their_reasons(validation_run):
    data = page_data(validation_run[0] / EXPLORER_FILE)
    assert {r["config_id"] for r in data["infeasible"]} == {BMW_I4}
    assert all(r["infeasible_reason"].startswith("no vehicle: ") for r in data["infeasible"])
    assert [r["config_id"] for r in data["excluded"]] == [KONA]
    assert "0.02 hp/lb" in data["excluded"][0]["reason"]
    values = {v["name"]: v["value"] for v in data["parameters"]["values"]}
    assert values == PARAMETERS
    by_make = pd.read_csv(validation_run[0] / "by_make.csv")
    bars = data["figures"]["by_make"]["data"]
    assert sum(len(b["x"]) for b in bars) == len(by_make)


def _copy(validation_run, tmp_path):
    return copy_results(validation_run[0], tmp_path / "copy")


def test_evpt_explore_writes_the_page_again(validation_run, tmp_path, capsys):
    copy = _copy(validation_run, tmp_path)
    assert run(["explore", str(copy)]) == 0
    assert "explorer written" in capsys.readouterr().out
    assert page_data(copy / EXPLORER_FILE)["kind"] == "validation"


@pytest.mark.parametrize(
    ("damage", "needle"),
    [
        ("no summary", "summary.csv missing"),
        ("no results", "results.csv missing"),
        ("results header only", "results.csv (it has no rows"),
        ("results garbage", "cannot read results.csv"),
        ("results word for a number", "not a number"),
        ("bad feasible", "not True or False"),
        ("bad parameters", "cannot read parameters.json"),
        ("summary cut off", "summary.csv (it is cut off"),
    ],
)
def test_half_written_results_are_one_line_exit_2(validation_run, tmp_path, capsys, damage, needle):
    broken = _copy(validation_run, tmp_path)
    results = broken / "results.csv"
    text = results.read_text()
    if damage == "no summary":
        (broken / "summary.csv").unlink()
    elif damage == "no results":
        results.unlink()
    elif damage == "results header only":
        results.write_text(text.splitlines()[0] + "\n")
    elif damage == "results garbage":
        results.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff garbage, not a table")
    elif damage == "results word for a number":
        results.write_text(re.sub(r",udds,[0-9.]+,", ",udds,lots,", text, count=1))
    elif damage == "bad feasible":
        results.write_text(text.replace(",True,", ",maybe,", 1))
    elif damage == "summary cut off":
        summary = broken / "summary.csv"
        summary.write_bytes(summary.read_bytes()[:-5])
    else:
        (broken / "parameters.json").write_text('{"parameters": {"charger_efficiency": 2}}')
    assert run(["explore", str(broken)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert needle in err, err
    assert not (broken / EXPLORER_FILE).exists()


def test_a_folder_with_neither_file_is_not_a_validation_folder(tmp_path):
    assert not is_validation_folder(tmp_path)
    (tmp_path / "notes.txt").write_text("nothing")
    with pytest.raises(Exception, match="holds no results to explore.*study validation"):
        write_explorer(tmp_path)


# In headless Chromium.

#: The city point farthest (in pixels) from every other city point, and its position in the
#: viewport: a click there is on it.
LONE_POINT = """() => {
  const gd = document.getElementById("simulated");
  const xa = gd._fullLayout.xaxis, ya = gd._fullLayout.yaxis;
  const r = gd.getBoundingClientRect();
  const pts = [];
  gd.data.forEach((t) => {
    if (!t.meta || t.meta.role !== "points" || t.meta.test !== "city") return;
    t.x.forEach((x, k) => pts.push([t.customdata[k][1], xa.l2p(x), ya.l2p(t.y[k])]));
  });
  let best = null, far = -1;
  for (const [id, x, y] of pts) {
    let near = Infinity;
    for (const [o, ox, oy] of pts) if (o !== id) near = Math.min(near, Math.hypot(ox - x, oy - y));
    if (near > far) { far = near; best = [id, r.left + xa._offset + x, r.top + ya._offset + y]; }
  }
  return best;
}"""


@pytest.fixture
def explorer(page, validation_run):
    open_file(page, validation_run[0] / EXPLORER_FILE)
    return page


def test_the_page_draws_every_point_without_errors(explorer, results, tmp_path):
    counts = explorer.evaluate("window.evpt.pointCounts()")
    feasible = results[results["feasible"] == "True"]
    assert counts == feasible.groupby("test").size().to_dict()
    # the full data of the traces, as plotly drew them
    drawn = explorer.evaluate(
        """() => { const gd = document.getElementById('simulated'); const out = {};
        gd._fullData.forEach((t) => { if (t.meta && t.meta.role === 'points')
          out[t.meta.test] = (out[t.meta.test] || 0) + t._length; }); return out; }"""
    )
    assert drawn == counts
    assert explorer.locator("#summary-table tbody tr").count() == 3
    assert BMW_I4 in explorer.text_content("#infeasible-table")
    assert KONA in explorer.text_content("#excluded-table")
    assert "auxiliary power (W)" in explorer.text_content("#parameters-table")
    assert explorer.console_errors == []
    assert screenshot(explorer, "explorer-validation", tmp_path).stat().st_size > 10_000


def test_clicking_a_point_shows_its_rows(explorer, results):
    ident, x, y = explorer.evaluate(LONE_POINT)
    explorer.mouse.move(x, y)
    explorer.mouse.click(x, y)
    explorer.wait_for_function(
        "(id) => document.getElementById('detail-id').textContent === id", arg=ident
    )
    assert explorer.text_content("#detail-id") == ident
    mine = results[results["config_id"] == ident]
    header = explorer.locator("#detail-table thead th").all_text_contents()
    assert header == ["column", *mine["test"]]
    body = explorer.locator("#detail-table tbody tr")
    assert body.count() == len(results.columns)
    table = explorer.text_content("#detail-table")
    assert "measured wall energy (kWh/100 km)" in table
    for value in mine["measured_wall_kwh_per_100km"]:
        assert str(value) in table
    ringed = explorer.evaluate(
        """() => document.getElementById('simulated').data
          .filter(t => t.meta && t.meta.role === 'selected').map(t => t.x.length)"""
    )
    assert ringed == [1, 1]
    assert explorer.console_errors == []
