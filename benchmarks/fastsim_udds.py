"""Reference throughput: FASTSim 3.1 simulating a packaged BEV over UDDS.

Run with an interpreter that has FASTSim installed, e.g.
``/tmp/fsvenv/bin/python benchmarks/fastsim_udds.py``.
"""

from __future__ import annotations

import json
import time

VEHICLE_RESOURCE = "2016 Nissan Leaf 30 kWh thrml.yaml"
CYCLE_RESOURCE = "udds.csv"


def fastsim_udds_steps_per_s(min_seconds: float = 2.0) -> dict:
    """Time FASTSim 3.1 simulating a packaged BEV over UDDS.

    Setup (untimed): load the packaged vehicle ``2016 Nissan Leaf 30 kWh thrml.yaml`` and the
    packaged ``udds.csv`` cycle once, and call ``veh.set_save_interval(None)`` so that no
    per-step history is recorded (FASTSim's default records every step).

    Timed, per run: ``fastsim.SimDrive(veh, cyc)`` (copies the prepared vehicle and cycle into
    a fresh simulation state) followed by ``sd.run()`` (the non-deprecated name of ``walk()``;
    for a BEV it runs the cycle once from the vehicle's initial state). Runs repeat until
    ``min_seconds`` of wall time have elapsed, with at least 3 runs. ``steps`` is
    ``cyc.len()``, the number of time points in the cycle (1370 for UDDS; the solver advances
    ``steps - 1`` intervals).

    Returns {"fastsim_version": str, "vehicle": str, "cycle": "udds", "steps": int (time steps
    per cycle run), "runs": int, "seconds": float, "steps_per_s": float}.
    Raises ImportError with a clear message ("pip install fastsim==3.1.0") if fastsim is missing.
    """
    try:
        import fastsim
    except ImportError as exc:
        raise ImportError(
            "FASTSim is not installed in this interpreter; run `pip install fastsim==3.1.0`"
        ) from exc

    veh = fastsim.Vehicle.from_resource(VEHICLE_RESOURCE)
    veh.set_save_interval(None)  # disable history recording for veh and all components
    cyc = fastsim.Cycle.from_resource(CYCLE_RESOURCE)
    steps = cyc.len()

    runs = 0
    start = time.perf_counter()
    while True:
        sd = fastsim.SimDrive(veh, cyc)
        sd.run()
        runs += 1
        seconds = time.perf_counter() - start
        if runs >= 3 and seconds >= min_seconds:
            break

    # Untimed sanity check: the last run reached the final time step.
    veh_out = sd.to_dict()["veh"]
    if veh_out["state"]["i"] != steps - 1:
        raise RuntimeError("FASTSim run did not reach the end of the cycle")

    return {
        "fastsim_version": fastsim.__version__,
        "vehicle": veh_out["name"],
        "cycle": "udds",
        "steps": steps,
        "runs": runs,
        "seconds": seconds,
        "steps_per_s": steps * runs / seconds,
    }


if __name__ == "__main__":
    print(json.dumps(fastsim_udds_steps_per_s(), indent=2))
