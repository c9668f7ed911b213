"""Tyre adhesion (not in the paper): the closed-form traction limit against hand-worked values
and against a plain fixed-point iteration, the 0-100 km/h run against V / a_max, the cycle's
"adhesion" failures, the restricted torque split, capped regeneration, and the vehicle fields.

Hand-worked car: mu = 0.8, s_f = 0.6, h = 0.5 m, L = 2.5 m, so k = mu h / L = 0.16 and
g = 9.81 m/s^2. With no road load the adhesion-limited acceleration is
  front drive: a = mu g s_f / (1 + k)       = 7.848 x 0.6 / 1.16 = 4.0593103 m/s^2
  rear drive:  a = mu g (1 - s_f) / (1 - k) = 7.848 x 0.4 / 0.84 = 3.7371429 m/s^2
  both axles:  a = mu g                                           = 7.848 m/s^2
"""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_engine import designs

import evpowertrain as evpt
from evpowertrain import engine
from evpowertrain.errors import EvptError
from evpowertrain.evaluation import engine_inputs
from evpowertrain.model.adhesion import axle_normal_loads_n, traction_net_force_n
from evpowertrain.model.cycles import KMH_PER_MPS
from evpowertrain.model.vehicle import vehicle_from_dict

G = 9.81
HAND = {"friction_coefficient": 0.8, "front_static_load_share": 0.6, "cg_height_m": 0.5}
HAND_WHEELBASE_M = 2.5
# Driven axles of a topology, and a_max = (front, rear, both) of the hand-worked car.
DRIVEN = {"SM-SA": "front", "IWM-SA": "front", "none/central": "rear", "DM-DA": "both"}
HAND_ACCEL = {"front": 4.0593103, "rear": 3.7371429, "both": 7.848}


def a_max(axles, mu, share, h, wheelbase, g=G):
    """The adhesion limit of the driven axles with no road load, written out independently
    of the engine (module docstring)."""
    k = mu * h / wheelbase
    return {
        "front": mu * g * share / (1 + k),
        "rear": mu * g * (1 - share) / (1 - k),
        "both": mu * g,
    }[axles]


def hand_vehicle(leaf, **changes):
    return leaf.with_changes(
        adhesion={"enabled": True, **HAND, "wheelbase_m": HAND_WHEELBASE_M, **changes}
    )


def inputs_of(vehicle, design, **fields):
    return replace(engine_inputs(vehicle, evpt.DesignBatch.from_designs([design])), **fields)


def accel_s(inputs):
    time_s, status, _ = engine.accel_time(inputs)
    return float(time_s[0]), int(status[0])


# The closed form of the traction limit.


@pytest.mark.parametrize("axles", ["front", "rear", "both"])
def test_the_traction_limit_is_the_hand_worked_acceleration(axles):
    mass, huge = 1000.0, 1e7  # machines far above any grip
    front = huge if axles in ("front", "both") else 0.0
    rear = huge if axles in ("rear", "both") else 0.0
    x = traction_net_force_n(front + rear, front, rear, 0.0, mass * G, 0.8, 0.6, 0.5 / 2.5)
    assert x / mass == pytest.approx(HAND_ACCEL[axles], rel=1e-7)
    assert x / mass == pytest.approx(a_max(axles, 0.8, 0.6, 0.5, 2.5), rel=1e-14)


def test_a_weak_machine_is_its_own_limit():
    # 2000 N from the front machines, below its grip 0.8 x 9810 x 0.6 / 1.16 = 4059 N: the car
    # accelerates at (2000 - 300) / 1000 m/s^2 however well its tyres grip.
    x = traction_net_force_n(2000.0 - 300.0, 2000.0, 0.0, 300.0, 1000 * G, 0.8, 0.6, 0.2)
    assert x == 1700.0


def fixed_point_net_force(front, rear, resistance, mass, mu, share, transfer):
    """Reference: iterate m a = min(M_f, mu N_f(a)) + min(M_r, mu N_r(a)) - R to convergence
    (a contraction: the slope is at most mu h / L < 1)."""
    x = 0.0
    for _ in range(2000):
        load_f, load_r = axle_normal_loads_n.py_func(mass, G, 1.0, x / mass, share, transfer)
        new = (
            (min(front, mu * load_f) if front > 0 else 0.0)
            + (min(rear, mu * load_r) if rear > 0 else 0.0)
            - resistance
        )
        if abs(new - x) <= 1e-12 * max(1.0, abs(x)):
            return new
        x = new
    raise AssertionError("no convergence")


@settings(max_examples=300, deadline=None)
@given(
    front=st.one_of(st.just(0.0), st.floats(1.0, 30_000.0)),
    rear=st.one_of(st.just(0.0), st.floats(1.0, 30_000.0)),
    resistance=st.floats(0.0, 1500.0),
    mass=st.floats(800.0, 3000.0),
    mu=st.floats(0.1, 1.2),
    share=st.floats(0.4, 0.6),
    h=st.floats(0.3, 0.7),
    wheelbase=st.floats(2.2, 3.2),
)
def test_the_closed_form_is_the_fixed_point_of_the_implicit_equation(
    front, rear, resistance, mass, mu, share, h, wheelbase
):
    transfer = h / wheelbase
    closed = traction_net_force_n(
        front + rear - resistance, front, rear, resistance, mass * G, mu, share, transfer
    )
    reference = fixed_point_net_force(front, rear, resistance, mass, mu, share, transfer)
    assert closed == pytest.approx(reference, rel=1e-9, abs=1e-6)


# The 0-100 km/h run.


@pytest.mark.parametrize("topo", sorted(DRIVEN))
def test_a_huge_machine_reaches_100_kmh_in_v_over_a_max(leaf, topo):
    # 1 MW: the machines exceed the grip at every speed up to 100 km/h, so with no road load
    # the acceleration is a_max throughout and the trapezoid rule is exact: T = V / a_max.
    vehicle = hand_vehicle(leaf)
    design = evpt.default_design(vehicle, topo, total_kw=1000.0)
    inputs = inputs_of(
        vehicle, design, road_load_a_n=np.array([0.0]), road_load_c_n_per_mps2=np.array([0.0])
    )
    time_s, status = accel_s(inputs)
    assert status == engine.OK
    target = 100.0 / KMH_PER_MPS
    assert time_s == pytest.approx(target / HAND_ACCEL[DRIVEN[topo]], rel=1e-7)


@pytest.mark.parametrize("topo", sorted(DRIVEN))
def test_road_load_makes_the_run_a_little_longer_within_exact_bounds(leaf, topo):
    # With rolling and air resistance R(v), m a(v) = (lines of traction_net_force_n) falls
    # with v, so 1 / a(v) lies between 1 / a(0) and 1 / a(V) and so does the trapezoid
    # average: V / a(0) <= T <= V / a(V), exactly (1e-12: rounding of 400 sums). Both
    # bounds are above the no-load V / a_max, and for the LEAF's road load less than 10 %.
    vehicle = hand_vehicle(leaf)
    inputs = inputs_of(vehicle, evpt.default_design(vehicle, topo, total_kw=1000.0))
    time_s, status = accel_s(inputs)
    assert status == engine.OK
    mass, target = float(inputs.mass_kg[0]), 100.0 / KMH_PER_MPS
    crr = float(inputs.road_load_a_n[0]) / (mass * G)
    cda = float(inputs.road_load_c_n_per_mps2[0]) / (0.5 * 1.2)
    k = 0.8 * 0.5 / 2.5
    slope = {"front": 1 + k, "rear": 1 - k, "both": 1.0}[DRIVEN[topo]]
    limit = a_max(DRIVEN[topo], 0.8, 0.6, 0.5, 2.5)

    def accel(v):
        resistance = mass * G * crr + 0.5 * 1.2 * cda * v * v
        return limit - resistance / mass / slope

    no_load = target / limit
    assert target / accel(0.0) * (1 - 1e-12) <= time_s <= target / accel(target) * (1 + 1e-12)
    assert no_load < target / accel(0.0)
    assert time_s < 1.1 * no_load


TOPOLOGIES = ["SM-SA", "DM-DA", "IWM-SA", "IWM-DA", "none/central"]


@st.composite
def adhesion_cases(draw):
    design = draw(designs(TOPOLOGIES, machine_kw=(20.0, 400.0)))
    # mu h / L <= 1.2 x 0.7 / 2.2 = 0.38 < the lighter axle's share (>= 0.4): all valid.
    adhesion = {
        "enabled": True,
        "friction_coefficient": draw(st.floats(0.3, 1.2)),
        "front_static_load_share": draw(st.floats(0.4, 0.6)),
        "cg_height_m": draw(st.floats(0.35, 0.7)),
        "wheelbase_m": draw(st.floats(2.2, 3.2)),
    }
    return design, adhesion


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=adhesion_cases())
def test_no_design_beats_the_adhesion_limit_of_its_driven_axles(leaf, case):
    design, adhesion = case
    vehicle = leaf.with_changes(adhesion=adhesion)
    on = engine_inputs(vehicle, evpt.DesignBatch.from_designs([design]))
    off = replace(on, adhesion_limited=np.array([False]))
    t_on, status_on = accel_s(on)
    t_off, _ = accel_s(off)
    topo = design.topology
    axles = {
        (True, False): "front",
        (False, True): "rear",
        (True, True): "both",
    }[(topo.front != evpt.AxleDrive.NONE, topo.rear != evpt.AxleDrive.NONE)]
    limit = a_max(
        axles,
        adhesion["friction_coefficient"],
        adhesion["front_static_load_share"],
        adhesion["cg_height_m"],
        adhesion["wheelbase_m"],
        on.gravity,
    )
    assert t_on >= on.accel_target_mps / limit * (1 - 1e-12)
    assert t_on >= t_off  # exactly: adhesion never adds force
    if status_on != engine.OK:
        assert math.isinf(t_on)


def test_adhesion_the_tyres_cannot_give_beyond_the_road_load_is_its_own_status(leaf):
    # mu = 0.005: the front tyres transmit at most 0.005 x m g x 0.56 < the rolling
    # resistance 0.01 m g, though the machines could move the car.
    vehicle = leaf.with_changes(adhesion={"enabled": True, "friction_coefficient": 0.005})
    design = evpt.default_design(vehicle, "SM-SA")
    time_s, status = accel_s(inputs_of(vehicle, design))
    assert status == engine.ADHESION and math.isinf(time_s)
    reason = evpt.evaluate(vehicle, design).iloc[0].infeasible_reason
    assert "cannot reach 100 km/h: the force the tyres transmit (adhesion)" in reason


# Cycle following.


def first_step_beyond_front_grip(vehicle, inputs, cycle):
    """Independently of the engine: the first step of `cycle` whose tractive force exceeds mu
    times the front axle's load, and that force and limit (N). Flat cycles only."""
    v_mean, accel, _, grade = cycle.steps()
    assert not grade.any()
    a = vehicle.adhesion
    mass = float(inputs.mass_kg[0])
    crr = float(inputs.road_load_a_n[0]) / (mass * G)
    cda = float(inputs.road_load_c_n_per_mps2[0]) / (0.5 * 1.2)
    rolling = np.where(v_mean > 0.0, mass * G * crr, 0.0)
    force = mass * accel + rolling + 0.5 * 1.2 * cda * v_mean**2
    load = mass * G * a.front_static_load_share - mass * accel * a.cg_height_m / a.wheelbase_m
    grip = a.friction_coefficient * load
    k = int(np.flatnonzero(force > grip * (1 + 1e-9))[0])
    return k, force[k], grip[k]


def test_a_front_axle_that_cannot_transmit_a_step_is_infeasible_there(leaf):
    # mu = 0.1 (ice): the LEAF's own 80 kW machine could follow the CADC, its tyres cannot.
    vehicle = leaf.with_changes(adhesion={"enabled": True, "friction_coefficient": 0.1})
    design = evpt.default_design(vehicle, "SM-SA")
    cycle = evpt.load_cycle("cadc")
    inputs = inputs_of(vehicle, design)
    run = engine.run_cycle(inputs, cycle)
    assert run.status[0] == engine.ADHESION
    k, force, grip = first_step_beyond_front_grip(vehicle, inputs, cycle)
    assert run.fail_step[0] == k
    assert run.column("fail_value")[0] == pytest.approx(force, rel=1e-9)
    assert run.column("fail_limit")[0] == pytest.approx(grip, rel=1e-9)
    assert run.column("violation")[0] >= force / grip - 1 > 0
    row = evpt.evaluate(vehicle, design).iloc[0]
    assert not row.feasible
    t0, t1 = cycle.time_s[k], cycle.time_s[k + 1]
    assert f"tractive force {force:.0f} N needed, above the {grip:.0f} N" in row.infeasible_reason
    assert "can transmit (tyre adhesion)" in row.infeasible_reason
    assert f"t = {t0:g}-{t1:g} s" in row.infeasible_reason
    trace = evpt.simulate(vehicle, design, cycle).trace
    assert trace["status"].iloc[k] == "adhesion" and (trace["status"].iloc[:k] == "ok").all()
    # Off, the same design follows the cycle.
    assert evpt.evaluate(leaf, design).iloc[0].feasible


def sprint(accel_mps2, brake_mps2=2.0):
    """0 to 14 m/s at `accel_mps2`, cruise 5 s, back to rest at `brake_mps2` (flat)."""
    top = 14.0
    t_up, t_down = top / accel_mps2, top / brake_mps2
    time = np.array([0.0, t_up, t_up + 5.0, t_up + 5.0 + t_down])
    return evpt.make_cycle("sprint", time, np.array([0.0, top, top, 0.0]))


def test_rear_drive_spins_its_wheels_on_a_steep_launch_where_two_axles_do_not(leaf):
    # The LEAF's k = 0.8 x 0.53 / 2.7 = 0.157: the rear axle transmits m a + R only while
    # a (1 - k) <= mu g (1 - s_f) - R / m, a little under 0.8 x 9.81 x 0.44 / 0.843 = 4.10
    # m/s^2. At 4.5 m/s^2 a 300 kW rear drive spins its wheels; both axles (up to mu g =
    # 7.85 m/s^2) do not.
    vehicle = leaf.with_changes(adhesion={"enabled": True})
    cycle = sprint(4.5)
    rear = evpt.default_design(vehicle, "none/central", total_kw=300.0)
    run = engine.run_cycle(inputs_of(vehicle, rear), cycle)
    assert run.status[0] == engine.ADHESION and run.fail_step[0] == 0
    assert run.column("fail_value")[0] > run.column("fail_limit")[0]
    assert engine.run_cycle(inputs_of(leaf, rear), cycle).status[0] == engine.OK
    both = evpt.default_design(vehicle, "DM-DA", total_kw=300.0)
    assert engine.run_cycle(inputs_of(vehicle, both), cycle).status[0] == engine.OK
    # At 3.5 m/s^2 the rear drive follows the launch.
    assert engine.run_cycle(inputs_of(vehicle, rear), sprint(3.5)).status[0] == engine.OK


@pytest.mark.parametrize(("topo", "cycle"), [("SM-SA", "cadc"), ("none/central", "sprint")])
def test_a_small_machine_stays_a_torque_failure(leaf, topo, cycle):
    # 20 kW: the machine gives less than the tyres transmit, so it is the limit that binds,
    # reported as without adhesion, on the CADC and on a launch (4.5 m/s^2) beyond the rear
    # tyres' grip as well.
    vehicle = leaf.with_changes(adhesion={"enabled": True})
    design = evpt.default_design(vehicle, topo, total_kw=20.0)
    cycle = sprint(4.5) if cycle == "sprint" else evpt.load_cycle(cycle)
    on = engine.run_cycle(inputs_of(vehicle, design), cycle)
    off = engine.run_cycle(inputs_of(leaf, design), cycle)
    assert on.status[0] == off.status[0] == engine.TORQUE
    assert on.fail_step[0] == off.fail_step[0]
    for column in ("fail_value", "fail_limit"):
        assert on.column(column)[0] == off.column(column)[0]


def test_two_axles_split_within_both_axles_grip(leaf):
    # DM-DA with a strong front (150 kW) and a weak rear (40 kW) launching at 5 m/s^2: the
    # cheapest split of eq. (20) alone puts more on the front than its tyres carry; with
    # adhesion the split keeps each axle within its grip and the design still follows.
    vehicle = leaf.with_changes(adhesion={"enabled": True})
    design = evpt.default_design(vehicle, "DM-DA", front_kw=150.0, rear_kw=40.0)
    cycle = sprint(5.0)
    batch = evpt.DesignBatch.from_designs([design])
    on_trace, on = engine.trace_cycle(engine_inputs(vehicle, batch), 0, cycle)
    off_trace, off = engine.trace_cycle(engine_inputs(leaf, batch), 0, cycle)
    assert on.status[0] == off.status[0] == engine.OK
    inputs = engine_inputs(vehicle, batch)
    mass, a = float(inputs.mass_kg[0]), cycle.steps()[1][0]
    ad = vehicle.adhesion
    load_f = mass * G * ad.front_static_load_share - mass * a * ad.cg_height_m / ad.wheelbase_m
    grip_f = ad.friction_coefficient * load_f * float(inputs.wheel_radius_m[0])
    column = engine.TRACE_COLUMNS.index
    torque, share = on_trace[0, column("wheel_torque_nm")], on_trace[0, column("front_share")]
    assert off_trace[0, column("front_share")] * torque > 1.01 * grip_f
    assert share * torque <= grip_f * (1 + 1e-9)
    # A rear axle too weak for what the front cannot take: no split works, and the tyres are
    # what binds (the machines alone could give it).
    weak = evpt.default_design(vehicle, "DM-DA", front_kw=150.0, rear_kw=10.0)
    run = engine.run_cycle(inputs_of(vehicle, weak), cycle)
    assert run.status[0] == engine.ADHESION and run.fail_step[0] == 0
    assert engine.run_cycle(inputs_of(leaf, weak), cycle).status[0] == engine.OK


def test_regeneration_is_capped_by_the_grip_and_never_fails(leaf):
    # A rear-drive car braking at 7 m/s^2: the rear axle unloads, 0.8 x (m g x 0.44 - m x 7
    # x 0.53 / 2.7) = 0.8 m (4.32 - 1.37) N, far below the 7 m N the stop needs; its machine
    # regenerates at most that, the friction brakes take the rest, and the design follows.
    vehicle = leaf.with_changes(adhesion={"enabled": True})
    design = evpt.default_design(vehicle, "none/central", total_kw=300.0)
    cycle = sprint(2.0, brake_mps2=7.0)
    batch = evpt.DesignBatch.from_designs([design])
    inputs = engine_inputs(vehicle, batch)
    on_trace, on = engine.trace_cycle(inputs, 0, cycle)
    _, off = engine.trace_cycle(engine_inputs(leaf, batch), 0, cycle)
    assert on.status[0] == off.status[0] == engine.OK
    assert on.column("friction_j")[0] > off.column("friction_j")[0]
    assert on.column("cells_j")[0] > off.column("cells_j")[0]
    brake = cycle.time_s.size - 2  # the braking step
    mass, r = float(inputs.mass_kg[0]), float(inputs.wheel_radius_m[0])
    ad = vehicle.adhesion
    load_r = mass * G * (1 - ad.front_static_load_share) + mass * -7.0 * (
        ad.cg_height_m / ad.wheelbase_m
    )
    column = engine.TRACE_COLUMNS.index
    regen_w = (
        -on_trace[brake, column("rear_machine_torque_nm")]
        * on_trace[brake, column("rear_machine_speed_rad_s")]
    )
    wheel_speed = on_trace[brake, column("rear_machine_speed_rad_s")] / design.rear.gear_ratio
    grip_power = ad.friction_coefficient * load_r * r * wheel_speed
    assert 0 < regen_w <= grip_power * (1 + 1e-9)


@pytest.mark.parametrize("topo", ["SM-SA", "DM-DA", "none/central", "IWM-DA"])
def test_grip_that_never_binds_changes_no_cycle_number(leaf, topo):
    # On the NEDC no LEAF-sized design comes near mu = 2's grip: the on path gives the very
    # numbers of the off path, bit for bit.
    vehicle = leaf.with_changes(adhesion={"enabled": True, "friction_coefficient": 2.0})
    design = evpt.default_design(vehicle, topo)
    cycle = evpt.load_cycle("nedc")
    on = engine.run_cycle(inputs_of(vehicle, design), cycle)
    off = engine.run_cycle(inputs_of(leaf, design), cycle)
    np.testing.assert_array_equal(on.values, off.values)


# The vehicle's [adhesion] section.


def test_the_leaf_has_adhesion_off_and_a_study_can_switch_it_on(leaf):
    assert leaf.adhesion.enabled is False
    on = leaf.with_changes(adhesion={"enabled": True})
    assert on.adhesion.enabled is True
    assert on.adhesion.model_copy(update={"enabled": False}) == leaf.adhesion
    assert on.body == leaf.body


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"enabled": "maybe"}, "adhesion.enabled = 'maybe' is not allowed"),
        ({"friction_coefficient": 0.0}, "adhesion.friction_coefficient = 0 is not allowed: "),
        ({"friction_coefficient": 2.5}, "tyre-road peak friction must be in (0, 2]"),
        ({"front_static_load_share": 1.0}, "adhesion.front_static_load_share = 1 is not"),
        ({"front_static_load_share": -0.1}, "static share of the weight must be in (0, 1)"),
        ({"cg_height_m": 0.0}, "adhesion.cg_height_m = 0 is not allowed: a centre of"),
        ({"cg_height_m": 4.0}, "gravity height (m) must be in (0, 3]"),
        ({"wheelbase_m": 0.3}, "adhesion.wheelbase_m = 0.3 is not allowed: a wheelbase (m)"),
        ({"wheelbase_m": 25.0}, "must be in (0.5, 20]"),
        ({"cg_height_m": 1.5}, "friction_coefficient x cg_height_m / wheelbase_m = 0.444"),
        ({"grip": 1.0}, "key 'adhesion.grip' is not recognised"),
    ],
)
def test_bad_adhesion_values_are_one_line_errors(leaf, change, needle):
    with pytest.raises(EvptError) as info:
        leaf.with_changes(adhesion=change)
    message = str(info.value)
    assert needle in message and "\n" not in message


def test_adhesion_on_needs_every_value(leaf):
    data = leaf.model_dump()
    data["adhesion"] = {"enabled": True, "friction_coefficient": 0.8}
    with pytest.raises(EvptError) as info:
        vehicle_from_dict(data)
    assert str(info.value) == (
        "vehicle: adhesion.enabled = true is not allowed without front_static_load_share, "
        "cg_height_m, wheelbase_m: give all four"
    )
