"""Regeneration fading out towards standstill (`simulation.regen_full_speed_kmh`)."""

import numpy as np
import pytest

import evpowertrain as evpt
from evpowertrain.model import sizing
from evpowertrain.model.design import DesignBatch


def braking_wheel_energy_j(vehicle, design, cycle, below_mps, weight):
    """Independently of the engine: the sum over the cycle's braking steps slower than
    `below_mps` of weight(v) x |F v| dt, with F = M a + A + B v + C v^2 (flat cycles)."""
    batch = DesignBatch.from_designs([design])
    mass = float(sizing.vehicle_mass_kg(batch, vehicle)[0])
    a, b, c = (float(x[0]) for x in vehicle.body.road_load_coefficients(np.array([mass])))
    v, accel, dt, grade = cycle.steps()
    assert not grade.any()
    force = mass * accel + np.where(v > 0.0, a + b * v + c * v * v, 0.0)
    braking = (force < 0.0) & (v > 0.0) & (v < below_mps)
    return float(np.sum(np.where(braking, weight(v) * -force * v * dt, 0.0)))


def test_by_default_the_machines_take_nearly_all_the_braking(leaf):
    # The paper regenerates down to standstill: on the UDDS only the steps where the machine
    # would draw power to brake (it idles) or passes its generating envelope go to the
    # friction brakes, under 1 % of the braking energy at the wheels.
    design = evpt.default_design(leaf, "SM-SA")
    udds = evpt.load_cycle("udds")
    friction = evpt.simulate(leaf, design, udds, udds).energy_j["friction_j"]
    braking = braking_wheel_energy_j(leaf, design, udds, np.inf, lambda v: np.ones_like(v))
    assert leaf.simulation.regen_full_speed_kmh == 0.0
    assert 0.0 <= friction < 0.01 * braking


@pytest.mark.parametrize("full_kmh", [10.0, 30.0])
def test_below_the_full_speed_the_friction_brakes_take_one_minus_v_over_it(leaf, full_kmh):
    # Below V = full_kmh the machine takes v / V of the braking torque, so the friction brakes
    # take at least (1 - v / V) of the wheel's braking power at each such step, more only
    # where the machine would draw power to regenerate what is left (it then idles), and
    # never more than all of it.
    vehicle = leaf.with_changes(simulation={"regen_full_speed_kmh": full_kmh})
    design = evpt.default_design(vehicle, "SM-SA")
    udds = evpt.load_cycle("udds")
    full = full_kmh / 3.6
    friction = evpt.simulate(vehicle, design, udds, udds).energy_j["friction_j"]
    low = braking_wheel_energy_j(vehicle, design, udds, full, lambda v: 1.0 - v / full)
    high = braking_wheel_energy_j(vehicle, design, udds, full, lambda v: np.ones_like(v))
    assert 0.0 < low <= friction * (1 + 1e-9)
    assert friction <= high * (1 + 1e-9)
    # Fading out costs energy: the cells give more over the cycle.
    plain = evpt.simulate(leaf, design, udds, udds).energy_j["cells_j"]
    assert evpt.simulate(vehicle, design, udds, udds).energy_j["cells_j"] > plain


def test_a_negative_full_speed_is_refused(leaf):
    with pytest.raises(evpt.EvptError, match="simulation.regen_full_speed_kmh"):
        leaf.with_changes(simulation={"regen_full_speed_kmh": -1.0})
