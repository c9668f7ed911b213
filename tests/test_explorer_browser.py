"""The explorer page in headless Chromium, written from the small study of `explorer_run`: it
draws with no console error, shows every front design, moves the constrained optimum with the
0-100 km/h control to the row of table6.csv, and shows a clicked design's id and trace. A
screenshot is written ($EVPT_SCREENSHOT_DIR to keep it)."""

import pandas as pd
import pytest
from browser import (
    browser_fixture,  # noqa: F401 (the fixture `browser`)
    new_page,
    open_file,
    screenshot,
)

from evpowertrain.explorer import EXPLORER_FILE

VIEWS = ("view-energy-accel", "view-cost-energy", "view-cost-accel", "view-3d")

#: The design with a stored trace that stands farthest (in pixels) from every other point of
#: the energy-against-0-100 view, and its position in the viewport: a click there is on it.
LONE_POINT = """() => {
  const gd = document.getElementById("view-energy-accel");
  const xa = gd._fullLayout.xaxis, ya = gd._fullLayout.yaxis;
  const r = gd.getBoundingClientRect();
  const c = window.evpt.state.case, fronts = window.evpt.data.fronts[c];
  const pts = [];
  for (const [t, f] of Object.entries(fronts)) {
    f.ids.forEach((id, k) =>
      pts.push([id, xa.l2p(f.metrics.accel[k]), ya.l2p(f.metrics.energy[k])]));
  }
  let best = null, far = -1;
  for (const [id, x, y] of pts) {
    if (!window.evpt.data.details[id]) continue;
    let near = Infinity;
    for (const [o, ox, oy] of pts) if (o !== id) near = Math.min(near, Math.hypot(ox - x, oy - y));
    if (near > far) { far = near; best = [id, r.left + xa._offset + x, r.top + ya._offset + y]; }
  }
  return best;
}"""


@pytest.fixture(scope="module")
def loaded(browser, explorer_run):
    """The small study's page, loaded once for the module's tests."""
    page = new_page(browser)
    open_file(page, explorer_run / EXPLORER_FILE)
    yield page
    page.context.close()


@pytest.fixture
def explorer(loaded):
    """The loaded page as a user first sees it: the first case, no limits, no selection, and
    no console error so far."""
    loaded.console_errors.clear()
    loaded.click("#reset")
    loaded.click("#clear-selection")
    loaded.select_option("#case", "unladen")
    loaded.wait_for_function("window.evpt.state.case === 'unladen' && window.evpt.settled()")
    return loaded


def _set_limit(page, metric, value):
    """Type `value` into the limit control of `metric`, as a user would, and wait for the
    views to be redrawn."""
    page.fill(f"#limit-{metric}", "")
    page.type(f"#limit-{metric}", str(value))
    page.wait_for_function("window.evpt.settled()")


def _optimum_ids(page):
    rows = page.query_selector_all("#optima-table tbody tr[data-topology]")
    return {r.get_attribute("data-topology"): r.get_attribute("data-design-id") for r in rows}


def test_the_page_loads_nothing_from_outside(browser, explorer_run):
    page = new_page(browser)
    requests = []
    page.on("request", lambda r: requests.append(r.url))
    open_file(page, explorer_run / EXPLORER_FILE)
    page.context.close()
    assert requests and all(u.split(":")[0] in ("file", "data", "blob") for u in requests)


def test_the_page_draws_every_front_design_without_errors(explorer, explorer_run, tmp_path):
    fronts = pd.read_csv(explorer_run / "fronts.csv")
    for case in ("unladen", "full_payload"):
        explorer.select_option("#case", case)
        explorer.wait_for_function(f"window.evpt.state.case === '{case}' && window.evpt.settled()")
        counts = explorer.evaluate("window.evpt.pointCounts()")
        rows = fronts[fronts["case"] == case].groupby("topology").size().to_dict()
        assert set(counts) == set(VIEWS)
        for view in VIEWS:
            assert counts[view] == rows, (case, view)
    assert explorer.console_errors == []
    assert screenshot(explorer, "explorer-small", tmp_path).stat().st_size > 10_000


def test_the_accel_control_moves_the_optimum_to_table6(explorer, explorer_run):
    fronts = pd.read_csv(explorer_run / "fronts.csv")
    table6 = pd.read_csv(explorer_run / "table6.csv")
    _set_limit(explorer, "accel", 9.9)
    shown = _optimum_ids(explorer)
    expected = table6[(table6["case"] == "unladen") & (table6["design"] == "optimum")]
    assert set(shown) == set(expected["topology"])
    for _, row in expected.iterrows():
        ident = shown[row["topology"]]
        if not row["found"]:
            assert ident == "", row["topology"]
            continue
        case, topo, k = ident.split("/")
        design = fronts[(fronts["case"] == case) & (fronts["topology"] == topo)].iloc[int(k)]
        for column in ("energy_kwh_per_100km", "accel_0_100_s", "cost_usd", "battery_kwh"):
            assert design[column] == pytest.approx(row[column], rel=1e-5), (topo, column)
        assert design["accel_0_100_s"] <= 9.9
    # greyed: the designs slower than 9.9 s are drawn grey in every view
    grey = explorer.evaluate(
        """() => { const gd = document.getElementById('view-cost-accel');
        const i = gd.data.findIndex(d => d.meta && d.meta.role === 'front');
        const f = window.evpt.data.fronts.unladen[gd.data[i].meta.topology];
        return gd.data[i].marker.color.filter((c, k) => (c === window.evpt.data.figures.grey)
          !== (!f.feasible[k] || f.metrics.accel[k] > 9.9)).length; }"""
    )
    assert grey == 0
    assert explorer.console_errors == []


def test_clicking_a_point_shows_its_id_and_trace(explorer, explorer_run):
    ident, x, y = explorer.evaluate(LONE_POINT)
    explorer.mouse.move(x, y)
    explorer.mouse.click(x, y)
    explorer.wait_for_function(
        "(id) => document.getElementById('detail-trace').dataset.design === id", arg=ident
    )
    assert explorer.text_content("#detail-id") == ident
    steps = explorer.evaluate("window.evpt.data.cycle.steps")
    drawn = explorer.evaluate(
        "() => document.getElementById('detail-trace').data.map(d => d.y.length)"
    )
    assert drawn[0] == steps and drawn[1] == steps  # road speed, front machine torque
    table = explorer.text_content("#detail-table")
    assert "CADC energy" in table and "kWh/100 km" in table
    assert explorer.evaluate("document.getElementById('detail-map').data.length") >= 3
    assert explorer.evaluate("document.getElementById('detail-energy').data.length") == 2
    # the case study, from its row of the optima table
    explorer.click('#optima-table tr[data-role="case-study"] a.design')
    explorer.wait_for_function(
        "document.getElementById('detail-trace').dataset.design === 'case study'"
    )
    assert explorer.text_content("#detail-id") == "case study"
    assert explorer.console_errors == []


def test_every_preset_gives_the_rows_of_its_optimum_table(explorer, explorer_run):
    """Each of the study's optima set from the preset list (minimised metric and both bounds)
    marks, in both cases, the designs of its CSV table, and a limit changes the pick."""
    fronts = pd.read_csv(explorer_run / "fronts.csv")
    options = explorer.eval_on_selector_all("#preset option", "os => os.map(o => o.value)")
    assert set(options) == {"", "table6", "table7", "window"}
    unconstrained = {}
    for case in ("unladen", "full_payload"):
        explorer.select_option("#case", case)
        explorer.click("#reset")
        explorer.select_option("#minimise", "energy")
        explorer.wait_for_function("window.evpt.settled()")
        unconstrained[case] = _optimum_ids(explorer)
        for name in ("table6", "table7", "window"):
            explorer.select_option("#preset", name)
            explorer.wait_for_function("window.evpt.settled()")
            shown = _optimum_ids(explorer)
            table = pd.read_csv(explorer_run / f"{name}.csv")
            rows = table[(table["case"] == case) & (table["design"] == "optimum")]
            assert set(shown) == set(rows["topology"]), (case, name)
            for _, row in rows.iterrows():
                ident = shown[row["topology"]]
                assert bool(ident) == bool(row["found"]), (case, name, row["topology"])
                if not row["found"]:
                    continue
                _, topo, k = ident.split("/")
                design = fronts[(fronts["case"] == case) & (fronts["topology"] == topo)]
                design = design.iloc[int(k)]
                for column in ("energy_kwh_per_100km", "cost_usd", "accel_0_100_s", "mass_kg"):
                    assert design[column] == pytest.approx(row[column], rel=1e-5), (name, column)
    explorer.select_option("#case", "unladen")
    explorer.select_option("#preset", "table6")
    explorer.wait_for_function("window.evpt.state.case === 'unladen' && window.evpt.settled()")
    assert _optimum_ids(explorer) != unconstrained["unladen"]  # the 9.9 s limit moved one
    assert explorer.console_errors == []


def test_a_box_drawn_in_one_view_selects_the_same_designs_in_the_others(explorer):
    """A drag with the mouse over the middle of the energy-against-0-100 view: the cost views
    select the designs inside the box, and the 3-D view fades the others."""
    box = explorer.evaluate(
        """() => { const gd = document.getElementById('view-energy-accel');
        const xa = gd._fullLayout.xaxis, ya = gd._fullLayout.yaxis;
        const r = gd.getBoundingClientRect();
        const [x0, x1] = [0.3, 0.7].map(f => xa._offset + f * xa._length);
        const [y0, y1] = [0.2, 0.8].map(f => ya._offset + f * ya._length);
        return {px: [r.left + x0, r.top + y0, r.left + x1, r.top + y1],
                x: [xa.p2l(x0 - xa._offset), xa.p2l(x1 - xa._offset)].sort((a, b) => a - b),
                y: [ya.p2l(y0 - ya._offset), ya.p2l(y1 - ya._offset)].sort((a, b) => a - b)}; }"""
    )
    x0, y0, x1, y1 = box["px"]
    explorer.mouse.move(x0, y0)
    explorer.mouse.down()
    explorer.mouse.move((x0 + x1) / 2, (y0 + y1) / 2, steps=5)
    explorer.mouse.move(x1, y1, steps=5)
    explorer.mouse.up()
    explorer.wait_for_function("window.evpt.state.selection !== null && window.evpt.settled()")
    fronts = explorer.evaluate("window.evpt.data.fronts.unladen")
    expected = {
        topo: sorted(
            k
            for k, (a, e) in enumerate(
                zip(f["metrics"]["accel"], f["metrics"]["energy"], strict=True)
            )
            if box["x"][0] <= a <= box["x"][1] and box["y"][0] <= e <= box["y"][1]
        )
        for topo, f in fronts.items()
    }
    assert sum(map(len, expected.values())) > 0
    for view in ("view-cost-energy", "view-cost-accel"):
        selected = explorer.evaluate(
            """(id) => { const gd = document.getElementById(id); const out = {};
            gd.data.forEach(d => { if (d.meta && d.meta.role === 'front')
              out[d.meta.topology] = Array.from(d.selectedpoints || []).sort((a, b) => a - b); });
            return out; }""",
            view,
        )
        assert selected == expected, view
    faded = explorer.evaluate(
        """() => { const gd = document.getElementById('view-3d'); const out = {};
        gd.data.forEach(d => { if (d.meta && d.meta.role === 'front')
          out[d.meta.topology] = d.marker.color.map((c, k) => c.startsWith('rgba') ? -1 : k)
            .filter(k => k >= 0); });
        return out; }"""
    )
    assert faded == expected
    assert explorer.console_errors == []
