"""The exact split optimum of benchmarks/split_accuracy.py against a dense grid of shares."""

import sys
from pathlib import Path

import numpy as np
import pytest

import evpowertrain as evpt
from evpowertrain.engine.records import axle_machines, pack
from evpowertrain.evaluation import as_batch, engine_inputs
from evpowertrain.model.torque_split import SplitSearch, axle_capacity_nm, best_front_share

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
from split_accuracy import _pair_power, exact_front_share  # noqa: E402

# (wheel torque N m, wheel speed rad/s): low and high load, low and high speed.
POINTS = [(40.0, 5.0), (300.0, 20.0), (900.0, 30.0), (150.0, 80.0), (1500.0, 10.0)]


@pytest.mark.parametrize("topo, front_kw, rear_kw", [("DM-DA", 30, 90), ("IWM-DA", 45, 15)])
def test_exact_optimum_is_the_least_of_a_dense_grid(topo, front_kw, rear_kw):
    vehicle = evpt.load_vehicle()
    design = evpt.default_design(vehicle, topo, front_kw=front_kw, rear_kw=rear_kw)
    records = pack(engine_inputs(vehicle, as_batch(design)))
    front = axle_machines(records.designs, records.maps, 0, 0)
    rear = axle_machines(records.designs, records.maps, 0, 1)
    for t_w, w_w in POINTS:
        cap_f, cap_r = axle_capacity_nm(w_w, front), axle_capacity_nm(w_w, rear)
        share, power, _, _, agree = exact_front_share(t_w, w_w, cap_f, cap_r, front, rear)
        assert agree < 1e-6
        lo, hi = max(0.0, 1.0 - cap_r / t_w), min(1.0, cap_f / t_w)
        assert lo <= share <= hi
        dense = np.linspace(lo, hi, 20001)
        powers = np.array([_pair_power(s, t_w, w_w, front, rear) for s in dense])
        assert power <= powers.min() + 1e-9 * powers.min()  # never above any share tried
        assert powers.min() - power <= 1e-4 * power  # the grid comes close to it
        assert power == pytest.approx(_pair_power(share, t_w, w_w, front, rear), rel=1e-12)
        # No search finds less than the exact optimum.
        s, _, _ = best_front_share(t_w, w_w, cap_f, cap_r, SplitSearch(5, 6), front, rear)
        assert _pair_power(s, t_w, w_w, front, rear) >= power * (1.0 - 1e-12)
