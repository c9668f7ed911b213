"""Design spaces: the variables an optimiser or a sweep may change for one topology.

Every driven axle has a machine rating (kW per machine); every central axle also has a gear
ratio; every design has a battery, either as continuous nominal energy (`battery_kwh`) or as a
whole number of cells (`cells`). The number of cells in series is the case study's (the pack
voltage does not change); the cells in parallel follow from the size (they may be
fractional: a pack of that energy, scaled from the cell). A row `x` of variable values maps to a
`DesignBatch` row with `to_batch`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evpowertrain.errors import EvptError, invalid
from evpowertrain.model.design import DesignBatch
from evpowertrain.model.sizing import pack_energy_kwh
from evpowertrain.model.topology import AxleDrive, Topology, topology
from evpowertrain.model.vehicle import Vehicle

BATTERY_KINDS = ("energy", "cells")

# Default bounds (per machine). Every topology may have at most 250 kW of machines in total, so
# that fronts compare at equal power (the quickest designs sit at this bound); that is wide
# enough for the paper's optima (Tables 6-7: central 80-84 kW at 8.0-8.1:1, in-wheel 2 x 17 to
# 2 x 62 kW; IWM-DA's Table 7 front pair of 2 x 65 kW is the one exception) and for ours. Ratios
# above ~8.3 cannot reach the CADC's 150 km/h within the machine's speed limit: such designs are
# infeasible (a constraint), not outside the space.
_CENTRAL_KW = {1: (30.0, 250.0), 2: (15.0, 125.0)}  # by number of driven axles
_IN_WHEEL_KW = {1: (10.0, 125.0), 2: (5.0, 62.5)}
_RATIO = (4.0, 12.0)
_BATTERY_KWH = (15.0, 35.0)


@dataclass(frozen=True)
class Variable:
    """One design variable: name (a `fronts.csv` column), bounds, unit, whole numbers only?"""

    name: str
    lower: float
    upper: float
    unit: str
    integer: bool = False


@dataclass(frozen=True)
class DesignSpace:
    """The variables of one topology and how a row of their values becomes a design."""

    topology: Topology
    variables: tuple[Variable, ...]
    battery: str
    cells_series: int
    cell_kwh: float

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variables)

    @property
    def lower(self) -> np.ndarray:
        return np.array([v.lower for v in self.variables])

    @property
    def upper(self) -> np.ndarray:
        return np.array([v.upper for v in self.variables])

    @property
    def integer(self) -> np.ndarray:
        return np.array([v.integer for v in self.variables])

    def column(self, x: np.ndarray, name: str) -> np.ndarray:
        return x[:, self.names.index(name)]

    def cells_parallel(self, x: np.ndarray) -> np.ndarray:
        """Cells in parallel for rows `x`."""
        if self.battery == "cells":
            return np.round(self.column(x, "cells")) / self.cells_series
        return self.column(x, "battery_kwh") / (self.cell_kwh * self.cells_series)

    def to_batch(self, x: np.ndarray) -> DesignBatch:
        """Designs for the rows of `x` (n, len(variables))."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if x.shape[1] != len(self.variables):
            raise invalid("x", f"{x.shape[1]} columns", f"{len(self.variables)}: {self.names}")
        get = {name: x[:, i] for i, name in enumerate(self.names)}
        return DesignBatch.for_topology(
            self.topology,
            front_kw=get.get("front_kw", 0.0),
            rear_kw=get.get("rear_kw", 0.0),
            front_ratio=get.get("front_ratio"),
            rear_ratio=get.get("rear_ratio"),
            cells_series=self.cells_series,
            cells_parallel=self.cells_parallel(x),
        )

    def on_bound(self, x: np.ndarray, tolerance: float = 0.005) -> list[str]:
        """For each row of `x`, the variables within `tolerance` (share of the range) of a
        bound, as 'front_kw=max; battery_kwh=min' ('' where none)."""
        x = np.atleast_2d(x)
        span = self.upper - self.lower
        low = x - self.lower <= tolerance * span
        high = self.upper - x <= tolerance * span
        rows = []
        for lo, hi in zip(low, high, strict=True):
            rows.append(
                "; ".join(
                    f"{v.name}={'min' if lo[i] else 'max'}"
                    for i, v in enumerate(self.variables)
                    if lo[i] or hi[i]
                )
            )
        return rows


def design_space(
    vehicle: Vehicle,
    topo: str | Topology,
    battery: str = "energy",
    bounds: dict[str, tuple[float, float]] | None = None,
    field: str = "bounds",
) -> DesignSpace:
    """The design space of `topo` with default bounds, some replaced by `bounds`
    ({variable: (lower, upper)}); errors name `field.<variable>`."""
    topo = topology(topo)
    if battery not in BATTERY_KINDS:
        raise invalid("battery", battery, "'energy' (kWh, continuous) or 'cells' (whole cells)")
    axles = topo.driven_axles
    variables = []
    for axle, drive in (("front", topo.front), ("rear", topo.rear)):
        if drive == AxleDrive.CENTRAL:
            variables.append(Variable(f"{axle}_kw", *_CENTRAL_KW[axles], "kW"))
            variables.append(Variable(f"{axle}_ratio", *_RATIO, ""))
        elif drive == AxleDrive.IN_WHEEL:
            variables.append(Variable(f"{axle}_kw", *_IN_WHEEL_KW[axles], "kW"))
    cs = vehicle.case_study
    cell_kwh = float(pack_energy_kwh(1, vehicle.battery))
    if battery == "energy":
        variables.append(Variable("battery_kwh", *_BATTERY_KWH, "kWh"))
    else:
        lo, hi = (round(e / cell_kwh) for e in _BATTERY_KWH)
        variables.append(Variable("cells", lo, hi, "cells", integer=True))
    by_name = {v.name: v for v in variables}
    for name, pair in (bounds or {}).items():
        if name not in by_name:
            raise EvptError(
                f"{field}.{name} is not a variable of {topo.name} (battery = {battery!r}); "
                f"its variables: {', '.join(by_name)}"
            )
        lower, upper = pair
        if not (np.isfinite(lower) and np.isfinite(upper) and lower < upper):
            raise invalid(f"{field}.{name}", [lower, upper], "[lower, upper] with lower < upper")
        if lower <= 0:
            raise invalid(f"{field}.{name}", [lower, upper], "a lower bound above 0")
        by_name[name] = Variable(
            name, float(lower), float(upper), by_name[name].unit, by_name[name].integer
        )
    space = DesignSpace(topo, tuple(by_name.values()), battery, cs.cells_series, cell_kwh)
    space.to_batch(np.vstack([space.lower, space.upper]))  # the corners must be valid designs
    return space
