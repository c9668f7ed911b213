"""Digests of what shapes a study's computations, to tell whether saved data belongs to a run.

`fingerprint` is a whole optimisation run's (its checkpoints carry it: a resume is refused when
it differs); `problem_fingerprint` is one case and topology's sizing problem alone, whatever
algorithm explores it (a dense sweep, NSGA-II with any population or seed): two saved fronts
are compared, and a sweep drawn as an optimiser's reference, only when theirs agree.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

from evpowertrain.model.motor_map import MotorMap
from evpowertrain.model.vehicle import Vehicle
from evpowertrain.optimisation.study import Case, Study

__all__ = ["fingerprint", "problem_fingerprint"]


def fingerprint(study: Study, case: Case, topo: str) -> str:
    """A digest of everything that shapes one optimisation run (for checkpoint matching): the
    study's settings (objectives, constraints, cycles by name, bounds, battery kind, algorithm
    but its checkpoint interval, seed, hypervolume scale, every case), the vehicle's contents
    and its machine maps' contents as the engine reads them (a derived in-wheel map included;
    not the paths of their files), each cycle's trace under its role, the case, the topology,
    and the versions of evpowertrain and of the libraries whose code computes the run: pymoo
    (the algorithm's operators), numpy (the random generator's draws) and numba (the compiled
    engine)."""
    import numba
    import pymoo

    from evpowertrain._version import __version__

    vehicle = study.vehicle_for(case)
    # How often a run checkpoints does not change what it computes: a checkpoint of a run with
    # one interval resumes under another (its generation is one the run passes through).
    leave_out = ("output", "description", "base_dir", "optima", "sweep")
    exclude: dict[str, Any] = {**dict.fromkeys(leave_out, True), "algorithm": {"checkpoint_every"}}
    data = study.model_dump(exclude=exclude)
    data["vehicle"] = _vehicle_data(vehicle)
    data["case"] = case.model_dump()
    data["topology"] = topo
    data["version"] = __version__
    data["libraries"] = {"pymoo": pymoo.__version__, "numpy": np.__version__}
    data["libraries"]["numba"] = numba.__version__
    return _digest(data, study, vehicle)


def problem_fingerprint(study: Study, case: Case, topo: str) -> str:
    """A digest of one case and topology's sizing problem: the objectives, the constraints,
    the cycles by role and their traces, the battery kind, the topology's design space (its
    bounds), the vehicle with the case's payload and its machine maps as the engine reads
    them, and the versions of evpowertrain, numpy and numba (which compute the designs).
    Not the algorithm, seed, hypervolume scale, other cases or topologies, optima, sweep
    settings, name or output folder: a sweep and an NSGA-II run of the same problem agree."""
    import numba

    from evpowertrain._version import __version__

    vehicle = study.vehicle_for(case)
    space = study.space(topo)
    data: dict[str, Any] = study.model_dump(
        include={"objectives", "constraints", "energy_cycle", "range_cycle", "follow_cycles"}
    )
    data["battery"] = space.battery
    data["space"] = [[v.name, v.lower, v.upper, v.unit, v.integer] for v in space.variables]
    data["vehicle"] = _vehicle_data(vehicle)
    data["topology"] = space.topology.name
    data["version"] = __version__
    data["libraries"] = {"numpy": np.__version__, "numba": numba.__version__}
    return _digest(data, study, vehicle)


def _vehicle_data(vehicle: Vehicle) -> dict[str, Any]:
    """The vehicle's contents (not where its files lie, nor their sources' text)."""
    return vehicle.model_dump(
        exclude={
            "base_dir": True,
            "sources": True,
            "machine": {"map_file"},
            "in_wheel_machine": {"map_file"},
        }
    )


def _digest(data: dict[str, Any], study: Study, vehicle: Vehicle) -> str:
    """The digest of `data`, the study's cycle traces by role and the vehicle's maps."""
    digest = hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode())
    for role, cycle in study.cycles.items():
        _digest_arrays(digest, role, cycle.time_s, cycle.speed_mps, cycle.grade)
    for role, motor_map in (("central", vehicle.central_map), ("in-wheel", vehicle.in_wheel_map)):
        _digest_map(digest, role, motor_map)
    return digest.hexdigest()[:16]


def _digest_map(digest, role: str, motor_map: MotorMap) -> None:
    """Add what the engine reads of a map to `digest` (its name and source text do not count)."""
    scalars = (motor_map.rated_power_kw, motor_map.peak_torque_nm, motor_map.max_speed_rad_s)
    grids = (motor_map.loss, motor_map.envelope_motoring, motor_map.envelope_generating)
    _digest_arrays(digest, role, np.array(scalars), *grids)


def _digest_arrays(digest, label: str, *arrays: np.ndarray) -> None:
    """Add `label` and each array with its shape to `digest`, so that no two different lists
    of arrays (say, samples moved from one cycle's end to the next one's start) digest alike."""
    digest.update(json.dumps([label, [np.shape(a) for a in arrays]]).encode())
    for a in arrays:
        digest.update(np.ascontiguousarray(a, dtype=float).tobytes())
