"""The explorer page of an optimisation study's results folder: `explorer.html`, one file that
works offline (plotly.js, the data, the figures and the page's script are all inside it).

    write_study_explorer("results/paper")        # -> results/paper/explorer.html
"""

from __future__ import annotations

import html
import json
import re
from importlib import resources
from pathlib import Path
from typing import Any

import plotly
import plotly.io
from plotly.offline import get_plotlyjs

from evpowertrain import files as atomic
from evpowertrain._version import __version__
from evpowertrain.explorer import DEFAULT_DESIGNS_PER_FRONT, details, figures, tables
from evpowertrain.explorer import data as saved
from evpowertrain.explorer.data import StudyResults
from evpowertrain.outputs import EXPLORER_FILE


def _notes(data: StudyResults) -> list[str]:
    """What the page leaves out of the folder, and why (a sweep of another problem)."""
    table = data.results.sweep_pareto
    path = data.results.out / saved.SWEEP_PARETO_FILE
    if data.source == "sweep" or (table is None and not path.is_file()):
        return []
    table = table if table is not None else saved.read_designs(path)
    return saved.sweep_problems(data.results.out, table)[1] if len(table) else []


def study_payload(data: StudyResults, designs_per_front: int) -> dict[str, Any]:
    """Everything the page shows of a study's results, as JSON-ready data and figures."""
    study, results = data.study, data.results
    metrics = saved.metric_info(study)
    optima = saved.optimum_ids(data)
    cycle = study.cycles["energy"]
    rows = details.chosen_designs(data, designs_per_front, optima)
    payload: dict[str, Any] = {
        "kind": "study",
        "title": f"evpowertrain explorer: study '{study.name}'"
        + (" (dense sweeps of evpt sweep)" if data.source == "sweep" else ""),
        "description": study.description,
        "version": __version__,
        "plotly_version": plotly.__version__,
        "designs_per_front": designs_per_front,
        "metrics": metrics,
        "variables": [
            {"column": c, "label": label, "unit": unit} for c, label, unit in saved.VARIABLES
        ],
        "topologies": tables.topology_colours(study.topologies),
        "cases": [{"name": c.name, "payload_kg": c.payload_kg} for c in study.cases],
        "fronts": {
            case.name: {
                topo: saved.front_columns(front, metrics)
                for topo in study.topologies
                if (front := data.front(case.name, topo)) is not None
            }
            for case in study.cases
        },
        "case_study": saved.case_study_points(study, metrics),
        "optima": saved.optima_settings(study),
        "optimum_ids": optima,
        "no_feasible": results.no_feasible,
        "history": saved.history_lines(results),
        "guidelines": saved.guideline_rows(results),
        "sweeps": saved.sweep_points(data, metrics),
        "notes": _notes(data),
        "source": data.source,
        "cycle": details.cycle_arrays(cycle),
        "maps": details.map_grids(study.vehicle_for(study.cases[0])),
        "details": details.front_details(data, rows, cycle),
        "case_study_details": details.case_study_details(data, cycle),
        "simulate_hint": _simulate_hint(study),
    }
    payload["figures"] = {
        "views": {
            case["name"]: {
                **{
                    figures.view_id(x, y): figures.front_view(payload, case["name"], (x, y))
                    for x, y in figures.VIEWS_2D
                },
                "view-3d": figures.front_view(payload, case["name"], ("accel", "energy", "cost")),
            }
            for case in payload["cases"]
        },
        "trace": figures.trace_template(),
        "energy": figures.energy_template(),
        "map": figures.map_layout(),
        "hypervolume": figures.hypervolume_figure(payload),
        "guidelines": figures.guideline_figure(payload),
        "axle_colours": figures.AXLE_COLOURS,
        "grey": figures.GREY,
    }
    return payload


def _simulate_hint(study) -> str:
    """How to simulate a design the page has no trace of (the page adds its variables)."""
    if study.vehicle or study.vehicle_changes:
        return (
            "evpt simulate uses the packaged LEAF: this study changes its vehicle, so give the "
            "study's vehicle file as its argument"
        )
    return ""


def render(payload: dict[str, Any], page: str = "explorer") -> str:
    """The HTML of `page`: assets/page.html around the body assets/<page>.html, with
    explorer.css, plotly.js, `payload` (as the JSON of `<script id="evpt-data">`) and the
    script (assets/common.js, then assets/<page>.js) inside it."""
    assets = resources.files("evpowertrain.explorer") / "assets"
    text = plotly.io.json.to_json_plotly(payload)
    json.loads(text)  # a NaN or a type plotly's encoder cannot write fails here, not in the page
    scripts = ("common.js", f"{page}.js")
    script = "\n".join((assets / name).read_text(encoding="utf-8") for name in scripts)
    parts = {
        "TITLE": html.escape(payload["title"], quote=False),
        "STYLE": (assets / "explorer.css").read_text(encoding="utf-8"),
        "PLOTLYJS": get_plotlyjs(),
        "BODY": (assets / f"{page}.html").read_text(encoding="utf-8"),
        "DATA": text.replace("</", "<\\/"),
        "SCRIPT": script,
    }
    shell = (assets / "page.html").read_text(encoding="utf-8")
    # one pass over the shell alone: a {{...}} inside plotly.js or the data is left as it is
    return re.sub(r"\{\{([A-Z]+)\}\}", lambda m: parts[m.group(1)], shell)


#: Where a page holds its data (see `render`).
DATA_TAG = '<script id="evpt-data" type="application/json">'


def page_data(path: str | Path) -> dict[str, Any]:
    """The data an explorer page holds (the JSON of its `<script id="evpt-data">`), read back
    from the page's file."""
    text = Path(path).read_text(encoding="utf-8")
    start = text.index(DATA_TAG) + len(DATA_TAG)
    return json.loads(text[start : text.index("</script>", start)].replace("<\\/", "</"))


def write_study_explorer(
    out: str | Path, designs_per_front: int = DEFAULT_DESIGNS_PER_FRONT
) -> Path:
    """Write `out/explorer.html` from the results saved in `out` (atomically); returns its
    path. An `EvptError` if `out` holds no whole results."""
    folder = Path(out)
    if saved.is_study_folder(folder):
        data = saved.read_study_results(folder)
    else:
        data = saved.read_sweep_results(folder)
    page = render(study_payload(data, designs_per_front))
    return atomic.write_text(folder / EXPLORER_FILE, page)
