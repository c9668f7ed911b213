"""evpowertrain: choose and size battery-electric powertrains by simulating each design over
drive cycles, fast.

    import evpowertrain as evpt
    vehicle = evpt.load_vehicle("leaf")                # the packaged Nissan LEAF case study
    design = evpt.default_design(vehicle, "IWM-SA")    # 2 x 40 kW in-wheel, case-study battery
    row = evpt.evaluate(vehicle, design)               # tidy table: energy, range, 0-100, cost

    study = evpt.load_study("paper")                   # the paper's optimisation study
    run = evpt.optimise_topology(study, "IWM-SA", population=20, generations=5)
    run.pareto                                         # its Pareto set, one row per design
    evpt.run_study(study, "results/paper")             # every case and topology, and the report
    evpt.read_results("results/paper").optima["table6"]

Packaged resources load by name (`vehicle_names()`, `motor_map_names()`, `cycle_names()`,
`study_names()`) or from a file by path. The optimisation and reporting half (pymoo,
matplotlib) is imported on first use, so `import evpowertrain` stays quick.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from evpowertrain._version import __version__
from evpowertrain.errors import EvptError
from evpowertrain.evaluation import SimulationResult, evaluate, simulate
from evpowertrain.model.cycles import Cycle, cycle_names, load_cycle, make_cycle
from evpowertrain.model.design import AxleSize, Design, DesignBatch, default_design
from evpowertrain.model.motor_map import MotorMap, load_motor_map, motor_map_names
from evpowertrain.model.topology import PRESETS, AxleDrive, Topology, topology
from evpowertrain.model.vehicle import SimulationSettings, Vehicle, load_vehicle, vehicle_names
from evpowertrain.optimisation.study import Case, Study, load_study, study_names
from evpowertrain.results import SavedResults, read_results

if TYPE_CHECKING:
    from evpowertrain.optimisation.run import (
        TopologyRun,
        TopologySweep,
        optimise_topology,
        sweep_topology,
    )
    from evpowertrain.workflow import StudyResult, run_study

#: Names imported on first use: public name -> module.
_LAZY = {
    "TopologyRun": "evpowertrain.optimisation.run",
    "TopologySweep": "evpowertrain.optimisation.run",
    "optimise_topology": "evpowertrain.optimisation.run",
    "sweep_topology": "evpowertrain.optimisation.run",
    "StudyResult": "evpowertrain.workflow",
    "run_study": "evpowertrain.workflow",
}


def __getattr__(name: str) -> Any:
    """Import the optimisation and workflow names on first use (PEP 562)."""
    if name not in _LAZY:
        raise AttributeError(f"module 'evpowertrain' has no attribute {name!r}")
    value = getattr(importlib.import_module(_LAZY[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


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
    "SavedResults",
    "SimulationResult",
    "SimulationSettings",
    "Study",
    "StudyResult",
    "Topology",
    "TopologyRun",
    "TopologySweep",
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
    "optimise_topology",
    "read_results",
    "run_study",
    "simulate",
    "study_names",
    "sweep_topology",
    "topology",
    "vehicle_names",
]
