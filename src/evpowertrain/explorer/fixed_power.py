"""The explorer page of a fixed-power study's folder (`evpt study fixed-power`): Table 5 (ours
beside the paper's, with the differences) as a table and as bars, each topology's machine
operating points over the CADC, and which machine envelope the paper's figures support.

    write_fixed_power_explorer("results/fixed-power")    # -> results/fixed-power/explorer.html
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import plotly
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from evpowertrain import files as atomic
from evpowertrain._version import __version__
from evpowertrain.errors import EvptError
from evpowertrain.explorer.page import render
from evpowertrain.explorer.tables import kind_present, read_table, records, topology_colours
from evpowertrain.explorer.tables import plotly_text as text
from evpowertrain.outputs import EXPLORER_FILE
from evpowertrain.studies.fixed_power import PAPER_TABLE5, TOLERANCE

#: The files that make a folder a fixed-power study's (some of them only: half-written).
REQUIRED = ("table5.csv", "operating_points.csv", "envelopes.csv")
#: Table 5's metrics: key, label, unit, our column, the paper's, the difference's and its unit.
METRICS = (
    ("mass", "vehicle mass", "kg", "mass_kg", "paper_mass_kg", "mass_diff_kg", "kg"),
    ("accel", "0-100 km/h", "s", "accel_0_100_s", "paper_accel_0_100_s", "accel_diff_s", "s"),
    ("cost", "powertrain cost", "US$", "cost_usd", "paper_cost_usd", "cost_diff_pct", "%"),
    (
        "energy",
        "CADC energy",
        "kWh/100 km",
        "energy_kwh_per_100km",
        "paper_energy_kwh_per_100km",
        "energy_diff_pct",
        "%",
    ),
)
#: The tolerance of each metric's difference, in its unit (TOLERANCE of the study).
METRIC_TOLERANCE = {
    "mass": TOLERANCE["mass_kg"],
    "accel": TOLERANCE["accel_s"],
    "cost": TOLERANCE["cost_pct"],
    "energy": TOLERANCE["energy_pct"],
}
_TABLE5_TEXT = ("topology", "cycle")
_TABLE5_FLAGS = ("feasible", "within_tolerance")
_TABLE5_NUMBERS = (
    *(c for m in METRICS for c in m[3:6]),
    "energy_terminal_kwh_per_100km",
    "range_nedc_km",
)
POINT_COLUMNS = (
    "topology",
    "axle",
    "drive",
    "machine_kw",
    "time_s",
    "machine_speed_rpm",
    "machine_torque_nm",
    "machine_efficiency",
)
#: envelopes.csv's columns: label and unit.
ENVELOPE_COLUMNS = {
    "envelope": ("envelope", ""),
    "map": ("map", ""),
    "topology": ("topology", ""),
    "accel_0_100_s": ("0-100 km/h", "s"),
    "paper_accel_0_100_s": ("paper", "s"),
    "accel_diff_s": ("difference", "s"),
    "follows_cadc": ("follows the CADC", ""),
    "cadc_failure": ("why not", ""),
    "energy_kwh_per_100km": ("CADC energy", "kWh/100 km"),
    "smallest_sm_sa_kw": ("smallest SM-SA machine, CADC", "kW"),
    "smallest_sm_sa_kw_cadc130": ("smallest SM-SA machine, CADC130", "kW"),
    "paper_smallest_sm_sa_kw": ("paper's smallest", "kW"),
    "mean_abs_accel_diff_s": ("mean abs. 0-100 km/h error", "s"),
}
_ENVELOPE_TEXT = ("envelope", "map", "topology", "cadc_failure")
#: Marker of each axle's operating points (the colour is the topology's, or the efficiency).
AXLE_SYMBOLS = {"front": "circle", "rear": "x"}
#: The efficiency colour scale (cividis: colour-blind safe) runs over this range (%).
EFFICIENCY_RANGE = (60.0, 96.0)
_FONT = {"family": "DejaVu Sans, Arial, sans-serif", "size": 12}


def is_fixed_power_folder(folder: str | Path) -> bool:
    """Does `folder` hold a fixed-power study's results (table5.csv, operating_points.csv,
    envelopes.csv)? An `EvptError` naming the missing files if it holds some only."""
    return kind_present(Path(folder), REQUIRED, "fixed-power")


def read_fixed_power(folder: Path) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """table5.csv, operating_points.csv and envelopes.csv, checked."""
    t5 = read_table(
        folder / "table5.csv",
        (*_TABLE5_TEXT, *_TABLE5_FLAGS, *_TABLE5_NUMBERS),
        text=_TABLE5_TEXT,
        flags=_TABLE5_FLAGS,
    )
    points = read_table(
        folder / "operating_points.csv", POINT_COLUMNS, text=("topology", "axle", "drive")
    )
    envelopes = read_table(
        folder / "envelopes.csv",
        tuple(ENVELOPE_COLUMNS),
        text=_ENVELOPE_TEXT,
        flags=("follows_cadc",),
    )
    return t5, points, envelopes


def fixed_power_payload(folder: str | Path) -> dict[str, Any]:
    """Everything the fixed-power page shows, as JSON-ready data and plotly figures."""
    folder = Path(folder)
    if not is_fixed_power_folder(folder):
        raise EvptError(f"results folder {folder}: no fixed-power results ({', '.join(REQUIRED)})")
    t5, points, envelopes = read_fixed_power(folder)
    topologies = list(dict.fromkeys([*t5["topology"], *points["topology"]]))
    styles = topology_colours(topologies)
    metrics = [
        {
            "key": key,
            "label": label,
            "unit": unit,
            "ours": ours,
            "paper": paper,
            "diff": diff,
            "diff_unit": diff_unit,
            "tolerance": METRIC_TOLERANCE[key],
        }
        for key, label, unit, ours, paper, diff, diff_unit in METRICS
    ]
    payload: dict[str, Any] = {
        "kind": "fixed-power",
        "title": "evpowertrain explorer: fixed-power comparison, paper Table 5",
        "version": __version__,
        "plotly_version": plotly.__version__,
        "topologies": styles,
        "metrics": metrics,
        "table5": records(t5, ("topology", *_TABLE5_NUMBERS, *_TABLE5_FLAGS)),
        "paper_topologies": list(PAPER_TABLE5),
        "point_counts": {
            t: int(n) for t, n in points.groupby("topology", sort=False).size().items()
        },
        "envelope_columns": [
            {"column": c, "label": label, "unit": unit}
            for c, (label, unit) in ENVELOPE_COLUMNS.items()
        ],
        "envelopes": records(envelopes, tuple(ENVELOPE_COLUMNS)),
        "efficiency_range": list(EFFICIENCY_RANGE),
    }
    payload["figures"] = {
        "table5": table5_figure(t5, styles),
        "points": operating_points_figure(points, styles),
    }
    return payload


def table5_figure(t5: pd.DataFrame, styles: dict[str, dict[str, str]]) -> dict[str, Any]:
    """Table 5 as bars: one panel per metric, ours and the paper's side by side, a colour per
    topology (the paper's bars hatched)."""
    fig = make_subplots(
        rows=2,
        cols=2,
        subplot_titles=[f"{label} ({unit})" for _, label, unit, *_ in METRICS],
        vertical_spacing=0.14,
        horizontal_spacing=0.1,
    )
    for m, (key, label, unit, ours, paper, diff, diff_unit) in enumerate(METRICS):
        row, col = divmod(m, 2)
        for r in t5.itertuples(index=False):
            topo = str(r.topology)
            values = [getattr(r, ours), getattr(r, paper)]
            fig.add_trace(
                go.Bar(
                    x=["evpowertrain", "paper"],
                    y=[None if pd.isna(v) else float(v) for v in values],
                    name=text(topo),
                    legendgroup=topo,
                    showlegend=m == 0,
                    marker={
                        "color": styles[topo]["colour"],
                        "pattern": {"shape": ["", "/"], "fgcolor": "#ffffff"},
                        "line": {"color": "#333333", "width": 0.5},
                    },
                    customdata=[[None if pd.isna(getattr(r, diff)) else float(getattr(r, diff))]]
                    * 2,
                    hovertemplate=(
                        f"<b>{text(topo)}</b>, %{{x}}<br>{label}: %{{y:.4g}} {unit}<br>"
                        f"ours - paper: %{{customdata[0]:+.3g}} {diff_unit}<extra></extra>"
                    ),
                    meta={"role": "table5", "topology": topo, "metric": key},
                ),
                row=row + 1,
                col=col + 1,
            )
        axis = "" if m == 0 else str(m + 1)
        fig.update_layout({f"yaxis{axis}": {"title": {"text": f"{label} ({unit})"}}})
    fig.update_layout(
        template="plotly_white",
        font=_FONT,
        barmode="group",
        height=640,
        margin={"l": 70, "r": 10, "t": 40, "b": 40},
        legend={"title": {"text": "topology (hatched: paper)"}},
    )
    return fig.to_plotly_json()


def operating_points_figure(
    points: pd.DataFrame, styles: dict[str, dict[str, str]]
) -> dict[str, Any]:
    """Machine speed against torque at every CADC step, one trace per topology and axle
    (`meta` = {"role": "points", "topology", "axle"}; `customdata` = [time s, efficiency %]),
    coloured by topology (the page recolours them by efficiency)."""
    fig = go.Figure()
    for (topo, axle), rows in points.groupby(["topology", "axle"], sort=False):
        topo, axle = str(topo), str(axle)
        drive = str(rows["drive"].iloc[0])
        kw = float(rows["machine_kw"].iloc[0])
        efficiency = np.round(rows["machine_efficiency"].to_numpy(float) * 100.0, 2)
        fig.add_trace(
            go.Scattergl(
                x=np.round(rows["machine_speed_rpm"].to_numpy(float), 1).tolist(),
                y=np.round(rows["machine_torque_nm"].to_numpy(float), 2).tolist(),
                mode="markers",
                name=text(f"{topo} {axle} ({drive}, {kw:g} kW)"),
                legendgroup=topo,
                marker={
                    "color": styles[topo]["colour"],
                    "symbol": AXLE_SYMBOLS.get(axle, "circle"),
                    "size": 5,
                    "opacity": 0.6,
                },
                customdata=np.column_stack([rows["time_s"].to_numpy(float), efficiency]).tolist(),
                hovertemplate=(
                    f"<b>{text(topo)}</b>, {text(axle)} axle ({text(drive)}, {kw:g} kW)<br>"
                    "time: %{customdata[0]:.0f} s<br>speed: %{x:.0f} rpm<br>"
                    "torque: %{y:.1f} N m<br>efficiency: %{customdata[1]:.1f} %<extra></extra>"
                ),
                meta={"role": "points", "topology": topo, "axle": axle},
            )
        )
    fig.update_layout(
        template="plotly_white",
        font=_FONT,
        height=620,
        xaxis={"title": {"text": "machine speed (rpm)"}},
        yaxis={"title": {"text": "machine torque (N m)"}},
        margin={"l": 70, "r": 10, "t": 30, "b": 50},
        # below the plot, out of the way of the efficiency colour bar
        legend={"itemsizing": "constant", "orientation": "h", "y": -0.15, "x": 0},
        hovermode="closest",
    )
    return fig.to_plotly_json()


def write_fixed_power_explorer(folder: str | Path) -> Path:
    """Write `folder/explorer.html` (atomically) from a fixed-power study's results; its
    path."""
    folder = Path(folder)
    page = render(fixed_power_payload(folder), page="fixed_power")
    return atomic.write_text(folder / EXPLORER_FILE, page)
