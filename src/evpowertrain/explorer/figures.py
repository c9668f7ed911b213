"""The explorer's plotly figures, built from the page's data: a case's fronts in the three 2-D
projections and in 3-D, the detail views' empty templates (the page fills them in when a design
is clicked), the hypervolume convergence and the guideline chart.

Every trace of a front view carries `meta` = {"role": ..., "topology": ...} so that the page's
script can find it: "front" (one per topology, rows in fronts.csv order, `customdata[0]` the
row number k of the id `<case>/<topology>/<k>`), "sweep", "case-study" and "optimum".
Every string from the results that plotly shows (a case, a topology, a metric's label, which
names the study's cycle) goes through `tables.plotly_text`.
"""

from __future__ import annotations

from typing import Any

import plotly.graph_objects as go
from plotly.subplots import make_subplots

from evpowertrain.explorer.tables import plotly_text as text
from evpowertrain.reporting.front_figures import OKABE_ITO
from evpowertrain.reporting.map_figures import AXLE_COLOURS

#: The three 2-D projections (x, y) and their element ids; the 3-D view is "view-3d".
VIEWS_2D = (("accel", "energy"), ("energy", "cost"), ("accel", "cost"))
GREY = "#bdbdbd"
#: The case study's mark (matplotlib's "gold", as in reporting/front_figures.py).
CASE_STUDY_COLOUR = "#FFD700"
_FONT = {"family": "DejaVu Sans, Arial, sans-serif", "size": 12}


def view_id(x: str, y: str) -> str:
    return f"view-{y}-{x}"


def axis_title(metrics: dict[str, dict], name: str) -> str:
    m = metrics[name]
    return text(f"{m['label']} ({m['unit']})")


def short_title(metrics: dict[str, dict], name: str) -> str:
    """'energy (kWh/100 km)', '0-100 km/h (s)', 'cost (US$)'."""
    words = {"energy": "energy", "accel": "0-100 km/h", "cost": "cost", "range": "range"}
    return text(f"{words.get(name, name)} ({metrics[name]['unit']})")


def _hover(case: str, topo: str, fields: list[tuple[str, str, str, str]]) -> str:
    """A hovertemplate: the design id, then one line per (label, customdata index, format,
    unit)."""
    lines = [f"<b>{text(case)}/{text(topo)}/%{{customdata[0]}}</b>"]
    for label, index, fmt, unit in fields:
        lines.append(f"{text(label)}: %{{customdata[{index}]:{fmt}}} {text(unit)}".rstrip())
    return "<br>".join(lines) + f"<extra>{text(topo)}</extra>"


def _custom(front: dict, metrics: dict[str, dict], variables: dict[str, tuple[str, str]]):
    """customdata rows [k, variables..., metrics...] and the hover fields that read them."""
    columns: list[list] = [list(range(len(front["ids"])))]
    fields = []
    for column, values in front["variables"].items():
        label, unit = variables[column]
        fmt = ".0f" if column == "cells_series" else ".4g"
        fields.append((label, str(len(columns)), fmt, "" if unit == "-" else unit))
        columns.append(values)
    for name, m in metrics.items():
        fmt = {"energy": ".3f", "accel": ".2f", "cost": ",.0f", "range": ".1f"}.get(name, ".0f")
        fields.append((m["label"], str(len(columns)), fmt, m["unit"]))
        columns.append(front["metrics"][name])
    rows = [list(r) for r in zip(*columns, strict=True)]
    return rows, fields


def front_view(data: dict, case: str, axes: tuple[str, ...]) -> dict[str, Any]:
    """One view of `case`'s fronts: 2-D for two metric names, 3-D for three."""
    metrics, styles = data["metrics"], data["topologies"]
    variables = {v["column"]: (v["label"], v["unit"]) for v in data["variables"]}
    three_d = len(axes) == 3
    # the fronts' thousands of points in WebGL (fast to restyle when a limit moves); the few
    # marks on top (case study, optima) as SVG
    many = go.Scatter3d if three_d else go.Scattergl
    scatter = go.Scatter3d if three_d else go.Scatter
    fig = go.Figure()
    for topo, style in styles.items():
        front = data["fronts"][case].get(topo)
        if front is None:
            continue
        custom, fields = _custom(front, metrics, variables)
        coords = {a: front["metrics"][name] for a, name in zip("xyz", axes, strict=False)}
        fig.add_trace(
            many(
                **coords,
                mode="markers",
                name=text(f"{topo} ({len(front['ids'])})"),
                legendgroup=topo,
                marker={
                    "color": style["colour"],
                    "symbol": _symbol(style["marker"], three_d),
                    "size": 3 if three_d else 6,
                    "line": {"width": 0},
                },
                customdata=custom,
                hovertemplate=_hover(case, topo, fields),
                meta={"role": "front", "topology": topo},
                **({} if three_d else {"unselected": {"marker": {"opacity": 0.12}}}),
            )
        )
    for topo, sweep in data.get("sweeps", {}).get(case, {}).items():
        style = styles.get(topo, {"colour": GREY, "marker": "circle"})
        coords = {a: sweep[name] for a, name in zip("xyz", axes, strict=False)}
        fig.add_trace(
            many(
                **coords,
                mode="markers",
                name=text(f"{topo} dense sweep"),
                legendgroup=topo,
                visible="legendonly",
                marker={
                    "color": style["colour"],
                    "symbol": "circle-open",
                    "size": 3 if three_d else 5,
                },
                hovertemplate=text(f"{topo} dense sweep") + "<extra></extra>",
                meta={"role": "sweep", "topology": topo},
            )
        )
    cs = data["case_study"].get(case)
    if cs is not None:
        coords = {a: [cs["metrics"][name]] for a, name in zip("xyz", axes, strict=False)}
        state = "" if cs["feasible"] else "<br>infeasible: " + text(cs["reason"])
        lines = [
            text(f"{metrics[n]['label']}: {cs['metrics'][n]:.4g} {metrics[n]['unit']}")
            for n in metrics
            if cs["metrics"][n] is not None
        ]
        fig.add_trace(
            scatter(
                **coords,
                mode="markers",
                name="case study" + ("" if cs["feasible"] else " (infeasible)"),
                marker={  # as in the static figures: a gold star edged in black
                    "color": CASE_STUDY_COLOUR,
                    "symbol": "x" if three_d else "star",
                    "size": 8 if three_d else 16,
                    "line": {"color": "#000000", "width": 1},
                },
                hovertemplate=f"<b>case study</b> ({text(cs['topology'])})<br>"
                + "<br>".join(lines)
                + state
                + "<extra></extra>",
                meta={"role": "case-study", "topology": cs["topology"]},
            )
        )
    fig.add_trace(
        scatter(
            **{a: [] for a in "xyz"[: len(axes)]},
            mode="markers",
            name="constrained optimum",
            marker={
                "color": [],
                "symbol": "diamond-open" if three_d else "star-diamond",
                "size": 12 if three_d else 18,
                "line": {"color": "#000000", "width": 2},
            },
            customdata=[],
            hovertemplate="<b>%{customdata[0]}</b><br>constrained optimum<extra></extra>",
            meta={"role": "optimum", "topology": ""},
        )
    )
    title = dict(font=_FONT)
    if three_d:
        fig.update_layout(
            scene={
                # short titles: plotly clips long ones in a 3-D scene
                "xaxis": {"title": {"text": short_title(metrics, axes[0])}},
                "yaxis": {"title": {"text": short_title(metrics, axes[1])}},
                "zaxis": {"title": {"text": short_title(metrics, axes[2])}},
            },
            title={"text": "All three objectives", **title},
        )
    else:
        fig.update_layout(
            xaxis={"title": {"text": axis_title(metrics, axes[0])}},
            yaxis={"title": {"text": axis_title(metrics, axes[1])}},
            dragmode="select",
            clickmode="event",
            title={
                "text": text(f"{metrics[axes[1]]['label']} against {metrics[axes[0]]['label']}"),
                **title,
            },
        )
    fig.update_layout(
        template="plotly_white",
        font=_FONT,
        margin={"l": 60, "r": 10, "t": 40, "b": 50},
        legend={"itemsizing": "constant", "font": {"size": 10}},
        uirevision=case,
        hovermode="closest",
    )
    return fig.to_plotly_json()


def _symbol(marker: str, three_d: bool) -> str:
    if not three_d:
        return marker
    known = {"circle", "square", "diamond", "cross", "x"}  # what scatter3d draws
    return {"triangle-up": "cross", "triangle-down": "square-open"}.get(
        marker, marker if marker in known else "circle"
    )


def trace_template() -> dict[str, Any]:
    """The cycle trace of a design: speed, machine torques, battery power and state of charge
    over time, on four stacked panels (the page fills in the data)."""
    fig = make_subplots(rows=4, cols=1, shared_xaxes=True, vertical_spacing=0.03)
    rows = [
        ("road speed", "#000000", 1),
        ("front machine torque", AXLE_COLOURS["front"], 2),
        ("rear machine torque", AXLE_COLOURS["rear"], 2),
        ("battery power", "#009E73", 3),
        ("state of charge", "#CC79A7", 4),
    ]
    for name, colour, row in rows:
        fig.add_trace(
            go.Scatter(x=[], y=[], mode="lines", name=name, line={"color": colour, "width": 1}),
            row=row,
            col=1,
        )
    for row, title in enumerate(
        ("speed (km/h)", "torque (N m)", "battery (kW)", "charge (%)"), start=1
    ):
        fig.update_yaxes(title_text=title, row=row, col=1)
    fig.update_xaxes(title_text="time (s)", row=4, col=1)
    fig.update_layout(
        template="plotly_white",
        font=_FONT,
        height=620,
        margin={"l": 70, "r": 10, "t": 30, "b": 45},
        legend={
            "orientation": "h",
            "x": 1,
            "xanchor": "right",
            "y": 1.02,
            "yanchor": "bottom",
            "font": {"size": 10},
        },
        title={"text": "Over the cycle", "font": _FONT, "x": 0.01, "y": 0.995},
    )
    return fig.to_plotly_json()


def energy_template() -> dict[str, Any]:
    """The energy balance of a design beside the case study's, kWh/100 km per term."""
    fig = go.Figure(
        [
            go.Bar(x=[], y=[], orientation="h", name="this design", marker={"color": OKABE_ITO[0]}),
            go.Bar(x=[], y=[], orientation="h", name="case study", marker={"color": "#999999"}),
        ]
    )
    fig.update_layout(
        template="plotly_white",
        font=_FONT,
        barmode="group",
        height=360,
        margin={"l": 190, "r": 10, "t": 40, "b": 45},
        xaxis={"title": {"text": "energy drawn from the cells (kWh/100 km)"}},
        yaxis={"autorange": "reversed"},
        title={"text": "Where the energy goes", "font": _FONT},
        legend={"orientation": "h", "y": -0.25},
    )
    return fig.to_plotly_json()


def map_layout() -> dict[str, Any]:
    """Layout of the operating points over the machine map (the page adds one panel per
    driven axle, its axes scaled to that axle's machine)."""
    fig = go.Figure()
    fig.update_layout(
        template="plotly_white",
        font=_FONT,
        height=430,
        margin={"l": 60, "r": 10, "t": 50, "b": 45},
        title={"text": "Operating points over the machine's efficiency map", "font": _FONT},
        legend={"orientation": "h", "y": -0.2},
    )
    return fig.to_plotly_json()["layout"]


def hypervolume_figure(data: dict) -> dict[str, Any]:
    """Hypervolume of each run's front against the generation: one panel per case."""
    cases = list(data["history"])
    fig = make_subplots(
        rows=1,
        cols=max(1, len(cases)),
        shared_yaxes=True,
        subplot_titles=[text(c) for c in cases] or ["no runs"],
    )
    for col, case in enumerate(cases, start=1):
        for topo, line in data["history"][case].items():
            style = data["topologies"].get(topo, {"colour": GREY})
            fig.add_trace(
                go.Scatter(
                    x=line["generation"],
                    y=line["hypervolume"],
                    mode="lines",
                    name=text(topo),
                    legendgroup=topo,
                    showlegend=col == 1,
                    line={"color": style["colour"], "width": 2},
                    hovertemplate=f"{text(topo)}, {text(case)}<br>generation %{{x}}<br>"
                    "hypervolume %{y:.4f}<extra></extra>",
                ),
                row=1,
                col=col,
            )
        fig.update_xaxes(title_text="generation (-)", row=1, col=col)
    fig.update_yaxes(title_text="hypervolume (normalised objectives, -)", row=1, col=1)
    fig.update_layout(
        template="plotly_white",
        font=_FONT,
        height=380,
        margin={"l": 70, "r": 10, "t": 60, "b": 45},
        title={"text": "NSGA-II convergence: hypervolume per generation", "font": _FONT},
    )
    return fig.to_plotly_json()


def guideline_figure(data: dict) -> dict[str, Any]:
    """Each topology's score for every objective set, relative to the best topology (100 %),
    one panel per case: the study's design guidelines at a glance."""
    rows = data["guidelines"]
    cases = list(dict.fromkeys(r["case"] for r in rows))
    fig = make_subplots(
        rows=1,
        cols=max(1, len(cases)),
        shared_yaxes=True,
        subplot_titles=[text(c) for c in cases] or ["none"],
    )
    for col, case in enumerate(cases, start=1):
        mine = [r for r in rows if r["case"] == case]
        for topo, style in data["topologies"].items():
            fig.add_trace(
                go.Bar(
                    y=[text(r["objectives"]) for r in mine],
                    x=[r["relative_pct"].get(topo) for r in mine],
                    customdata=[
                        [
                            r["scores"].get(topo),
                            text(r["measure"]),
                            text(r["best"]),
                            text(r["paper_best"] or "-"),
                        ]
                        for r in mine
                    ],
                    orientation="h",
                    name=text(topo),
                    legendgroup=topo,
                    showlegend=col == 1,
                    marker={"color": style["colour"]},
                    hovertemplate=f"<b>{text(topo)}</b>: %{{x:.1f}} % of the best<br>"
                    "%{customdata[1]}: %{customdata[0]}<br>best: %{customdata[2]} "
                    "(the paper's: %{customdata[3]})"
                    "<extra></extra>",
                ),
                row=1,
                col=col,
            )
        fig.update_xaxes(title_text="score relative to the best topology (%)", row=1, col=col)
    fig.update_yaxes(autorange="reversed", type="category")
    fig.update_yaxes(title_text="objectives", row=1, col=1)
    fig.update_layout(
        template="plotly_white",
        font=_FONT,
        barmode="group",
        height=140 + 70 * max(1, len({r["objectives"] for r in rows})),
        margin={"l": 130, "r": 10, "t": 60, "b": 45},
        title={
            "text": "Design guidelines: which topology is best for each set of objectives",
            "font": _FONT,
        },
    )
    return fig.to_plotly_json()
