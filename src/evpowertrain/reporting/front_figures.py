"""Figures of a study's Pareto fronts, drawn from saved tables (`fronts.csv`, `hypervolume.csv`)
so that they can be redrawn without simulating: the paper's Figures 13-14 and 16-17 (2-D fronts
per topology with the case study's benchmark) and the hypervolume convergence of each run.

Each figure is built on its own `matplotlib.figure.Figure` (no pyplot state, no backend
chosen at import): `draw_pareto_front` and `draw_hypervolume` return it, to show in a
notebook; `front_figure` and `hypervolume_figure` also write it with `save`, as PNG and SVG
next to the path they are given, each file whole or not at all and the same bytes on every run.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from itertools import combinations
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from evpowertrain import files
from evpowertrain.optimisation.objectives import METRICS
from evpowertrain.optimisation.pareto import non_dominated
from evpowertrain.optimisation.study import Optimum

#: Dots per inch of the PNG files (and of any raster part of an SVG).
DPI = 130
#: Salt of the SVG element ids: fixed, so that ids do not change from run to run.
SVG_HASHSALT = "evpowertrain"
#: Metadata of each file format: no date and no matplotlib version, so that a figure drawn
#: again gives the same bytes (None leaves a key out).
FILE_METADATA: dict[str, dict[str, str | None]] = {
    "png": {"Software": None},
    "svg": {"Date": None, "Creator": None},
}

#: The Okabe-Ito palette, safe for colour-blind readers (Okabe & Ito (2008), "Color Universal
#: Design"): blue, orange, bluish green, reddish purple, vermillion, sky blue, yellow, black.
OKABE_ITO = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#D55E00", "#56B4E9", "#F0E442", "#000000")
#: Marker and colour of the paper's four topologies (the palette's first four: red and green
#: are not paired); other topologies take the next free pair.
TOPOLOGY_STYLE: dict[str, tuple[str, str]] = {
    "SM-SA": ("o", OKABE_ITO[0]),
    "DM-DA": ("s", OKABE_ITO[1]),
    "IWM-SA": ("^", OKABE_ITO[2]),
    "IWM-DA": ("D", OKABE_ITO[3]),
}
#: The rest of the palette, with their markers.
_SPARE_STYLES = list(zip(("v", "P", "X", "*"), OKABE_ITO[4:], strict=True))
#: Which metric goes on the x axis of a pair (earlier = x): time and energy as in Figures 13-14.
X_AXIS_ORDER = ("accel", "energy", "cost", "range", "mass")


def topology_style(topo: str, known: Sequence[str] = ()) -> tuple[str, str]:
    """(marker, colour) of `topo`; topologies outside the paper's four are styled by their
    position in `known`."""
    if topo in TOPOLOGY_STYLE:
        return TOPOLOGY_STYLE[topo]
    others = [t for t in known if t not in TOPOLOGY_STYLE]
    i = others.index(topo) if topo in others else 0
    return _SPARE_STYLES[i % len(_SPARE_STYLES)]


def plain(text: object) -> str:
    """A user's string (a study's name, a folder, a map's name) as matplotlib text that shows
    it as it is: a `$` escaped, so that a pair of them is not read as mathtext (which would
    fail to parse, or typeset, what lies between)."""
    return str(text).replace("$", r"\$")


def axis_label(name: str) -> str:
    m = METRICS[name]
    return f"{m.label} ({m.unit})"


def front_2d(points: pd.DataFrame, metrics: Sequence[str], range_cycle: str = "nedc"):
    """The rows of `points` that no other row dominates in `metrics` (metric names; range is
    maximised, the rest minimised), rows with a missing value left out, sorted by the first."""
    columns = [METRICS[m].column(range_cycle) for m in metrics]
    sign = np.array([-1.0 if METRICS[m].maximise else 1.0 for m in metrics])
    finite = points[np.isfinite(points[columns].to_numpy(float)).all(axis=1)]
    keep = non_dominated(finite[columns].to_numpy(float) * sign)
    return finite.iloc[keep].sort_values(columns[0], kind="stable")


def pairs(objectives: Sequence[str]) -> list[tuple[str, str]]:
    """Every pair of `objectives` as (x, y), x being the one earlier in `X_AXIS_ORDER`."""
    return [
        tuple(sorted(pair, key=X_AXIS_ORDER.index))  # type: ignore[misc]
        for pair in combinations(objectives, 2)
    ]


def figure_stem(x: str, y: str, case: str) -> str:
    """File stem of the `y` against `x` front figure of `case`, e.g. energy_vs_accel_unladen."""
    return f"{y}_vs_{x}_{case}"


def benchmarks(optima: Sequence[Optimum]) -> dict[str, float]:
    """Benchmark of each metric that an optimum constrains (its max, else its min): for the
    paper 0-100 km/h <= 9.9 s (Table 6) and energy <= 16.45 kWh/100 km (Table 7)."""
    out: dict[str, float] = {}
    for optimum in optima:
        for c in optimum.constraints:
            bound = c.max if c.max is not None else c.min
            if bound is not None:  # a constraint has a max or a min (Constraint checks)
                out.setdefault(c.metric, bound)
    return out


def save(fig: Figure, path: Path) -> list[Path]:
    """Write `fig` as PNG and SVG next to `path` (its suffix replaced), each atomically (a file
    written over is replaced whole or left as it was) and reproducibly (`FILE_METADATA`,
    `SVG_HASHSALT`). Returns the PNG and SVG paths."""
    written = []
    with matplotlib.rc_context({"svg.hashsalt": SVG_HASHSALT}):
        for fmt, metadata in FILE_METADATA.items():
            target = Path(path).with_suffix(f".{fmt}")
            with files.atomic_path(target) as tmp:
                fig.savefig(tmp, format=fmt, dpi=DPI, metadata=metadata)
            written.append(target)
    return written


def case_title(points: pd.DataFrame, case: str) -> str:
    payload = points["payload_kg"].dropna() if "payload_kg" in points else pd.Series()
    return f"{case} (payload {payload.iloc[0]:g} kg)" if len(payload) else case


def draw_pareto_front(
    fronts: pd.DataFrame,
    case: str,
    x: str,
    y: str,
    *,
    range_cycle: str = "nedc",
    benchmark: float | None = None,
    reference: Mapping[str, float] | None = None,
    reference_label: str = "case study",
    title: str | None = None,
    cloud: bool = True,
) -> Figure:
    """2-D Pareto fronts of metric `y` against metric `x` (metric names), one marker and colour
    per topology, from the feasible rows of `case` in `fronts`; with `cloud`, every front design
    (the full-objective front seen in these two) as faint dots behind. `benchmark` draws a
    vertical line at that `x` value; `reference` (columns of a result row, e.g. the case
    study's) is drawn as a star where both its values are finite."""
    points = fronts[(fronts["case"] == case) & fronts["feasible"].astype(bool)]
    xcol, ycol = METRICS[x].column(range_cycle), METRICS[y].column(range_cycle)
    topologies = list(dict.fromkeys(fronts["topology"]))
    fig = Figure(figsize=(6.4, 4.6))
    ax = fig.subplots()
    for topo in topologies:
        own = points[points["topology"] == topo]
        front = front_2d(own, [x, y], range_cycle)
        if front.empty:
            continue
        marker, colour = topology_style(topo, topologies)
        if cloud:
            ax.scatter(own[xcol], own[ycol], s=3, color=colour, alpha=0.12, linewidths=0)
        ax.plot(
            front[xcol],
            front[ycol],
            marker=marker,
            color=colour,
            linestyle="-",
            linewidth=0.8,
            markersize=4,
            label=f"{topo} ({len(front)})",
        )
    if benchmark is not None:
        ax.axvline(
            benchmark,
            color="k",
            linewidth=1.2,
            label=f"benchmark {benchmark:g} {METRICS[x].unit}",
        )
    if reference is not None:
        rx, ry = (float(reference.get(c, np.nan)) for c in (xcol, ycol))
        if np.isfinite(rx) and np.isfinite(ry):
            ax.plot(
                rx,
                ry,
                marker="*",
                color="gold",
                markeredgecolor="k",
                markersize=14,
                linestyle="none",
                label=reference_label,
            )
    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(axis_label(y))
    ax.set_title(
        title
        or f"{case_title(points, case)}: Pareto fronts of "
        f"{METRICS[y].label.lower()} and {METRICS[x].label.lower()}",
        fontsize=9,
    )
    ax.grid(True, linewidth=0.3, alpha=0.6)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, title="topology (2-D front designs)", title_fontsize=8)
    fig.tight_layout()
    return fig


def front_figure(
    fronts: pd.DataFrame, case: str, x: str, y: str, path: Path, **drawing: Any
) -> list[Path]:
    """`draw_pareto_front(fronts, case, x, y, **drawing)` written as PNG and SVG next to
    `path`; returns both paths."""
    return save(draw_pareto_front(fronts, case, x, y, **drawing), path)


def draw_hypervolume(history: pd.DataFrame, *, title: str | None = None) -> Figure:
    """Hypervolume of each run's front against the generation (`hypervolume.csv`): one panel
    per case, one line per topology."""
    cases = list(dict.fromkeys(history["case"]))
    topologies = list(dict.fromkeys(history["topology"]))
    fig = Figure(figsize=(5.2 * len(cases), 4.0))
    axes = fig.subplots(1, len(cases), squeeze=False, sharey=True)
    for ax, case in zip(axes.flat, cases, strict=True):
        for topo, runs in history[history["case"] == case].groupby("topology", sort=False):
            marker, colour = topology_style(str(topo), topologies)
            ax.plot(
                runs["generation"],
                runs["hypervolume"],
                color=colour,
                marker=marker,
                markevery=max(1, len(runs) // 10),
                markersize=4,
                linewidth=1.2,
                label=topo,
            )
        ax.set_title(case, fontsize=9)
        ax.set_xlabel("generation")
        ax.grid(True, linewidth=0.3, alpha=0.6)
        ax.legend(fontsize=8, title="topology", title_fontsize=8)
    axes.flat[0].set_ylabel("hypervolume of the front (normalised objectives)")
    fig.suptitle(title or "NSGA-II convergence: hypervolume per generation", fontsize=10)
    fig.tight_layout()
    return fig


def hypervolume_figure(
    history: pd.DataFrame, path: Path, *, title: str | None = None
) -> list[Path]:
    """`draw_hypervolume` written as PNG and SVG next to `path`; returns both paths."""
    return save(draw_hypervolume(history, title=title), path)
