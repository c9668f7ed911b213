"""Figures: built on their own Figure objects without touching the user's matplotlib backend,
written whole or not at all, and the same bytes every time they are drawn."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from evpowertrain.errors import EvptError
from evpowertrain.reporting.front_figures import (
    draw_hypervolume,
    draw_pareto_front,
    front_figure,
    hypervolume_figure,
    save,
    topology_style,
)
from evpowertrain.reporting.map_figures import draw_operating_points, operating_points_figure


@pytest.fixture(scope="module")
def fronts():
    """A small fronts.csv-like table: two topologies, one case, a trade-off of energy and
    0-100 km/h time."""
    rng = np.random.default_rng(5)
    rows = []
    for topo, shift in (("SM-SA", 0.0), ("IWM-SA", 0.6)):
        accel = np.sort(rng.uniform(7.0, 12.0, 9))
        for a in accel:
            rows.append(
                {
                    "case": "unladen",
                    "payload_kg": 0.0,
                    "topology": topo,
                    "energy_kwh_per_100km": 14.0 + shift + 20.0 / a,
                    "accel_0_100_s": a,
                    "cost_usd": 7000.0 + 300.0 * (12.0 - a),
                    "range_nedc_km": 180.0 + a,
                    "feasible": True,
                }
            )
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def history():
    generations = np.arange(1, 6)
    return pd.DataFrame(
        {
            "case": "unladen",
            "topology": np.repeat(["SM-SA", "IWM-SA"], len(generations)),
            "generation": np.tile(generations, 2),
            "hypervolume": np.concatenate([0.4 + 0.02 * generations, 0.5 + 0.01 * generations]),
        }
    )


@pytest.fixture(scope="module")
def operating_points():
    """Operating points of one central machine over a few seconds, as the fixed-power study
    writes them."""
    speed = np.linspace(0.0, 6000.0, 12)
    return pd.DataFrame(
        {
            "topology": "SM-SA",
            "axle": "front",
            "drive": "central",
            "machine_kw": 80.0,
            "machine_speed_rpm": speed,
            "machine_torque_nm": np.linspace(150.0, -60.0, len(speed)),
        }
    )


def _write_each(tmp_path, fronts, history, leaf, operating_points):
    """Every kind of figure, written under `tmp_path`; the paths written."""
    tmp_path.mkdir(exist_ok=True)
    return [
        *front_figure(fronts, "unladen", "accel", "energy", tmp_path / "front", benchmark=9.9),
        *hypervolume_figure(history, tmp_path / "hypervolume"),
        *operating_points_figure(leaf, operating_points, tmp_path / "operating_points"),
    ]


def test_a_figure_drawn_twice_gives_the_same_bytes(
    tmp_path, fronts, history, leaf, operating_points
):
    first = _write_each(tmp_path / "a", fronts, history, leaf, operating_points)
    second = _write_each(tmp_path / "b", fronts, history, leaf, operating_points)
    assert [p.name for p in first] == [p.name for p in second]
    assert {p.suffix for p in first} == {".png", ".svg"}
    for a, b in zip(first, second, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
    for path in first:
        data = path.read_bytes()
        if path.suffix == ".svg":
            assert data.startswith(b"<?xml") and b"<dc:date>" not in data
            assert b"Matplotlib v" not in data  # no version: same bytes after an upgrade
        else:
            assert data.startswith(b"\x89PNG") and b"Software" not in data


OKABE_ITO = {"#0072B2", "#E69F00", "#009E73", "#CC79A7", "#D55E00", "#56B4E9", "#F0E442", "#000000"}


def test_topologies_are_coloured_from_the_colour_blind_safe_palette():
    paper = ("SM-SA", "DM-DA", "IWM-SA", "IWM-DA")
    colours = [topology_style(t)[1] for t in paper]
    assert colours == ["#0072B2", "#E69F00", "#009E73", "#CC79A7"]
    others = ("A", "B", "C", "D")
    spares = [topology_style(t, paper + others)[1] for t in others]
    assert set(colours + spares) == OKABE_ITO
    assert [topology_style(t)[0] for t in paper] == ["o", "s", "^", "D"]


def test_the_figures_are_drawn_in_those_colours(tmp_path, fronts, history, leaf, operating_points):
    written = {
        p.name: p.read_text()
        for p in _write_each(tmp_path, fronts, history, leaf, operating_points)
        if p.suffix == ".svg"
    }
    assert "#0072b2" in written["front.svg"] and "#009e73" in written["front.svg"]
    assert "#d55e00" in written["operating_points.svg"]  # the front axle's points
    for text in written.values():
        for old in ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728"):  # matplotlib's tab: colours
            assert old not in text


def test_drawing_returns_a_figure_a_notebook_can_show(fronts, history, leaf, operating_points):
    figures = [
        draw_pareto_front(fronts, "unladen", "accel", "energy", benchmark=9.9),
        draw_hypervolume(history),
        draw_operating_points(leaf, operating_points),
    ]
    for fig in figures:
        assert isinstance(fig, Figure) and fig.axes
    legend = figures[0].axes[0].get_legend_handles_labels()[1]
    assert legend == ["SM-SA (9)", "IWM-SA (9)", "benchmark 9.9 s"]


def test_importing_evpowertrain_leaves_the_backend_alone():
    """A notebook's backend stays as it was: no matplotlib.use at import, no pyplot."""
    code = textwrap.dedent(
        """
        import sys
        import matplotlib
        import pandas as pd
        import evpowertrain, evpowertrain.cli, evpowertrain.workflow
        from evpowertrain.reporting import front_figures, map_figures
        history = pd.DataFrame(
            {"case": "c", "topology": "SM-SA", "generation": [1, 2], "hypervolume": [0.1, 0.2]}
        )
        front_figures.draw_hypervolume(history)
        print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
        """
    )
    env = {**os.environ, "MPLBACKEND": "svg"}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["svg", "False"]


def test_a_figure_written_over_is_replaced_whole_or_left_as_it_was(tmp_path, history, monkeypatch):
    path = tmp_path / "hypervolume"
    written = hypervolume_figure(history, path)
    before = {p: p.read_bytes() for p in written}

    def fail_half_way(self, fname, **kwargs):
        with open(fname, "wb") as fh:
            fh.write(b"half a figure")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", fail_half_way)
    with pytest.raises(EvptError) as err:
        save(draw_hypervolume(history, title="drawn again"), path)
    assert str(err.value) == f"cannot write {path}.png: No space left on device"
    assert {p: p.read_bytes() for p in written} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hypervolume.png", "hypervolume.svg"]
