"""Designs: a topology with the size of each driven axle and of the battery.

`Design` is one design, for people; `DesignBatch` is many, as arrays over designs, for the
engine and for optimisers (it can mix topologies). Machine power is per machine: an in-wheel
axle of 2 x 40 kW has `machine_kw = 40`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from evpowertrain.errors import EvptError, invalid
from evpowertrain.model.topology import AxleDrive, Topology, topology

DRIVE_LABELS = np.array([d.label for d in AxleDrive], dtype=object)
AXLES = ("front", "rear")
#: The ranges a design's numbers must lie in (per machine, per axle, per pack).
MACHINE_KW = (0.1, 2000.0)
GEAR_RATIO = (0.1, 100.0)
CELLS_SERIES = (1, 10_000)
CELLS_PARALLEL = (0.01, 1000.0)


@dataclass(frozen=True)
class AxleSize:
    """Size of one driven axle: rating of each machine (kW) and gear ratio (central only)."""

    machine_kw: float
    gear_ratio: float = 1.0


@dataclass(frozen=True)
class Design:
    """One powertrain design."""

    topology: Topology
    front: AxleSize | None
    rear: AxleSize | None
    cells_series: int
    cells_parallel: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "topology", topology(self.topology))
        for name, drive, size in (
            ("front", self.topology.front, self.front),
            ("rear", self.topology.rear, self.rear),
        ):
            if drive == AxleDrive.NONE and size is not None:
                raise invalid(
                    f"{name} axle",
                    size,
                    f"None: topology {self.topology.name} does not drive the {name} axle",
                )
            if drive != AxleDrive.NONE and size is None:
                raise invalid(f"{name} axle", None, "an AxleSize: this axle is driven")
        DesignBatch.from_designs([self])  # validates the numbers

    @property
    def cells(self) -> float:
        return self.cells_series * self.cells_parallel


@dataclass(frozen=True, eq=False)
class DesignBatch:
    """Many designs as arrays: `drive`, `machine_kw`, `gear_ratio` are (n, 2) over designs and
    (front, rear); `cells_series`, `cells_parallel` are (n,). Undriven axles hold 0 kW, ratio 1."""

    drive: np.ndarray
    machine_kw: np.ndarray
    gear_ratio: np.ndarray
    cells_series: np.ndarray
    cells_parallel: np.ndarray
    names: tuple[str, ...]

    def __post_init__(self) -> None:
        for field in ("drive", "machine_kw", "gear_ratio", "cells_series", "cells_parallel"):
            object.__setattr__(self, field, _numeric_array(getattr(self, field), field))
        if self.drive.ndim != 2:
            raise invalid("drive", f"shape {self.drive.shape}", "shape (n, 2): designs x axles")
        n = self.drive.shape[0]
        shapes = {
            "drive": (n, 2),
            "machine_kw": (n, 2),
            "gear_ratio": (n, 2),
            "cells_series": (n,),
            "cells_parallel": (n,),
        }
        for field, shape in shapes.items():
            if getattr(self, field).shape != shape:
                raise invalid(field, f"shape {getattr(self, field).shape}", f"shape {shape}")
        if len(self.names) != n:
            raise invalid("names", f"{len(self.names)} names", f"one name per design ({n})")
        whole = self.drive == np.round(self.drive)
        if not whole.all():
            i = tuple(np.argwhere(~whole)[0])
            raise invalid(
                f"drive[{i[0]}][{AXLES[i[1]]}]", float(self.drive[i]), "a whole code: 0, 1 or 2"
            )
        object.__setattr__(self, "drive", self.drive.astype(np.int64))
        known = np.isin(self.drive, [d.value for d in AxleDrive])
        if not known.all():
            i = tuple(np.argwhere(~known)[0])
            raise invalid(
                f"drive[{i[0]}][{AXLES[i[1]]}]",
                int(self.drive[i]),
                "0 (none), 1 (central) or 2 (in-wheel)",
            )
        driven = self.drive != AxleDrive.NONE
        idle = ~driven & ((self.machine_kw != 0.0) | (self.gear_ratio != 1.0))
        if idle.any():
            i = tuple(np.argwhere(idle)[0])
            raise invalid(
                f"machine_kw, gear_ratio [{i[0]}][{AXLES[i[1]]}]",
                (float(self.machine_kw[i]), float(self.gear_ratio[i])),
                "(0, 1): that axle is not driven",
            )
        _check(self.machine_kw, driven, "machine_kw", *MACHINE_KW, "kW")
        _check(self.gear_ratio, driven, "gear_ratio", *GEAR_RATIO, "")
        in_wheel = self.drive == AxleDrive.IN_WHEEL
        if np.any(in_wheel & (self.gear_ratio != 1.0)):
            i = np.argwhere(in_wheel & (self.gear_ratio != 1.0))[0]
            raise invalid(
                f"gear_ratio[{i[0]}][{AXLES[i[1]]}]",
                float(self.gear_ratio[tuple(i)]),
                "1.0: in-wheel machines are direct drive",
            )
        _check(self.cells_series, np.ones(n, bool), "cells_series", *CELLS_SERIES, "cells")
        fractional = self.cells_series != np.round(self.cells_series)
        if fractional.any():
            row = int(np.argmax(fractional))
            raise invalid(f"cells_series[{row}]", float(self.cells_series[row]), "a whole number")
        _check(self.cells_parallel, np.ones(n, bool), "cells_parallel", *CELLS_PARALLEL, "cells")
        if np.any(self.drive.sum(axis=1) == 0):
            raise EvptError("drive: every design needs at least one driven axle")
        self._check_names()
        for arr in (
            self.drive,
            self.machine_kw,
            self.gear_ratio,
            self.cells_series,
            self.cells_parallel,
        ):
            arr.setflags(write=False)

    def _check_names(self) -> None:
        """Each name is '' or a topology that drives the axles its row's `drive` does: checked
        once per distinct name (a population has thousands of rows and a few names), the
        error naming the first row that fails."""
        labels = np.array(self.names, dtype=object)
        failures: list[tuple[int, str, Topology | EvptError]] = []  # the topology, or its error
        for name in dict.fromkeys(self.names):
            if not name:
                continue
            rows = np.flatnonzero(labels == name)
            try:
                named = topology(name)
            except EvptError as exc:
                failures.append((int(rows[0]), name, exc))
                continue
            axles = np.array([int(d) for d in named.axles])
            wrong = rows[np.any(self.drive[rows] != axles, axis=1)]
            if wrong.size:
                failures.append((int(wrong[0]), name, named))
        if not failures:
            return
        row, name, found = min(failures, key=lambda f: f[0])
        if isinstance(found, EvptError):
            raise EvptError(f"names[{row}]: {found}") from None
        raise invalid(
            f"names[{row}]",
            name,
            f"the topology of drive[{row}] = {self.drive[row].tolist()}, or '' (it drives "
            f"{', '.join(AxleDrive(int(d)).label for d in found.axles)})",
        )

    def __len__(self) -> int:
        return self.drive.shape[0]

    @classmethod
    def from_designs(cls, designs: list[Design]) -> DesignBatch:
        drive = np.array([[d.topology.front, d.topology.rear] for d in designs], dtype=np.int64)
        sizes = [[d.front or AxleSize(0.0), d.rear or AxleSize(0.0)] for d in designs]
        return cls(
            drive=drive.reshape(-1, 2),
            machine_kw=np.array([[s.machine_kw for s in row] for row in sizes], float).reshape(
                -1, 2
            ),
            gear_ratio=np.array([[s.gear_ratio for s in row] for row in sizes], float).reshape(
                -1, 2
            ),
            cells_series=np.array([d.cells_series for d in designs], dtype=float),
            cells_parallel=np.array([d.cells_parallel for d in designs], dtype=float),
            names=tuple(d.topology.name for d in designs),
        )

    @classmethod
    def concatenate(cls, batches: list[DesignBatch]) -> DesignBatch:
        """One batch of the designs of `batches`, in their order (any topologies)."""
        if not batches:
            raise invalid("batches", "[]", "at least one batch of designs")
        return cls(
            drive=np.concatenate([b.drive for b in batches]),
            machine_kw=np.concatenate([b.machine_kw for b in batches]),
            gear_ratio=np.concatenate([b.gear_ratio for b in batches]),
            cells_series=np.concatenate([b.cells_series for b in batches]),
            cells_parallel=np.concatenate([b.cells_parallel for b in batches]),
            names=tuple(name for b in batches for name in b.names),
        )

    @classmethod
    def for_topology(
        cls,
        topo: str | Topology,
        *,
        front_kw=0.0,
        rear_kw=0.0,
        front_ratio=None,
        rear_ratio=None,
        cells_series=96,
        cells_parallel=2.0,
    ) -> DesignBatch:
        """Designs of one topology from broadcastable arrays: machine kW per machine, gear
        ratios (needed on central axles), cells in series and parallel. Values given for
        undriven axles, and ratios for in-wheel axles, are ignored."""
        topo = topology(topo)
        for name, axle_drive, ratio in (
            ("front_ratio", topo.front, front_ratio),
            ("rear_ratio", topo.rear, rear_ratio),
        ):
            if axle_drive == AxleDrive.CENTRAL and ratio is None:
                raise invalid(
                    name,
                    None,
                    f"a gear ratio: {topo.name} has a central machine on "
                    f"the {name.split('_')[0]} axle",
                )
        front_ratio = 1.0 if front_ratio is None else front_ratio
        rear_ratio = 1.0 if rear_ratio is None else rear_ratio
        arrays = np.broadcast_arrays(
            *(
                np.asarray(x, dtype=float)
                for x in (front_kw, rear_kw, front_ratio, rear_ratio, cells_series, cells_parallel)
            )
        )
        fkw, rkw, fr, rr, cs, cp = (np.atleast_1d(a) for a in arrays)
        n = fkw.size
        drive = np.tile(np.array([topo.front, topo.rear], dtype=np.int64), (n, 1))
        kw = np.stack([fkw, rkw], axis=1)
        ratio = np.stack([fr, rr], axis=1)
        kw = np.where(drive == AxleDrive.NONE, 0.0, kw)
        ratio = np.where(drive == AxleDrive.CENTRAL, ratio, 1.0)
        return cls(drive, kw, ratio, cs.copy(), cp.copy(), (topo.name,) * n)

    def design(self, i: int) -> Design:
        """Design `i` as a `Design`."""
        if self.names[i]:
            topo = topology(self.names[i])
        else:
            front, rear = (AxleDrive(int(d)) for d in self.drive[i])
            topo = Topology(front, rear)
        sizes = [
            AxleSize(float(self.machine_kw[i, a]), float(self.gear_ratio[i, a]))
            if self.drive[i, a] != AxleDrive.NONE
            else None
            for a in (0, 1)
        ]
        return Design(
            topo, sizes[0], sizes[1], int(self.cells_series[i]), float(self.cells_parallel[i])
        )

    @property
    def machines(self) -> np.ndarray:
        """(n, 2) number of machines on each axle."""
        return np.choose(self.drive, [0, 1, 2])

    def table(self) -> pd.DataFrame:
        """The design variables as a tidy table, one row per design."""
        driven = self.drive != AxleDrive.NONE
        central = self.drive == AxleDrive.CENTRAL
        return pd.DataFrame(
            {
                "topology": list(self.names),
                "front_drive": DRIVE_LABELS[self.drive[:, 0]],
                "rear_drive": DRIVE_LABELS[self.drive[:, 1]],
                "front_machines": self.machines[:, 0],
                "rear_machines": self.machines[:, 1],
                "front_kw": np.where(driven[:, 0], self.machine_kw[:, 0], np.nan),
                "rear_kw": np.where(driven[:, 1], self.machine_kw[:, 1], np.nan),
                "front_ratio": np.where(central[:, 0], self.gear_ratio[:, 0], np.nan),
                "rear_ratio": np.where(central[:, 1], self.gear_ratio[:, 1], np.nan),
                "cells_series": self.cells_series.astype(np.int64),
                "cells_parallel": self.cells_parallel,
            }
        )


def _numeric_array(value: object, field: str) -> np.ndarray:
    """An array of real numbers (booleans and text refused), as a one-line error otherwise."""
    arr = np.asarray(value)
    if arr.dtype == bool or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        kind = {"b": "booleans", "U": "text", "S": "text", "O": "objects"}.get(arr.dtype.kind)
        raise invalid(field, f"an array of {kind or arr.dtype}", "an array of numbers")
    return arr.astype(float)  # a copy: the batch's read-only arrays are its own


def _check(values: np.ndarray, where: np.ndarray, field: str, lo: float, hi: float, unit: str):
    ok = np.isfinite(values) & (values >= lo) & (values <= hi)
    bad = np.argwhere(where & ~ok)
    if bad.size:
        idx = tuple(bad[0])
        at = f"{idx[0]}][{AXLES[idx[1]]}" if len(idx) == 2 else str(idx[0])
        raise invalid(
            f"{field}[{at}]", float(values[idx]), f"a number from {lo:g} to {hi:g} {unit}".rstrip()
        )


def default_design(
    vehicle,
    topo: str | Topology,
    *,
    total_kw: float | None = None,
    front_kw: float | None = None,
    rear_kw: float | None = None,
    front_ratio: float | None = None,
    rear_ratio: float | None = None,
    cells_series: int | None = None,
    cells_parallel: float | None = None,
) -> Design:
    """A design of `topo` sized like the case study unless told otherwise: the case study's
    total machine power (or `total_kw`) shared equally by all machines, its gear ratio on every
    central axle, and its battery. This is the paper's fixed-80 kW comparison (Tables 4-5)."""
    topo = topology(topo)
    cs = vehicle.case_study
    # Each quantity is checked as the caller gave it: `total_kw = -80`, not the -40 kW per
    # machine that it would make.
    low, high = MACHINE_KW
    m = topo.machines
    _given(
        "total_kw",
        total_kw,
        low * m,
        high * m,
        f"kW ({m} machine{'s' * (m > 1)} of {low:g}-{high:g} kW)",
    )
    for option, value, (lo, hi), unit in (
        ("front_kw", front_kw, MACHINE_KW, "kW per machine"),
        ("rear_kw", rear_kw, MACHINE_KW, "kW per machine"),
        ("front_ratio", front_ratio, GEAR_RATIO, ""),
        ("rear_ratio", rear_ratio, GEAR_RATIO, ""),
        ("cells_series", cells_series, CELLS_SERIES, "cells"),
        ("cells_parallel", cells_parallel, CELLS_PARALLEL, "cells"),
    ):
        _given(option, value, lo, hi, unit)
    per_machine = (cs.machine_kw if total_kw is None else total_kw) / topo.machines
    sizes: list[AxleSize | None] = []
    for axle, drive, kw, ratio in (
        ("front", topo.front, front_kw, front_ratio),
        ("rear", topo.rear, rear_kw, rear_ratio),
    ):
        if drive == AxleDrive.NONE:
            for option, value in ((f"{axle}_kw", kw), (f"{axle}_ratio", ratio)):
                if value is not None:
                    raise invalid(
                        option, value, f"unset: {topo.name} does not drive the {axle} axle"
                    )
            sizes.append(None)
            continue
        if drive == AxleDrive.IN_WHEEL and ratio is not None:
            raise invalid(f"{axle}_ratio", ratio, "unset: in-wheel machines are direct drive")
        gear = (cs.gear_ratio if ratio is None else ratio) if drive == AxleDrive.CENTRAL else 1.0
        sizes.append(AxleSize(per_machine if kw is None else kw, gear))
    return Design(
        topo,
        sizes[0],
        sizes[1],
        cs.cells_series if cells_series is None else cells_series,
        cs.cells_parallel if cells_parallel is None else cells_parallel,
    )


def _given(option: str, value: float | None, low: float, high: float, unit: str) -> None:
    """A quantity given to `default_design` (None: not given) within [low, high]."""
    if value is None:
        return
    if isinstance(value, bool) or not np.isfinite(value) or not low <= value <= high:
        raise invalid(option, value, f"a number from {low:g} to {high:g} {unit}".rstrip())
