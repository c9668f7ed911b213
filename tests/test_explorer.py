"""The explorer's page and its data, without a browser (tests/test_explorer_browser.py opens
it): what `evpt explore` and a study's run write, the designs it holds traces of, the numbers
of the detail view checked against the engine, and the one-line errors of folders that hold no
whole results."""

import base64
import re

import numpy as np
import pandas as pd
import pytest
from explorer_pages import assert_self_contained, copy_results, page_data

from evpowertrain.cli import run
from evpowertrain.errors import EvptError
from evpowertrain.explorer import EXPLORER_FILE, details, write_explorer
from evpowertrain.explorer import data as saved
from evpowertrain.model.motor_map import RPM_PER_RAD_S


@pytest.fixture(scope="module")
def payload(explorer_run):
    return page_data(explorer_run / EXPLORER_FILE)


def floats(b64):
    return np.frombuffer(base64.b64decode(b64), dtype="<f4")


def test_a_run_writes_a_self_contained_page(explorer_run):
    page = (explorer_run / EXPLORER_FILE).read_text(encoding="utf-8")
    assert_self_contained(page)
    assert (explorer_run / EXPLORER_FILE).stat().st_size < 25e6


def test_every_front_row_is_in_the_page_with_its_id(payload, explorer_run):
    fronts = pd.read_csv(explorer_run / "fronts.csv")
    for (case, topo), rows in fronts.groupby(["case", "topology"]):
        front = payload["fronts"][case][topo]
        assert front["ids"] == [f"{case}/{topo}/{k}" for k in range(len(rows))]
        assert front["metrics"]["energy"] == pytest.approx(rows["energy_kwh_per_100km"].tolist())
        assert front["feasible"] == rows["feasible"].tolist()


def test_the_optima_the_page_names_are_the_rows_of_the_optima_tables(payload, explorer_run):
    fronts = pd.read_csv(explorer_run / "fronts.csv")
    for name in ("table6", "table7"):
        table = pd.read_csv(explorer_run / f"{name}.csv")
        found = table[(table["design"] == "optimum") & table["found"]]
        assert len(payload["optimum_ids"][name]) == len(found)
        for ident, (_, row) in zip(payload["optimum_ids"][name], found.iterrows(), strict=True):
            case, topo, k = ident.split("/")
            assert (case, topo) == (row["case"], row["topology"])
            design = fronts[(fronts["case"] == case) & (fronts["topology"] == topo)].iloc[int(k)]
            # the optima tables are written to 6 significant digits
            assert design["cost_usd"] == pytest.approx(row["cost_usd"], rel=1e-5)
            assert design["energy_kwh_per_100km"] == pytest.approx(
                row["energy_kwh_per_100km"], rel=1e-5
            )


def test_the_page_holds_traces_of_the_thinned_designs_and_every_optimum(payload):
    ids = set(payload["details"])
    for optimum in payload["optimum_ids"].values():
        assert set(optimum) <= ids
    for case, fronts in payload["fronts"].items():
        for topo, front in fronts.items():
            mine = {i for i in ids if i.startswith(f"{case}/{topo}/")}
            assert len(mine) >= min(payload["designs_per_front"], len(front["ids"]))


def test_thinning_spreads_picks_evenly_and_keeps_both_ends():
    rows = pd.DataFrame({"accel_0_100_s": [9.0, 5.0, 7.0, 6.0, 8.0, 4.0, 10.0]})
    front = saved.Front("c", "SM-SA", rows)
    picks = details.thinned(front, 3, "accel_0_100_s")
    assert picks == [5, 2, 6]  # ranks 0, 3 and 6 of 7: the quickest (4 s), 7 s, the slowest
    assert details.thinned(front, 10, "accel_0_100_s") == [5, 1, 3, 2, 4, 0, 6]
    assert details.thinned(front, 0, "accel_0_100_s") == []


def test_the_energy_balance_adds_up_to_the_energy_drawn_from_the_cells(payload):
    for ident, d in [*payload["details"].items(), *payload["case_study_details"].items()]:
        if not d["completed"]:  # a design that fails a step is short of what the cycle asks
            continue
        terms = sum(d["energy_kwh_per_100km"].values())
        # the cycle ends at rest and level: kinetic and potential energy net to zero
        assert terms == pytest.approx(d["cells_kwh_per_100km"], rel=1e-6), ident


def test_a_detail_trace_is_the_engines(payload, explorer_run, leaf):
    """The stored trace of one design against `evaluation.simulate` of the same design."""
    from evpowertrain.evaluation import simulate
    from evpowertrain.model.design import default_design

    fronts = pd.read_csv(explorer_run / "fronts.csv")
    ident = payload["optimum_ids"]["table6"][0]
    case, topo, k = ident.split("/")
    row = fronts[(fronts["case"] == case) & (fronts["topology"] == topo)].iloc[int(k)]
    payload_kg = {c["name"]: c["payload_kg"] for c in payload["cases"]}[case]
    vehicle = leaf.with_changes(body={"payload_kg": payload_kg})
    kw = {"front_kw": row["front_kw"], "cells_series": int(row["cells_series"])}
    kw["cells_parallel"] = row["cells_parallel"]
    if topo == "SM-SA":
        kw["front_ratio"] = row["front_ratio"]
    result = simulate(vehicle, default_design(vehicle, topo, **kw), "cadc")
    d = payload["details"][ident]
    torque = floats(d["axles"][0]["torque_nm"])
    expected = result.trace["front_machine_torque_nm"]
    np.testing.assert_allclose(torque, expected, atol=1e-3, rtol=1e-5)
    np.testing.assert_allclose(floats(d["soc_pct"]), 100 * result.trace["soc"], rtol=1e-6)
    speed = floats(payload["cycle"]["speed_kmh"]) / 3.6 * d["axles"][0]["speed_per_mps"]
    np.testing.assert_allclose(
        speed * RPM_PER_RAD_S, result.trace["front_machine_speed_rpm"], rtol=1e-5, atol=1e-3
    )
    energy = result.energy_j["aero_j"] / 3.6e6 * 100 / payload["cycle"]["distance_km"]
    assert d["energy_kwh_per_100km"]["aerodynamic drag"] == pytest.approx(energy, rel=1e-6)


def test_the_map_grid_is_the_machines_efficiency(payload, leaf):
    """A grid point of the page's normalised map, scaled to the LEAF's machine, against
    MotorMap.efficiency at that torque and speed."""
    grid = payload["maps"]["central"]
    motor = leaf.central_map
    i, j = 40, 130  # speed 40/128 of the top speed, torque 0.625 of the peak (motoring)
    u, tau = grid["speed_fraction"][i], grid["torque_fraction"][j]
    expected = motor.efficiency(tau * motor.peak_torque_nm, u * motor.max_speed_rad_s)
    assert grid["efficiency_pct"][j][i] == pytest.approx(100 * float(expected), abs=0.006)


def test_float32_arrays_go_through_base64_unchanged():
    values = np.array([0.0, -1.5, 3.25, np.nan], dtype=np.float32)
    back = floats(details.float32_b64(values))
    np.testing.assert_array_equal(back[:3], values[:3])
    assert np.isnan(back[3])


def test_evpt_explore_writes_the_page_again(explorer_run, tmp_path, capsys):
    copy = tmp_path / "copy"
    copy_results(explorer_run, copy)
    assert run(["explore", str(copy)]) == 0
    assert "explorer written" in capsys.readouterr().out
    # the same results give the same bytes (no date, no path in the page)
    assert (copy / EXPLORER_FILE).read_bytes() == (explorer_run / EXPLORER_FILE).read_bytes()
    assert run(["explore", str(copy), "--designs-per-front", "2"]) == 0
    data = page_data(copy / EXPLORER_FILE)
    assert data["designs_per_front"] == 2


def test_evpt_explore_refuses_a_folder_without_results(tmp_path, capsys):
    assert run(["explore", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "holds no results" in err and err.count("\n") == 1
    assert run(["explore", str(tmp_path / "nowhere")]) == 2
    assert "does not exist" in capsys.readouterr().err


def _lines(path, keep):
    """Keep the lines of `path` that `keep(line number, line)` says to (line 0: the header)."""
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(line for i, line in enumerate(lines) if keep(i, line)))


def _drop_column(path, name):
    table = pd.read_csv(path)
    table.drop(columns=[name]).to_csv(path, index=False)


#: Ways a results folder is half-written or damaged, each with a word its error must hold.
DAMAGE = {
    "no fronts": (lambda d: (d / "fronts.csv").unlink(), "fronts.csv"),
    "truncated study": (
        lambda d: (d / "study.json").write_text((d / "study.json").read_text()[:50]),
        "cannot read",
    ),
    "no optimum table": (lambda d: (d / "table6.csv").unlink(), "table6.csv missing"),
    "empty history": (lambda d: (d / "hypervolume.csv").write_text(""), "cannot read"),
    "history header only": (lambda d: _lines(d / "hypervolume.csv", lambda i, _: i == 0), "no "),
    "fronts header only": (lambda d: _lines(d / "fronts.csv", lambda i, _: i == 0), "no design"),
    "fronts cut off": (
        lambda d: (d / "fronts.csv").write_text((d / "fronts.csv").read_text()[:-7]),
        "cut off",
    ),
    "a topology missing": (
        lambda d: _lines(d / "fronts.csv", lambda i, line: i == 0 or ",IWM-SA," not in line),
        "topology IWM-SA",
    ),
    "a metric column missing": (
        lambda d: _drop_column(d / "fronts.csv", "accel_0_100_s"),
        "accel_0_100_s",
    ),
    "a design variable missing": (lambda d: _drop_column(d / "fronts.csv", "front_ratio"), "ratio"),
    "a guidelines column missing": (
        lambda d: _drop_column(d / "guidelines.csv", "objectives"),
        "guidelines.csv",
    ),
    "bad feasible": (
        lambda d: (d / "fronts.csv").write_text(
            (d / "fronts.csv").read_text().replace(",True,", ",maybe,", 1)
        ),
        "feasible",
    ),
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_evpt_explore_refuses_half_written_results(explorer_run, tmp_path, capsys, damage):
    broken = tmp_path / "broken"
    copy_results(explorer_run, broken)
    make, word = DAMAGE[damage]
    make(broken)
    assert run(["explore", str(broken)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert word in err, err
    assert not (broken / EXPLORER_FILE).exists()


def test_evpt_explore_refuses_a_file(explorer_run, capsys):
    assert run(["explore", str(explorer_run / "fronts.csv")]) == 2
    assert "a file, not a folder" in capsys.readouterr().err


def test_every_axis_of_the_study_page_names_its_unit(payload):
    """Each axis with a title (2-D, 3-D, every subplot) has its unit in brackets, but for the
    axes of names (categories)."""
    figures = [
        *(f for views in payload["figures"]["views"].values() for f in views.values()),
        *(payload["figures"][k] for k in ("trace", "energy", "hypervolume", "guidelines")),
    ]
    titled = 0
    for fig in figures:
        layout = fig["layout"]
        axes = [v for k, v in layout.items() if re.fullmatch(r"[xyz]axis\d*", k)]
        axes += [v for k, v in layout.get("scene", {}).items() if k.endswith("axis")]
        for axis in axes:
            text = axis.get("title", {}).get("text", "")
            if text and axis.get("type") != "category":
                titled += 1
                assert re.search(r"\(.+\)", text), text
    assert titled >= 2 * 4 * len(payload["cases"])


def test_the_page_colours_each_topology_as_the_static_figures(payload):
    from matplotlib.colors import to_hex

    from evpowertrain.reporting.front_figures import topology_style

    names = list(payload["topologies"])
    for topo, style in payload["topologies"].items():
        assert style["colour"] == to_hex(topology_style(topo, names)[1])
    for views in payload["figures"]["views"].values():
        for fig in views.values():
            for trace in fig["data"]:
                if trace.get("meta", {}).get("role") == "front":
                    colour = payload["topologies"][trace["meta"]["topology"]]["colour"]
                    assert trace["marker"]["color"] == colour


@pytest.mark.parametrize("count", [-1, 201])
def test_designs_per_front_out_of_range_is_refused(explorer_run, count):
    with pytest.raises(EvptError, match="designs per front"):
        write_explorer(explorer_run, count)


def test_evpt_explore_shows_a_folder_of_evpt_sweep_alone(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert run(["sweep", "paper", "--topology", "IWM-SA", "--points", "12", "--out", str(out)]) == 0
    assert run(["explore", str(out), "--designs-per-front", "3"]) == 0
    data = page_data(out / EXPLORER_FILE)
    swept = pd.read_csv(out / "sweep_front.csv")
    assert data["source"] == "sweep" and list(data["fronts"]["unladen"]) == ["IWM-SA"]
    assert len(data["fronts"]["unladen"]["IWM-SA"]["ids"]) == len(swept)
    assert data["history"] == {} and data["guidelines"] == []
    (out / "sweep_study.json").unlink()
    capsys.readouterr()
    assert run(["explore", str(out)]) == 2
    assert "sweep_study.json missing" in capsys.readouterr().err


def test_evpt_explore_refuses_a_folder_a_run_is_writing(explorer_run, tmp_path, capsys):
    from evpowertrain.files import folder_lock

    busy = copy_results(explorer_run, tmp_path / "busy")
    with folder_lock(busy, "evpt optimise"):
        assert run(["explore", str(busy)]) == 2
    assert "is in use by evpt optimise" in capsys.readouterr().err
    assert not (busy / EXPLORER_FILE).exists()
