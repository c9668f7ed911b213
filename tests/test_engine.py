"""The batch engine: energy balance, monotonicity in mass, feasibility, batch purity."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import evpowertrain as evpt
from evpowertrain import engine
from evpowertrain.evaluation import engine_inputs
from evpowertrain.model.motor_map import envelope_torque_nm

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
    assume(max(speed) > 0.0)  # a cycle must move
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
    # 96 x 0.3 cells of 33.1 Ah hold 3.5 kWh (10-90 %: less), where the CADC takes 8.5 kWh;
    # the pack resistance 96 x 1.6 mOhm / 0.3 = 0.51 Ohm still gives the power.
    row = evpt.evaluate(leaf, evpt.default_design(leaf, "SM-SA", cells_parallel=0.3)).iloc[0]
    assert not row.feasible
    assert "battery empty" in row.infeasible_reason


def test_power_the_pack_cannot_deliver_is_infeasible_at_that_step(leaf):
    # 12 cells in series, 1 in parallel: OCV about 47 V, R = 12 x 1.6 mOhm = 19.2 mOhm, so at
    # most V^2 / 4R = 47^2 / 0.0768 = 29 kW (eq. 13 has no real root above it), while the
    # 80 kW machine wants more at the first hard acceleration, long before 0.4 kWh is used.
    design = evpt.default_design(leaf, "SM-SA", cells_series=12, cells_parallel=1)
    run_ = run(leaf, design, evpt.load_cycle("cadc"))
    assert run_.status[0] == engine.BATTERY_POWER
    row = evpt.evaluate(leaf, design).iloc[0]
    assert "eq. 13 has no real root" in row.infeasible_reason
    assert 25_000 < run_.column("fail_limit")[0] < 32_000


def test_trace_and_batch_give_the_same_numbers(leaf):
    batch = evpt.DesignBatch.from_designs(
        [
            evpt.default_design(leaf, "SM-SA"),
            evpt.default_design(leaf, "DM-DA", front_kw=60, rear_kw=20, rear_ratio=6.0),
            evpt.default_design(leaf, "central/in-wheel", front_kw=40, rear_kw=20),
        ]
    )
    cycle = evpt.load_cycle("wltc3b")
    inputs = engine_inputs(leaf, batch)
    together = engine.run_cycle(inputs, cycle)
    for i in range(len(batch)):
        raw, traced = engine.trace_cycle(inputs, i, cycle)
        np.testing.assert_allclose(traced.values[0], together.values[i], rtol=1e-12, atol=1e-9)
        power = raw[:, engine.TRACE_COLUMNS.index("battery_power_w")]
        assert float((power * np.diff(cycle.time_s)).sum()) == pytest.approx(
            together.column("terminal_j")[i], rel=1e-12
        )


def test_eq21_braking_split_follows_the_ratings_in_the_engine(leaf):
    # DM-DA with 60 kW front and 20 kW rear: braking torque at the wheels splits 0.75 / 0.25
    # wherever neither axle's machines are at their generating limit (no friction braking).
    design = evpt.default_design(leaf, "DM-DA", front_kw=60, rear_kw=20)
    trace = evpt.simulate(leaf, design, "nedc").trace
    braking = trace[
        (trace["wheel_torque_nm"] < -50)
        & (trace["front_friction_brake_w"] == 0)
        & (trace["rear_friction_brake_w"] == 0)
    ]
    assert len(braking) > 20
    ratio, eta = leaf.case_study.gear_ratio, leaf.gearbox.efficiency
    front_wheel = braking["front_machine_torque_nm"] * ratio / eta  # inverse of eq. (5), braking
    np.testing.assert_allclose(front_wheel / braking["wheel_torque_nm"], 0.75, rtol=1e-9)
    assert (braking["front_share"] == 0.75).all()


def test_braking_front_bias_overrides_eq21_when_the_rear_is_larger(leaf):
    # 20 kW front, 60 kW rear: eq. (21) gives the front 0.25 of the braking torque; with the
    # front bias of a braking-stability rule (0.5) the front takes half.
    design = evpt.default_design(leaf, "DM-DA", front_kw=20, rear_kw=60)
    printed = evpt.simulate(leaf, design, "nedc").trace
    biased = evpt.simulate(
        leaf.with_changes(simulation={"brake_min_front_share": 0.5}), design, "nedc"
    ).trace
    braking = printed["wheel_torque_nm"] < 0
    assert (printed.loc[braking, "front_share"] == 0.25).all()
    assert (biased.loc[braking, "front_share"] == 0.5).all()


def test_regeneration_beyond_the_generating_envelope_goes_to_friction(leaf):
    # A 20 kW SM-SA machine cannot take the NEDC's hardest braking: the rest is friction, and
    # the machine sits on its generating envelope there.
    design = evpt.default_design(leaf, "SM-SA", total_kw=20)
    trace = evpt.simulate(leaf, design, "nedc").trace
    clipped = trace[trace["front_friction_brake_w"] > 1.0]
    assert len(clipped) > 0
    m = leaf.central_map
    peak = m.peak_torque_nm * 20.0 / m.rated_power_kw
    for _, step in clipped.iterrows():
        limit = envelope_torque_nm(
            m.envelope_generating, step["front_machine_speed_rad_s"], peak, m.max_speed_rad_s
        )
        assert step["front_machine_torque_nm"] in (pytest.approx(limit, rel=1e-6), 0.0)


def test_trace_summary_and_energy_balance(leaf):
    design = evpt.default_design(leaf, "DM-DA")
    sim = evpt.simulate(leaf, design, "cadc_urban")
    trace = sim.trace
    assert trace["front_share"].between(0, 1).all()
    assert trace["front_machine_efficiency"].between(0, 1).all()
    assert (trace["status"] == "ok").all()
    assert sim.summary["feasible"]
    with pytest.raises(evpt.EvptError, match="one design"):
        evpt.simulate(leaf, evpt.DesignBatch.from_designs([design, design]))
