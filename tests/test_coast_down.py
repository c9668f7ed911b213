"""Road load as a coast-down curve F = A + B v + C v^2, and energy from the wall."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import evpowertrain as evpt
from evpowertrain.errors import EvptError
from evpowertrain.model import sizing
from evpowertrain.model.design import DesignBatch
from evpowertrain.model.road_load import road_load_curve_n, road_load_n

G = 9.81


def coast_down_twin(vehicle, mass_kg):
    """`vehicle` with its road load given as the coast-down curve it has at `mass_kg`:
    A = M g C_r, B = 0, C = rho C_d A / 2."""
    body = vehicle.body
    curve = {
        "a_n": mass_kg * body.gravity_m_s2 * body.rolling_resistance,
        "b_n_per_mps": 0.0,
        "c_n_per_mps2": 0.5 * body.air_density_kg_m3 * body.drag_coefficient * body.frontal_area_m2,
    }
    none = {"rolling_resistance": None, "drag_coefficient": None, "frontal_area_m2": None}
    return vehicle.with_changes(body={**none, "coast_down": curve})


def test_the_curve_by_hand():
    # A = 130 N, B = 2 N s/m, C = 0.4 N s^2/m^2 at 20 m/s on the flat:
    # rolling 130 + 2 x 20 = 170 N, aero 0.4 x 400 = 160 N, no climb.
    assert road_load_curve_n(1500.0, 20.0, 1.0, 0.0, 130.0, 2.0, 0.4, G) == pytest.approx(
        (170.0, 160.0, 0.0)
    )
    # On a 3-4-5 slope (cos 0.8, sin 0.6): rolling 130 x 0.8 + 40 = 144 N, climb
    # 1500 x 9.81 x 0.6 = 8829 N; at rest there is no rolling term, the slope still pulls.
    assert road_load_curve_n(1500.0, 20.0, 0.8, 0.6, 130.0, 2.0, 0.4, G) == pytest.approx(
        (144.0, 160.0, 8829.0)
    )
    assert road_load_curve_n(1500.0, 0.0, 0.8, 0.6, 130.0, 2.0, 0.4, G) == pytest.approx(
        (0.0, 0.0, 8829.0)
    )


def test_the_papers_form_is_the_curve_with_a_m_g_crr_and_c_half_rho_cda():
    # eq. (3) at 1500 kg, C_r 0.01, C_d A 0.6: A = 147.15 N, C = 0.36; at 20 m/s 147.15 and 144.
    assert road_load_n(1500.0, 20.0, 0.0, 0.01, 0.6, 1.2, G) == pytest.approx(
        road_load_curve_n(1500.0, 20.0, 1.0, 0.0, 147.15, 0.0, 0.36, G)
    )


@settings(max_examples=12, deadline=None)
@given(
    topo=st.sampled_from(sorted(evpt.PRESETS)),
    crr=st.floats(0.005, 0.02),
    cda=st.floats(0.4, 1.2),
    kw=st.floats(60.0, 200.0),
    grade=st.floats(-0.06, 0.06),
)
def test_a_coast_down_vehicle_with_the_same_curve_uses_the_same_energy(
    leaf, topo, crr, cda, kw, grade
):
    vehicle = leaf.with_changes(
        body={"rolling_resistance": crr, "drag_coefficient": cda / 2.0, "frontal_area_m2": 2.0}
    )
    batch = DesignBatch.from_designs([evpt.default_design(vehicle, topo, total_kw=kw)])
    mass = float(sizing.vehicle_mass_kg(batch, vehicle)[0])
    twin = coast_down_twin(vehicle, mass)
    udds = evpt.load_cycle("udds")
    hilly = evpt.make_cycle(
        "hilly udds", udds.time_s, udds.speed_mps, np.full(udds.time_s.shape, grade)
    )
    for cycle in (udds, hilly):
        paper = evpt.evaluate(vehicle, batch, cycle, cycle).iloc[0]
        curve = evpt.evaluate(twin, batch, cycle, cycle).iloc[0]
        assert paper["feasible"] == curve["feasible"]
        for column in ("energy_kwh_per_100km", "energy_terminal_kwh_per_100km"):
            assert curve[column] == pytest.approx(paper[column], rel=1e-9, nan_ok=True)
    assert evpt.evaluate(twin, batch)["accel_0_100_s"].iloc[0] == pytest.approx(
        evpt.evaluate(vehicle, batch)["accel_0_100_s"].iloc[0], rel=1e-9
    )


def test_the_linear_term_costs_b_v_squared_over_the_cycle(leaf):
    # B = 5 N s/m adds B v at every moving step: energy B sum(v^2 dt) at the wheels. The
    # battery pays more than that (driveline losses), and the rolling column holds exactly it.
    batch = DesignBatch.from_designs([evpt.default_design(leaf, "SM-SA")])
    mass = float(sizing.vehicle_mass_kg(batch, leaf)[0])
    base = coast_down_twin(leaf, mass)
    curve = base.body.coast_down.model_dump()
    more = base.with_changes(body={"coast_down": {**curve, "b_n_per_mps": 5.0}})
    udds = evpt.load_cycle("udds")
    v, _, dt, _ = udds.steps()
    extra_j = 5.0 * float(np.sum(np.where(v > 0.0, v * v * dt, 0.0)))
    design = evpt.default_design(leaf, "SM-SA")
    low = evpt.simulate(base, design, udds, udds).energy_j
    high = evpt.simulate(more, design, udds, udds).energy_j
    assert high["rolling_j"] - low["rolling_j"] == pytest.approx(extra_j, rel=1e-9)
    assert high["cells_j"] - low["cells_j"] > extra_j


def test_wall_energy_is_the_cells_energy_over_the_charging_efficiency(leaf):
    batch = DesignBatch.from_designs([evpt.default_design(leaf, "SM-SA")])
    row = evpt.evaluate(leaf, batch, "udds", "udds").iloc[0]
    assert leaf.charging.efficiency == 0.84
    assert row["wall_energy_kwh_per_100km"] == pytest.approx(row["energy_kwh_per_100km"] / 0.84)
    assert row["wall_energy_kwh_per_100km"] > row["energy_kwh_per_100km"]


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        (
            {"coast_down": {"a_n": 100.0, "b_n_per_mps": 0.0, "c_n_per_mps2": 0.4}},
            "body.coast_down is not allowed together with rolling_resistance, "
            "drag_coefficient, frontal_area_m2",
        ),
        ({"drag_coefficient": None}, "body.drag_coefficient is missing"),
        (
            {
                "rolling_resistance": None,
                "drag_coefficient": None,
                "frontal_area_m2": None,
                "coast_down": {"a_n": 100.0, "b_n_per_mps": -30.0, "c_n_per_mps2": 0.4},
            },
            "b_n_per_mps = -30 is not allowed",
        ),
        (
            {
                "rolling_resistance": None,
                "drag_coefficient": None,
                "frontal_area_m2": None,
                "coast_down": {"a_n": 100.0, "c_n_per_mps2": 0.4},
            },
            "body.coast_down.b_n_per_mps' is missing",
        ),
    ],
)
def test_the_road_load_is_given_exactly_one_way(leaf, body, needle):
    with pytest.raises(EvptError) as err:
        leaf.with_changes(body=body)
    assert needle in str(err.value)
    assert "\n" not in str(err.value)


def test_a_vehicle_file_with_both_forms_is_one_line_and_exit_2(tmp_path, capsys):
    from importlib import resources

    from evpowertrain.cli import run

    text = (resources.files("evpowertrain") / "data" / "leaf_baseline.toml").read_text()
    text = text.replace(
        "[gearbox]",
        "[body.coast_down]\na_n = 150.0\nb_n_per_mps = 0.0\nc_n_per_mps2 = 0.42\n\n[gearbox]",
    )
    path = tmp_path / "both.toml"
    path.write_text(text)
    status = run(["simulate", str(path)])  # the console script's path
    out, err = capsys.readouterr()
    assert status == 2, (out, err)
    assert out == "" and len(err.strip().splitlines()) == 1, err
    assert "body.coast_down is not allowed together with rolling_resistance" in err
