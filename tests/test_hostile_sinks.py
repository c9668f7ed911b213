"""Hostile strings through every sink that shows a user's or the data's text (issue 13,
items 4, 5, 6 and 12): the explorer pages (the DOM and plotly, which reads tags in its text),
the Markdown reports (rendered by a CommonMark renderer that passes raw HTML through, as many
do) and the CSV tables (a spreadsheet runs a cell that starts with = + - @). Beside
tests/test_fuzz.py, which feeds hostile input files to the command line.

The strings come in as a study would give them: a study's name and description (any text), a
cycle file's name (any character a file name may hold) as `energy_cycle`, a case and an
optimum named as the study's pattern allows (`-`, `-t6`), and an EPA test car list's make and
model. A twin study, the same but for harmless names (each with a backtick, as the hostile
ones have, so that both are written as text rather than as code spans), gives the same
results: its report rendered has the same elements, which a string that injected one would
change.
"""

from __future__ import annotations

import csv
import json
import re
from html.parser import HTMLParser
from importlib import resources
from pathlib import Path

import pandas as pd
import pytest
from browser import (
    browser_fixture,  # noqa: F401 (the fixture `browser`)
    new_page,
    open_file,
)
from epa_rows import packaged_rows, rows
from explorer_pages import copy_results, page_data
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from markdown_it import MarkdownIt

from evpowertrain.cli import run
from evpowertrain.explorer import EXPLORER_FILE

#: A cycle file named as item 4 of the issue names it, and more: a tag plotly reads (`<b>`),
#: a hover template's `%{x}`, a code span's backtick, a table's `|`, emphasis.
CYCLE_NAME = (
    "e<img src=x onerror=&#97;&#108;&#101;&#114;&#116;&#40;&#49;&#41;>"
    "<b>bold %{x} `tick` |pipe| *star*"
)
#: A study's name and description: out of a code span, a raw <script> block after a line
#: break, an image, a link, a table, mathtext for matplotlib (the comparison's figure titles).
STUDY_NAME = "h`<img src=x onerror=alert(2)>` $\\frac{$\n<script>alert(3)</script>"
DESCRIPTION = (
    "desc <img src=x onerror=alert(4)> | `tick` *em* [link](javascript:alert(5))\n\n"
    "<script>alert(6)</script>\n# heading\n- item"
)
#: What the study's name patterns allow a case and an optimum to be called.
CASE, OPTIMUM = "-", "-t6"
#: The tags a Markdown renderer makes of our reports; a string that injects another fails.
REPORT_TAGS = {
    "h1", "h2", "h3", "p", "ul", "li", "table", "thead", "tbody", "tr", "th", "td", "code",
    "strong", "em", "img", "a",
}  # fmt: skip
#: The hostile strings' own tags (and the cycle's `%{x}`), as they would reach plotly raw.
INJECTED = re.compile(r"<(script|img|b>bold|a href)|%\{x\} `", re.IGNORECASE)


def study_toml(name: str, description: str, cycle: str, case: str, optimum: str) -> str:
    return f"""
name = {json.dumps(name)}
description = {json.dumps(description)}
topologies = ["SM-SA", "IWM-SA"]
objectives = ["energy", "accel", "cost"]
energy_cycle = {json.dumps(cycle)}
seed = 3
[[constraints]]
metric = "range"
min = 175.0
[[cases]]
name = "{case}"
[algorithm]
population = 8
generations = 2
[[optima]]
name = "{optimum}"
minimise = "energy"
constraints = [{{ metric = "accel", max = 9.9 }}]
"""


def evpt(*args) -> None:
    from typer.testing import CliRunner

    from evpowertrain.cli import app

    done = CliRunner().invoke(app, [str(a) for a in args])
    assert done.exit_code == 0, done.output


STUDIES = {  # name, description, cycle file, case, optimum
    "hostile": (STUDY_NAME, DESCRIPTION, f"{CYCLE_NAME}.csv", CASE, OPTIMUM),
    "twin": ("twin`x", "A twin.", "plain`c.csv", "x", "t6"),
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The hostile study and its plain twin run by `evpt optimise` (each writes its report
    and page): {"hostile", "twin"} -> output folder. The hostile study's page is written
    again with one traced design per front, so that it has designs with none."""
    folder = tmp_path_factory.mktemp("hostile")
    cadc = resources.files("evpowertrain") / "data" / "cycles" / "cadc_urban.csv"
    out = {}
    for kind, (name, description, cycle, case, optimum) in STUDIES.items():
        (folder / cycle).write_bytes(cadc.read_bytes())
        (folder / f"{kind}.toml").write_text(study_toml(name, description, cycle, case, optimum))
        out[kind] = folder / kind
        evpt("optimise", folder / f"{kind}.toml", "--out", out[kind])
    evpt("explore", out["hostile"], "--designs-per-front", 1)
    return out


@pytest.fixture(scope="module")
def compared(runs):
    """Beside each run of `runs`, a study the same but for its name, run with `--compare` to
    it: {"hostile", "twin"} -> the compared run's folder."""
    out = {}
    for kind, (_, description, cycle, case, optimum) in STUDIES.items():
        study = runs[kind].parent / f"{kind}-compared.toml"
        study.write_text(study_toml("compared", description, cycle, case, optimum))
        out[kind] = runs[kind].parent / f"{kind}-compared"
        evpt("optimise", study, "--out", out[kind], "--compare", runs[kind])
    return out


# --- Markdown ------------------------------------------------------------------------------


class Rendered(HTMLParser):
    """HTML read back: the start tags in order (with their attributes) and the text."""

    def __init__(self, html: str):
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.parts: list[str] = []
        self.feed(html)
        self.close()

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_startendtag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data):
        self.parts.append(data)

    @property
    def names(self) -> list[str]:
        return [t for t, _ in self.tags]

    @property
    def text(self) -> str:
        return " ".join("".join(self.parts).split())


#: CommonMark with raw HTML passed through, and GFM's tables and strikethrough.
RENDERER = MarkdownIt("commonmark", {"html": True}).enable(["table", "strikethrough"])


def render(markdown: str) -> Rendered:
    return Rendered(RENDERER.render(markdown))


def flat(text: str) -> str:
    return " ".join(text.split())


def assert_inert(page: Rendered, folder: Path) -> None:
    """No element but those our Markdown makes, no event handler, and every image and link
    a file of the folder (the figures)."""
    for tag, attrs in page.tags:
        assert tag in REPORT_TAGS, (tag, attrs)
        assert not any(k.startswith("on") for k in attrs), (tag, attrs)
        for key in ("src", "href"):
            if key in attrs:
                assert (folder / str(attrs[key])).is_file(), (tag, attrs)


def test_the_report_shows_every_hostile_string_as_text(runs):
    """Item 5: report.md, rendered, has the elements of the twin's and no other, and shows
    the study's name and description, the cycle's and the case's names as they are."""
    hostile = render((runs["hostile"] / "report.md").read_text())
    twin = render((runs["twin"] / "report.md").read_text())
    assert_inert(hostile, runs["hostile"])
    assert hostile.names == twin.names
    for text in (f"Study {STUDY_NAME}", DESCRIPTION, f"{CYCLE_NAME}.csv", f"{OPTIMUM}.csv"):
        assert flat(text) in hostile.text


def test_the_comparison_names_the_base_study_as_text(runs, compared):
    """Item 5: the heading and the paragraph naming the base run (its study's name and its
    folder), and its figures' titles (mathtext: `$\\frac{$` does not parse)."""
    hostile = render((compared["hostile"] / "report.md").read_text())
    twin = render((compared["twin"] / "report.md").read_text())
    assert_inert(hostile, compared["hostile"])
    assert hostile.names == twin.names
    assert f"Compared with {flat(STUDY_NAME)} ({runs['hostile']})" in hostile.text
    assert (compared["hostile"] / "compare_guidelines.svg").is_file()


#: Strings for `md`, each in every context below; what it must show is `flat(s)`.
HOSTILE_TEXT = [
    "<script>alert(1)</script>",
    "<img src=x onerror=alert(1)>",
    f"{CYCLE_NAME}.csv",
    STUDY_NAME,
    DESCRIPTION,
    "a`b`c",
    "``x``",
    "`",
    "x | y",
    "line\n<script>alert(1)</script>",
    "two\n\nparagraphs",
    "# heading",
    "h #",
    "- item",
    "+ item",
    "* item",
    "1. item",
    "2) item",
    "> quote",
    "---",
    "===",
    "    indented code",
    "*em* **strong** _u_ __uu__",
    "[link](javascript:alert(1))",
    "![i](x)",
    "<http://evil.example>",
    "&lt;b&gt; &amp; &#60;",
    "trail\\",
    "~~strike~~",
    "$x$ maths",
    "foo_bar_baz",
    "_x_",
    "<!-- comment -->",
    "<?php x ?>",
    "<![CDATA[x]]>",
    "tab\there",
    "a\r\nb",
    "\u2028x",
    "-",
    "|",
    "[^1]",
    "x <b>y</b>",
    "\\*not em\\*",
    "energy <= 16.45 and >= 16.4",  # the tool's own text, which md leaves as it is
    "SM-SA > IWM-SA",
    "cost (US$) & more",
    "<=x@evil.example>",
    "<1@evil.example>",
    "a<b",
    "&copy; &#x3C;",
]
#: Where a report puts a user's string; `{}` is it.
CONTEXTS = [
    "{}",
    "Study {} here",
    "# Study {}",
    "## Compared with {} (x)",
    "- {}: x",
    "- **{}**: x",
    "| a | b |\n| --- | --- |\n| {} | x |",
    "*{}* ([SVG](f.svg))",
    "![{}](f.png)",
]


def _check_md(text: str, context: str, code: bool) -> None:
    from evpowertrain.reporting.markdown import md

    written = md(text, code=code)
    shown = render(context.format(written))
    plain = md("word", code=code and written.startswith("`"))
    expected = render(context.format(plain))
    assert "\n" not in written and "\r" not in written
    assert shown.names == expected.names, (text, context, written)
    alt = [a.get("alt") for t, a in shown.tags if t == "img"]
    if alt:
        assert alt == [flat(text)], (text, context)
    else:
        assert flat(text) in shown.text, (text, context, written)


@pytest.mark.parametrize("code", [False, True])
@pytest.mark.parametrize("context", CONTEXTS)
def test_md_makes_a_string_inert_in_every_context(context, code):
    for text in HOSTILE_TEXT:
        _check_md(text, context, code)


@settings(
    max_examples=300,
    derandomize=True,
    database=None,
    deadline=None,
    phases=[Phase.explicit, Phase.generate],
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    text=st.text(alphabet=st.sampled_from(list("ab1x \n\t<>&|`*_[]()!#+-=.:~$\\'\"/;%{}^@")))
    .map(str.strip)
    .filter(lambda s: s.strip()),
    context=st.sampled_from(CONTEXTS),
    code=st.booleans(),
)
def test_md_makes_any_string_of_markdown_characters_inert(text, context, code):
    _check_md(text, context, code)


def test_md_leaves_plain_names_as_they_are():
    """The paper's names need no escaping: its report is the same bytes as before."""
    from evpowertrain.reporting.markdown import md

    for name in ("paper", "full_payload", "SM-SA", "table7_at_benchmark", "0-100 km/h"):
        assert md(name) == name
        assert md(name, code=True) == f"`{name}`"


# --- CSV -----------------------------------------------------------------------------------

#: A cell a spreadsheet runs: = + - @ tab or carriage return first; a plain number is not one.
FORMULA = re.compile(r"^[=+\-@\t\r]")
NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def formula_cells(folder: Path) -> list[tuple[str, str]]:
    """(file, cell) of every cell of the folder's CSVs that a spreadsheet would run."""
    out = []
    for path in sorted(folder.glob("*.csv")):
        with path.open(newline="", encoding="utf-8") as f:
            for row in csv.reader(f):
                out += [(path.name, c) for c in row if FORMULA.match(c) and not NUMBER.match(c)]
    return out


def test_no_csv_cell_of_a_study_runs_in_a_spreadsheet(runs):
    """Item 6's sibling: the case `-` and the optimum `-t6` are written `'-` and `'-t6`."""
    assert formula_cells(runs["hostile"]) == []
    fronts = pd.read_csv(runs["hostile"] / "fronts.csv")
    assert set(fronts["case"]) == {f"'{CASE}"}


def test_names_a_spreadsheet_would_run_still_read_back(runs, tmp_path, capsys):
    """The tool's readers take the `'` off again (`files.read_csv`): the report and the page
    of the hostile study, written again from its folder, name its case `-`."""
    folder = copy_results(runs["hostile"], tmp_path / "copy")
    assert run(["report", str(folder)]) == 0, capsys.readouterr().err
    assert run(["explore", str(folder)]) == 0, capsys.readouterr().err
    data = page_data(folder / EXPLORER_FILE)
    assert [c["name"] for c in data["cases"]] == [CASE]
    assert set(data["fronts"][CASE]) == {"SM-SA", "IWM-SA"}
    assert all(i.startswith(f"{CASE}/") for ids in data["optimum_ids"].values() for i in ids)
    again, first = ((f / "report.md").read_text() for f in (folder, runs["hostile"]))
    assert again == re.sub(r"\nRun time: .* s\.\n", "", first)  # evpt report has no run time


#: An EPA make and model a spreadsheet would run, with tags plotly would read (today's main
#: draws the make's link, to evil.example, in the legend of the validation page).
MAKE = (
    '=HYPERLINK("https://evil.example/","x")<img src=x onerror=alert(7)>'
    '<a href="https://evil.example/" popup=\'x");alert(8);//\'>Nissan</a>'
)
MODEL = '@SUM(1+1)*cmd|" /C calc"!A0 <b>bold</b><a href="https://evil.example/">a</a>'


@pytest.fixture(scope="module")
def validation_run(tmp_path_factory):
    """`evpt study validation` on the LEAF and a Model 3 of the packaged list, the LEAF's make
    and model hostile (fixed parameters, no fit): its output folder."""
    folder = tmp_path_factory.mktemp("hostile-validation")
    epa = packaged_rows()
    leaf = rows(epa, "LEAF", "KWB115", 0)
    leaf["Represented Test Veh Make"] = MAKE
    leaf["Represented Test Veh Model"] = MODEL
    pd.concat([leaf, rows(epa, "Model 3 RWD")]).to_csv(folder / "cars.csv", index=False)
    parameters = {"charger_efficiency": 0.9, "auxiliary_power_w": 450.0, "loss_size_exponent": 0.6}
    (folder / "p.json").write_text(json.dumps({"parameters": parameters}))
    out = folder / "out"
    evpt("study", "validation", "--out", out, "--vehicles", folder / "cars.csv",
         "--parameters", folder / "p.json")  # fmt: skip
    return out


def test_epa_text_a_spreadsheet_would_run_is_neutralised(validation_run):
    """Item 6: results.csv and by_make.csv (and the rest) write the make `'=HYPERLINK(...)`
    and the model `'@SUM(...)`; the page, reading them back, shows them as they were."""
    assert formula_cells(validation_run) == []
    results = pd.read_csv(validation_run / "results.csv")
    assert f"'{MAKE}" in set(results["make"]) and f"'{MODEL}" in set(results["model"])
    assert f"'{MAKE}" in set(pd.read_csv(validation_run / "by_make.csv")["make"])
    data = page_data(validation_run / EXPLORER_FILE)
    column = [c["column"] for c in data["columns"]].index("make")
    assert MAKE in {r[column] for r in data["rows"]} and MAKE in data["makes"]


def test_the_validation_report_shows_the_make_as_text(validation_run):
    page = render((validation_run / "report.md").read_text())
    assert_inert(page, validation_run)
    assert flat(MAKE) in page.text


def test_write_csv_and_read_csv_give_back_every_text(tmp_path):
    from evpowertrain import files

    cells = ["-x", "=1+1", "+a", "@S", "\tt", "'-x", "''=y", "-0.5", "+1e3", "-", "a", "'a", ""]
    table = pd.DataFrame({"text": cells, "number": range(len(cells)), "-h": "x"})
    path = files.write_csv(tmp_path / "t.csv", table)
    assert formula_cells(tmp_path) == []
    back = files.read_csv(path, dtype={"text": str}, keep_default_na=False)
    assert back["text"].tolist() == cells and list(back.columns) == list(table.columns)
    plain = pd.DataFrame({"a": ["x", "y"], "b": [-1.5, 2.0]})  # nothing to neutralise
    assert files.write_csv(tmp_path / "p.csv", plain).read_text() == plain.to_csv(index=False)


# --- the explorer page, in Python ---------------------------------------------------------

PLOTLY_KEYS = {"name", "hovertemplate", "text", "customdata", "x", "y"}


def plotly_strings(figure) -> list[str]:
    """Every string of a plotly figure (JSON) under a key whose text plotly shows."""
    out: list[str] = []

    def walk(node, shown):
        if isinstance(node, dict):
            for key, value in node.items():
                if key != "meta":
                    walk(value, shown or key in PLOTLY_KEYS)
        elif isinstance(node, list):
            for value in node:
                walk(value, shown)
        elif isinstance(node, str) and shown:
            out.append(node)

    walk(figure, False)
    return out


def test_the_page_gives_plotly_the_cycle_name_escaped(runs):
    """Item 4's plotly sinks: an axis title, a hover label and a legend would read the cycle's
    `<b>` (and its `%{x}`); every string plotly shows is escaped."""
    data = page_data(runs["hostile"] / EXPLORER_FILE)
    shown = plotly_strings(data["figures"])
    assert not [s for s in shown if INJECTED.search(s)]
    assert any("&lt;IMG SRC=X" in s and "&#37;{X} `TICK`" in s for s in shown)  # its label
    # the data itself is as it was: the page writes it as text
    assert data["cycle"]["name"] == CYCLE_NAME
    assert data["cases"][0]["name"] == CASE and data["title"].endswith(f"'{STUDY_NAME}'")


def test_the_validation_page_gives_plotly_the_make_escaped(validation_run):
    data = page_data(validation_run / EXPLORER_FILE)
    shown = plotly_strings(data["figures"])
    assert not [s for s in shown if INJECTED.search(s)]
    assert any("&lt;a href=" in s for s in shown)


def test_the_fixed_power_figures_escape_the_names_from_their_tables():
    from evpowertrain.explorer.fixed_power import (
        METRICS,
        operating_points_figure,
        table5_figure,
    )
    from evpowertrain.explorer.tables import topology_colours

    topo = 'X<a href="https://evil.example/">'
    styles = topology_colours([topo])
    t5 = pd.DataFrame([{"topology": topo, **{c: 1.0 for m in METRICS for c in m[3:6]}}])
    points = pd.DataFrame(
        {
            "topology": [topo],
            "axle": ["<b>front"],
            "drive": ["<b>central"],
            "machine_kw": [80.0],
            "machine_efficiency": [0.9],
            "machine_speed_rpm": [1000.0],
            "machine_torque_nm": [100.0],
            "time_s": [1.0],
        }
    )
    for figure in (table5_figure(t5, styles), operating_points_figure(points, styles)):
        shown = plotly_strings(figure)
        assert shown and not [s for s in shown if INJECTED.search(s)]


def test_no_page_script_writes_html():
    """Every string reaches the pages as text (EVPT.el and cell; plotly through plotText)."""
    folder = resources.files("evpowertrain.explorer") / "assets"
    for path in folder.iterdir():
        if not path.name.endswith(".js"):
            continue
        source = path.read_text(encoding="utf-8")
        for sink in ("innerHTML", "outerHTML", "insertAdjacentHTML", "document.write"):
            assert sink not in source, (path.name, sink)


# --- no feasible design (item 12) ----------------------------------------------------------

NO_FEASIBLE = study_toml("nothing", "No design reaches the range.", "cadc", "unladen", "table6")
NO_FEASIBLE = NO_FEASIBLE.replace("min = 175.0", "min = 100000.0")


@pytest.fixture(scope="module")
def nothing_run(tmp_path_factory):
    """A study whose range limit no design meets (>= 100,000 km): its output folder."""
    folder = tmp_path_factory.mktemp("no-feasible")
    (folder / "study.toml").write_text(NO_FEASIBLE)
    evpt("optimise", folder / "study.toml", "--out", folder / "out")
    return folder / "out"


def test_a_study_with_no_feasible_design_gets_its_page(nothing_run, tmp_path, capsys):
    """Item 12: the run writes its page (no KeyError), and so does `evpt explore`; the page
    has each front, empty, and no optimum."""
    data = page_data(nothing_run / EXPLORER_FILE)
    assert {t: f["ids"] for t, f in data["fronts"]["unladen"].items()} == {
        "SM-SA": [],
        "IWM-SA": [],
    }
    assert data["optimum_ids"] == {"table6": []}
    assert set(data["no_feasible"]) == {"unladen SM-SA", "unladen IWM-SA"}
    folder = copy_results(nothing_run, tmp_path / "copy")
    assert run(["explore", str(folder)]) == 0, capsys.readouterr().err
    assert page_data(folder / EXPLORER_FILE)["optimum_ids"] == {"table6": []}


# --- in a browser --------------------------------------------------------------------------

#: Elements or attributes a hostile string would have made, anywhere in the page (plotly's SVG
#: text included), and the scripts the page holds (plotly.js, the data, its own).
INJECTIONS = """() => ({
  img: document.querySelectorAll("img").length,
  handlers: Array.from(document.querySelectorAll("*")).filter(e =>
    Array.from(e.attributes).some(a => a.name.startsWith("on"))).length,
  svgLinks: document.querySelectorAll("svg a").length,
  evil: Array.from(document.querySelectorAll("[href], [src]")).filter(e =>
    /evil|javascript:/.test(e.getAttribute("href") || e.getAttribute("src") || "")).length,
  scripts: document.querySelectorAll("script").length,
  bold: Array.from(document.querySelectorAll("svg tspan")).filter(e =>
    /^bold/i.test(e.textContent) && /font-weight/.test(e.getAttribute("style") || "")).length,
})"""
CLEAN = {"img": 0, "handlers": 0, "svgLinks": 0, "evil": 0, "scripts": 3, "bold": 0}


def hostile_page(browser, path):
    """`path` opened, any dialog (an alert a string ran) recorded and dismissed."""
    page = new_page(browser)
    page.dialogs = []

    def on_dialog(dialog):
        page.dialogs.append(dialog.message)
        dialog.dismiss()

    page.on("dialog", on_dialog)
    open_file(page, path)
    return page


def test_the_hostile_page_runs_nothing_and_shows_the_text(browser, runs):
    """Item 4 in Chromium: the page opens (the optima table names the energy cycle), a design
    without a trace is shown (its note's `evpt simulate --cycle` hint), a constrained optimum
    is hovered and clicked: no alert, no element the strings injected, each shown as it is."""
    page = hostile_page(browser, runs["hostile"] / EXPLORER_FILE)
    try:
        assert page.dialogs == []  # the alert of item 4, on the page's first draw
        assert page.text_content("#title").endswith(f"'{STUDY_NAME}'")
        assert page.text_content("#description") == DESCRIPTION
        label = f"{CYCLE_NAME.upper()}.CSV energy"
        assert label in page.text_content("#optima-table thead")
        assert label in page.text_content("#view-energy-accel .g-ytitle")  # plotly's
        untraced = page.evaluate(
            """() => { const d = window.evpt.data, c = window.evpt.state.case;
            for (const f of Object.values(d.fronts[c])) for (const id of f.ids)
              if (!d.details[id]) return id; return null; }"""
        )
        assert untraced, "every design has a trace: the note's hint is not shown"
        page.evaluate("(id) => window.evpt.showDetail(id)", untraced)
        assert f"--cycle {CYCLE_NAME} " in page.text_content("#detail-note code")
        # hover, then click, the last constrained optimum of the energy-against-0-100 view
        ident, x, y = page.evaluate(
            """() => { const gd = document.getElementById("view-energy-accel");
            const t = gd.data.find(d => d.meta && d.meta.role === "optimum");
            const r = gd.getBoundingClientRect(), xa = gd._fullLayout.xaxis,
              ya = gd._fullLayout.yaxis, n = t.x.length - 1;
            return [t.customdata[n][1], r.left + xa._offset + xa.l2p(t.x[n]),
                    r.top + ya._offset + ya.l2p(t.y[n])]; }"""
        )
        assert ident.startswith(f"{CASE}/")
        page.mouse.move(x, y)
        page.wait_for_selector("#view-energy-accel .hovertext")
        assert ident in page.text_content("#view-energy-accel .hovertext")
        page.mouse.click(x, y)
        page.wait_for_function(
            "(id) => document.getElementById('detail-trace').dataset.design === id", arg=ident
        )
        assert page.text_content("#detail-id") == ident
        assert page.text_content("#detail-trace .gtitle") == f"{ident} over {CYCLE_NAME.upper()}"
        assert page.evaluate(INJECTIONS) == CLEAN
        assert page.dialogs == [] and page.console_errors == []
    finally:
        page.context.close()


def test_the_validation_page_shows_the_make_as_text(browser, validation_run):
    """Item 6's make and model on the validation page: in plotly's legend and hover label,
    and in the detail table of a click, as text."""
    page = hostile_page(browser, validation_run / EXPLORER_FILE)
    try:
        assert MAKE in page.text_content("#simulated .legend")
        x, y = page.evaluate(
            """(make) => { const gd = document.getElementById("simulated");
            const t = gd._fullData.find(d => d.meta && d.meta.make === make);
            const xa = gd._fullLayout[t.xaxis.replace("x", "xaxis")],
              ya = gd._fullLayout[t.yaxis.replace("y", "yaxis")], r = gd.getBoundingClientRect();
            return [r.left + xa._offset + xa.l2p(t.x[0]),
                    r.top + ya._offset + ya.l2p(t.y[0])]; }""",
            MAKE,
        )
        page.mouse.move(x, y)
        page.wait_for_selector("#simulated .hovertext")
        assert MODEL in page.text_content("#simulated .hovertext")
        page.mouse.click(x, y)
        page.wait_for_function("document.getElementById('detail-table').dataset.configId")
        assert MODEL in page.text_content("#detail-table")
        assert page.evaluate(INJECTIONS) == CLEAN
        assert page.dialogs == [] and page.console_errors == []
    finally:
        page.context.close()


def test_the_page_of_no_feasible_design_says_so(browser, nothing_run):
    """Item 12 in Chromium: each topology's row says it has no feasible design, and the note
    that no design meets the study's limits, with the run's reason."""
    page = hostile_page(browser, nothing_run / EXPLORER_FILE)
    try:
        cells = page.locator("#optima-table tbody tr.none td:nth-child(2)").all_text_contents()
        assert cells == ["no feasible design", "no feasible design"]
        note = page.text_content("#optima-note")
        assert "No design meets the study's limits" in note and "violates range" in note
        assert page.console_errors == []
    finally:
        page.context.close()
