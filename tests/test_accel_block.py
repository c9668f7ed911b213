"""The block kernel of the 0-100 km/h run against the per-design reference (accel.py): random
designs of every topology, alone and mixed, with adhesion on and off and with designs that fail
every way, over batch sizes around the block size; and its inner loop in vector instructions."""

import subprocess
import sys
import zlib
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import evpowertrain as evpt
from evpowertrain import engine
from evpowertrain.engine import codegen
from evpowertrain.engine.accel_block import accel_block
from evpowertrain.engine.lanes import LANES as BLOCK
from evpowertrain.engine.records import accel_outputs, pack
from evpowertrain.errors import EvptError
from evpowertrain.evaluation import engine_inputs

PRESETS = ("SM-SA", "DM-DA", "IWM-SA", "IWM-DA")
SIZES = (1, 7, 63, 64, 65, 1000, BLOCK - 1, BLOCK, BLOCK + 1)


def random_batch(vehicle, presets, n, rng):
    """n designs, each of a preset drawn from `presets`, total 50-120 kW spread around the
    case study (as benchmarks/throughput.py's `design_batch`)."""
    chosen = rng.choice(presets, n)
    drive, kw, ratio = np.zeros((n, 2), np.int64), np.zeros((n, 2)), np.ones((n, 2))
    total = rng.uniform(50.0, 120.0, n)
    share = rng.uniform(0.3, 0.7, n)
    for d, name in enumerate(chosen):
        topo = evpt.topology(str(name))
        both = topo.front != evpt.AxleDrive.NONE and topo.rear != evpt.AxleDrive.NONE
        front = share[d] if both else float(topo.front != evpt.AxleDrive.NONE)
        for a, (axle, part) in enumerate(((topo.front, front), (topo.rear, 1.0 - front))):
            drive[d, a] = axle
            if axle != evpt.AxleDrive.NONE:
                kw[d, a] = total[d] * part / axle.machines
            if axle == evpt.AxleDrive.CENTRAL:
                ratio[d, a] = rng.uniform(6.0, 9.5)
    batch = evpt.DesignBatch(
        drive,
        kw,
        ratio,
        np.full(n, float(vehicle.case_study.cells_series)),
        rng.uniform(1.5, 3.0, n),
        tuple(str(c) for c in chosen),
    )
    return engine_inputs(vehicle, batch)


def hostile(inputs, rng, adhesion):
    """`inputs` with some designs made to fail: speed limits below 100 km/h (SPEED), a road
    load above the machines' force (TORQUE), slippery tyres (ADHESION); adhesion on for
    every design, none, or a random mix ("mixed")."""
    n = len(inputs)
    slow = rng.random(n) < 0.15
    heavy = rng.random(n) < 0.1
    cut = np.where(slow, rng.uniform(0.3, 1.0, n), 1.0)[:, None]
    on = {True: np.ones(n, bool), False: np.zeros(n, bool)}.get(adhesion, rng.random(n) < 0.5)
    return replace(
        inputs,
        max_speed_rad_s=inputs.max_speed_rad_s * cut,
        road_load_a_n=inputs.road_load_a_n * np.where(heavy, rng.uniform(1.0, 80.0, n), 1.0),
        adhesion_limited=on,
        friction_coefficient=rng.uniform(0.05, 1.1, n),
        front_static_load_share=rng.uniform(0.4, 0.65, n),
        cg_height_m=rng.uniform(0.4, 0.7, n),
        wheelbase_m=np.full(n, 2.7),
    )


def assert_same(inputs):
    time_r, status_r, reached_r = engine.accel_time(inputs, kernel="reference")
    time_b, status_b, reached_b = engine.accel_time(inputs, kernel="block")
    np.testing.assert_array_equal(status_b, status_r)
    # The same operations in the same order: the same numbers, to the bit.
    np.testing.assert_array_equal(time_b, time_r)
    np.testing.assert_array_equal(reached_b, reached_r)
    return status_r


@pytest.mark.parametrize("preset", [*PRESETS, PRESETS])
@pytest.mark.parametrize("adhesion", [False, True, "mixed"])
def test_block_kernel_matches_the_reference(leaf, preset, adhesion):
    presets = [preset] if isinstance(preset, str) else list(preset)
    rng = np.random.default_rng(zlib.crc32(f"{preset}{adhesion}".encode()))
    seen = set()
    for n in SIZES:
        inputs = hostile(random_batch(leaf, presets, n, rng), rng, adhesion)
        seen |= set(assert_same(inputs).tolist())
    expected = {engine.OK, engine.SPEED, engine.TORQUE}
    if adhesion:
        expected.add(engine.ADHESION)
    assert expected <= seen  # every way of failing was exercised


def test_the_packaged_leaf_agrees_unchanged(leaf):
    # No hostile changes: the designs the optimiser sees, all four topologies in one batch.
    inputs = random_batch(leaf, list(PRESETS), 1000, np.random.default_rng(7))
    assert (assert_same(inputs) == engine.OK).all()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 3 * BLOCK + 1),
    adhesion=st.sampled_from([False, True, "mixed"]),
    steps=st.integers(10, 600),
)
def test_block_kernel_matches_the_reference_fuzzed(leaf, seed, n, adhesion, steps):
    rng = np.random.default_rng(seed)
    inputs = hostile(random_batch(leaf, list(PRESETS), n, rng), rng, adhesion)
    assert_same(replace(inputs, accel_steps=steps))


def test_an_unknown_kernel_is_refused(leaf):
    inputs = random_batch(leaf, ["SM-SA"], 1, np.random.default_rng(1))
    with pytest.raises(EvptError, match="kernel"):
        engine.accel_time(inputs, kernel="fast")


SECOND_RUN = """
import numpy as np, evpowertrain as evpt
from evpowertrain import engine
from evpowertrain.engine import codegen
from evpowertrain.engine.accel_block import accel_blocks
from evpowertrain.evaluation import engine_inputs
leaf = evpt.load_vehicle()
batch = evpt.DesignBatch.for_topology("SM-SA", front_kw=80.0, front_ratio=8.0)
engine.accel_time(engine_inputs(leaf, batch))
print(sum(accel_blocks.stats.cache_hits.values()), sum(accel_blocks.stats.cache_misses.values()))
"""


def test_a_second_process_loads_the_block_kernel_from_the_cache(leaf):
    # This process compiled it (cache=True writes it out); another one must not compile again.
    batch = evpt.DesignBatch.for_topology("SM-SA", front_kw=80.0, front_ratio=8.0)
    engine.accel_time(engine_inputs(leaf, batch))
    run = subprocess.run(
        [sys.executable, "-c", SECOND_RUN], capture_output=True, text=True, check=True
    )
    assert run.stdout.split() == ["1", "0"], run.stdout + run.stderr


def test_the_inner_loop_runs_in_vector_instructions(leaf):
    # A fresh, uncached compile of the block function for the CPU numba compiles for (a
    # function loaded from numba's cache has no assembly to show): packed arithmetic on
    # vector registers as wide as a plain loop over lanes gets there (engine/codegen.py). The
    # divisions of eq. (28) and the envelope look-up are per lane, so packed divides must be
    # among them.
    form = codegen.vector_form(codegen.probe_code()[0])
    if form is None:
        pytest.skip("LLVM vectorises no loop of doubles for this CPU (no vector unit it uses)")
    records = pack(random_batch(leaf, list(PRESETS), BLOCK, np.random.default_rng(3)))
    asm = codegen.machine_code(
        accel_block, 0, records.designs, records.maps, records.accel, accel_outputs(BLOCK)
    )
    packed = [m.group(0) for m in codegen.PACKED[form].finditer(asm)]
    assert len(packed) >= 20, f"{len(packed)} packed double instructions ({form})"
    assert any("div" in op for op in packed), f"no packed division ({form})"
