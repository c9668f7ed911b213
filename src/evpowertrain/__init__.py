"""evpowertrain: choose and size battery-electric powertrains by simulating each design over
drive cycles, fast.

    import evpowertrain as evpt
    vehicle = evpt.load_vehicle("leaf")                # the packaged Nissan LEAF case study
    design = evpt.default_design(vehicle, "IWM-SA")    # 2 x 40 kW in-wheel, case-study battery
    row = evpt.evaluate(vehicle, design)               # tidy table: energy, range, 0-100, cost
"""

from evpowertrain._version import __version__
from evpowertrain.errors import EvptError
from evpowertrain.evaluation import SimulationResult, evaluate, simulate
from evpowertrain.model.cycles import Cycle, cycle_names, load_cycle, make_cycle
from evpowertrain.model.design import AxleSize, Design, DesignBatch, default_design
from evpowertrain.model.motor_map import MotorMap, load_motor_map, motor_map_names
from evpowertrain.model.topology import PRESETS, AxleDrive, Topology, topology
from evpowertrain.model.vehicle import SimulationSettings, Vehicle, load_vehicle, vehicle_names
from evpowertrain.optimisation.study import Case, Study, load_study, study_names

__all__ = [
    "__version__",
    "PRESETS",
    "AxleDrive",
    "AxleSize",
    "Case",
    "Cycle",
    "Design",
    "DesignBatch",
    "EvptError",
    "MotorMap",
    "SimulationResult",
    "SimulationSettings",
    "Study",
    "Topology",
    "Vehicle",
    "cycle_names",
    "default_design",
    "evaluate",
    "load_cycle",
    "load_motor_map",
    "load_study",
    "load_vehicle",
    "make_cycle",
    "motor_map_names",
    "simulate",
    "study_names",
    "topology",
    "vehicle_names",
]
