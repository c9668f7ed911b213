"""Tables 1-5 and eq. (22)-(26): masses and costs of the paper's designs, from its own tables.

Hand sums used below (Table 1: 0.532 P + 21.6 kg; Table 2; 0.975 kg per cell):
    80 kW: 42.56 + 21.6 = 64.16 kg;  40 kW: 21.28 + 21.6 = 42.88 kg;  20 kW: 32.24 kg.
    SM-SA   64.16                               -> difference  0.0
    DM-DA   2 x 42.88 + 30 = 115.76             -> difference 51.6
    IWM-SA  2 x 42.88 x 0.75 = 64.32            -> difference  0.16
    IWM-DA  4 x 32.24 x 0.75 = 96.72            -> difference 32.56 (paper prints 32.6)
    battery 192 x 0.975 = 187.2 kg.
"""

import numpy as np
import pytest

from evpowertrain import DesignBatch
from evpowertrain.model import sizing

RATIO = 7.9377
TABLE4 = {  # topology: (per-machine kW front, rear), axle masses (kg), difference (kg)
    "SM-SA": ((80.0, 0.0), (64.16, 0.0), 0.0),
    "DM-DA": ((40.0, 40.0), (42.88, 42.88), 51.6),
    "IWM-SA": ((40.0, 0.0), (64.32, 0.0), 0.16),
    "IWM-DA": ((20.0, 20.0), (48.36, 48.36), 32.56),
}
# Table 5 cost: motors (Table 3: 16 P + 385 each) + pack 7228.72 (see test_eq25).
TABLE5_COST = {"SM-SA": 8893.72, "DM-DA": 9278.72, "IWM-SA": 9278.72, "IWM-DA": 10048.72}
PAPER_TABLE5_COST = {"SM-SA": 8900, "DM-DA": 9300, "IWM-SA": 9300, "IWM-DA": 10100}


def batch(topo, front_kw, rear_kw=0.0, cells_series=96, cells_parallel=2.0):
    return DesignBatch.for_topology(
        topo,
        front_kw=front_kw,
        rear_kw=rear_kw,
        front_ratio=RATIO,
        rear_ratio=RATIO,
        cells_series=cells_series,
        cells_parallel=cells_parallel,
    )


def test_table1_machine_masses(leaf):
    masses = sizing.motor_mass_kg(np.array([80.0, 40.0, 20.0]), leaf.sizing)
    np.testing.assert_allclose(masses, [64.16, 42.88, 32.24], atol=0.005)


@pytest.mark.parametrize("topo", list(TABLE4))
def test_table4_axle_masses(leaf, topo):
    (front, rear), axles, _ = TABLE4[topo]
    np.testing.assert_allclose(
        sizing.axle_mass_kg(batch(topo, front, rear), leaf.sizing)[0], axles, atol=0.005
    )


@pytest.mark.parametrize("topo", list(TABLE4))
def test_table4_difference_from_the_leaf(leaf, topo):
    (front, rear), _, difference = TABLE4[topo]
    delta = sizing.powertrain_mass_kg(batch(topo, front, rear), leaf)[0] - (64.16 + 187.2)
    assert delta == pytest.approx(difference, abs=0.005)


def test_battery_mass_192_cells(leaf):
    assert sizing.battery_mass_kg(192, leaf.battery) == pytest.approx(187.2)


def test_eq22_glider_mass(leaf):
    # 1521 - (64.16 + 187.2) = 1269.64 kg.
    assert sizing.case_study_powertrain_mass_kg(leaf) == pytest.approx(251.36)
    assert sizing.glider_mass_kg(leaf) == pytest.approx(1269.64)


@pytest.mark.parametrize(
    "topo,mass", [("SM-SA", 1521.0), ("DM-DA", 1572.6), ("IWM-SA", 1521.16), ("IWM-DA", 1553.56)]
)
def test_eq23_table5_masses_with_no_chassis_growth(leaf, topo, mass):
    # Table 5 prints 1520, 1570, 1520, 1550: M_orig + difference, i.e. chassis factor 0.
    (front, rear), _, _ = TABLE4[topo]
    assert sizing.vehicle_mass_kg(batch(topo, front, rear), leaf)[0] == pytest.approx(mass)


def test_eq23_with_the_papers_chassis_factor(leaf):
    # M_new = M_orig + 1.6 (M_PTnew - M_PTorig): DM-DA 1521 + 1.6 x 51.6 = 1603.56 kg,
    # IWM-DA 1521 + 1.6 x 32.56 = 1573.096 kg; the case study itself stays at 1521 kg.
    heavy = leaf.with_changes(sizing={"chassis_mass_factor": 0.6})
    assert sizing.vehicle_mass_kg(batch("DM-DA", 40, 40), heavy)[0] == pytest.approx(1603.56)
    assert sizing.vehicle_mass_kg(batch("IWM-DA", 20, 20), heavy)[0] == pytest.approx(1573.096)
    assert sizing.vehicle_mass_kg(batch("SM-SA", 80), heavy)[0] == pytest.approx(1521.0)
    # The glider does not change with the factor (eq. 22).
    assert sizing.glider_mass_kg(heavy) == pytest.approx(1269.64)


def test_eq24_cell_cost(leaf):
    # 11.1 x 4 + 221.1 = 265.5 US$/kWh.
    assert sizing.cell_cost_usd_per_kwh(leaf.sizing) == pytest.approx(265.5)


def test_eq25_pack_cost(leaf):
    # 192 cells x 33.1 Ah x 3.7 V = 23.51424 kWh; (265.5 + 13) x 23.51424 + 680 = 7228.72 US$.
    assert sizing.pack_energy_kwh(192, leaf.battery) == pytest.approx(23.51424)
    assert sizing.battery_cost_usd(192, leaf) == pytest.approx(7228.716, abs=0.01)


@pytest.mark.parametrize("topo", list(TABLE4))
def test_eq26_table5_costs(leaf, topo):
    # SM-SA 1665 + 7228.72; DM-DA and IWM-SA 2 x 1025 + 7228.72; IWM-DA 4 x 705 + 7228.72.
    (front, rear), _, _ = TABLE4[topo]
    cost = sizing.powertrain_cost_usd(batch(topo, front, rear), leaf)[0]
    assert cost == pytest.approx(TABLE5_COST[topo], abs=0.01)
    assert cost == pytest.approx(PAPER_TABLE5_COST[topo], abs=60)  # the paper rounds to 100


def test_eq26_optimised_dm_da_rows(leaf):
    # Table 6 DM-DA 42 + 46 kW: 1057 + 1121 + 7228.72 = 9406.72 (paper 9400).
    # Table 7 DM-DA 60 + 40 kW: 1345 + 1025 + 7228.72 = 9598.72 (paper 9600).
    costs = sizing.powertrain_cost_usd(
        DesignBatch.for_topology(
            "DM-DA",
            front_kw=[42.0, 60.0],
            rear_kw=[46.0, 40.0],
            front_ratio=[6.56, 8.0],
            rear_ratio=[6.29, 8.0],
        ),
        leaf,
    )
    np.testing.assert_allclose(costs, [9406.72, 9598.72], atol=0.01)


def test_sizing_is_vectorised_over_designs(leaf):
    # Two SM-SA designs in one batch: 80 kW / 192 cells and 100 kW / 200 cells.
    # Masses: 1521 and 1521 + (0.532 x 20) + 8 x 0.975 = 1521 + 10.64 + 7.8 = 1539.44 kg.
    two = DesignBatch.for_topology(
        "SM-SA",
        front_kw=[80.0, 100.0],
        front_ratio=RATIO,
        cells_series=[96, 100],
        cells_parallel=2.0,
    )
    np.testing.assert_allclose(sizing.vehicle_mass_kg(two, leaf), [1521.0, 1539.44])
