"""The batch engine: energy balance, monotonicity in mass, feasibility, batch purity."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import evpowertrain as evpt
from evpowertrain import engine
from evpowertrain.evaluate import engine_inputs

TOPOLOGIES = [
    "SM-SA",
    "DM-DA",
    "IWM-SA",
    "IWM-DA",
    "none/central",
    "central/in-wheel",
    "in-wheel/central",
    "none/in-wheel",
]
LOSS_TERMS = [
    "kinetic_j",
    "potential_j",
    "rolling_j",
    "aero_j",
    "gearbox_j",
    "machine_j",
    "battery_j",
    "friction_j",
    "auxiliary_j",
]


@st.composite
def cycles(draw):
    """Random speed traces: uneven steps, bounded acceleration, random grade."""
    n = draw(st.integers(5, 60))
    dt = np.array(draw(st.lists(st.floats(0.2, 3.0), min_size=n, max_size=n)))
    acc = np.array(draw(st.lists(st.floats(-3.0, 3.0), min_size=n, max_size=n)))
    speed = [0.0]
    for a, h in zip(acc, dt, strict=True):
        speed.append(min(max(speed[-1] + a * h, 0.0), 38.0))
    grade = draw(st.lists(st.floats(-0.06, 0.06), min_size=n + 1, max_size=n + 1))
    time = np.concatenate([[0.0], np.cumsum(dt)])
    return evpt.make_cycle("random", time, np.array(speed), np.array(grade))


@st.composite
def designs(draw):
    topo = evpt.topology(draw(st.sampled_from(TOPOLOGIES)))
    sizes = []
    for drive in topo.axles:
        if drive == evpt.AxleDrive.NONE:
            sizes.append(None)
            continue
        ratio = draw(st.floats(5.0, 10.0)) if drive == evpt.AxleDrive.CENTRAL else 1.0
        sizes.append(evpt.AxleSize(draw(st.floats(40.0, 150.0)), ratio))
    return evpt.Design(
        topo, sizes[0], sizes[1], draw(st.integers(80, 110)), draw(st.floats(1.5, 3.0))
    )


def run(vehicle, design, cycle):
    inputs = engine_inputs(vehicle, evpt.DesignBatch.from_designs([design]))
    return engine.run_cycle(inputs, cycle)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(design=designs(), cycle=cycles(), aux=st.floats(0.0, 2000.0), payload=st.floats(0.0, 400.0))
def test_energy_drawn_from_cells_equals_every_loss_plus_stored_energy(
    leaf, design, cycle, aux, payload
):
    vehicle = leaf.with_changes(body={"auxiliary_power_w": aux, "payload_kg": payload})
    result = run(vehicle, design, cycle)
    assume(result.status[0] == engine.OK)
    terms = [result.column(c)[0] for c in LOSS_TERMS]
    cells = result.column("cells_j")[0]
    scale = abs(cells) + sum(abs(t) for t in terms)
    assert abs(cells - sum(terms)) <= 1e-6 * scale
    for name in LOSS_TERMS[2:]:  # every loss is a loss
        assert result.column(name)[0] >= 0.0, name
    # Kinetic term is the change of kinetic energy of the trace.
    mass = engine_inputs(vehicle, evpt.DesignBatch.from_designs([design])).mass_kg[0]
    ke = 0.5 * mass * (cycle.speed_mps[-1] ** 2 - cycle.speed_mps[0] ** 2)
    assert result.column("kinetic_j")[0] == pytest.approx(ke, rel=1e-9, abs=1e-6)


@settings(max_examples=40, deadline=None)
@given(
    design=designs(),
    extra=st.floats(1.0, 400.0),
    name=st.sampled_from(["cadc_urban", "nedc", "udds", "hwfet", "wltc3b", "cadc_rural"]),
)
def test_heavier_designs_never_use_less_energy(leaf, design, extra, name):
    cycle = evpt.load_cycle(name)
    light = run(leaf, design, cycle)
    heavy = run(leaf.with_changes(body={"payload_kg": extra}), design, cycle)
    assume(light.status[0] == engine.OK and heavy.status[0] == engine.OK)
    assert heavy.column("cells_j")[0] >= light.column("cells_j")[0]


def test_batch_results_do_not_depend_on_batch_company(leaf):
    batch = evpt.DesignBatch.from_designs(
        [
            evpt.default_design(leaf, "SM-SA"),
            evpt.default_design(leaf, "IWM-DA"),
            evpt.default_design(leaf, "DM-DA", front_kw=60, rear_kw=30, rear_ratio=6.5),
        ]
    )
    cycle = evpt.load_cycle("nedc")
    together = engine.run_cycle(engine_inputs(leaf, batch), cycle).values
    for i in range(len(batch)):
        alone = engine.run_cycle(engine_inputs(leaf, batch).subset([i]), cycle).values[0]
        np.testing.assert_array_equal(together[i], alone)


def test_undersized_machine_is_infeasible_with_reason_and_step(leaf):
    table = evpt.evaluate(leaf, evpt.default_design(leaf, "SM-SA", total_kw=20))
    row = table.iloc[0]
    assert not row.feasible
    assert "machine torque" in row.infeasible_reason and "t = " in row.infeasible_reason
    assert np.isnan(row.energy_kwh_per_100km)


def test_overspeed_is_infeasible(leaf):
    # Ratio 12 puts the machine at 150 km/h / 0.316 m * 12 = 1582 rad/s > 1099.6 rad/s.
    row = evpt.evaluate(leaf, evpt.default_design(leaf, "SM-SA", front_ratio=12.0)).iloc[0]
    assert not row.feasible and "machine speed" in row.infeasible_reason
    assert "cannot reach 100 km/h" not in row.infeasible_reason  # 100 km/h is 1055 rad/s


def test_tiny_battery_runs_out(leaf):
    row = evpt.evaluate(leaf, evpt.default_design(leaf, "SM-SA", cells_parallel=0.05)).iloc[0]
    assert not row.feasible
    assert "battery" in row.infeasible_reason


def test_trace_matches_batch_result(leaf):
    design = evpt.default_design(leaf, "DM-DA")
    sim = evpt.simulate(leaf, design, "cadc_urban")
    trace = sim.trace
    terminal = float((trace["battery_power_w"] * trace["dt_s"]).sum())
    assert terminal == pytest.approx(sim.energy_j["terminal_j"], rel=1e-12)
    assert trace["front_share"].between(0, 1).all()
    assert sim.summary["feasible"]
