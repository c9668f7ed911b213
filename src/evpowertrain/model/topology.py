"""Powertrain topologies as data: a front and a rear axle drive.

An axle drive is none, one central machine with a fixed-ratio gearbox and differential, or a
pair of in-wheel machines (direct drive). The paper's four topologies are presets of two axles
(single axle = front); every other combination, such as rear drive or a central front machine
with in-wheel rear machines, is written "FRONT/REAR", e.g. "none/central" or "central/in-wheel".
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from evpowertrain.errors import EvptError, unknown_name


class AxleDrive(IntEnum):
    """How one axle is driven. The value is the code the engine uses."""

    NONE = 0
    CENTRAL = 1
    IN_WHEEL = 2

    @property
    def machines(self) -> int:
        """Number of machines on the axle."""
        return (0, 1, 2)[self]

    @property
    def label(self) -> str:
        return ("none", "central", "in-wheel")[self]


_AXLE_WORDS = {"none": AxleDrive.NONE, "central": AxleDrive.CENTRAL, "in-wheel": AxleDrive.IN_WHEEL}


@dataclass(frozen=True)
class Topology:
    """A front and a rear axle drive, with a display name."""

    front: AxleDrive
    rear: AxleDrive
    name: str = ""

    def __post_init__(self) -> None:
        if self.front == AxleDrive.NONE and self.rear == AxleDrive.NONE:
            raise EvptError("topology = 'none/none' is not allowed: at least one axle is driven")
        if not self.name:
            object.__setattr__(self, "name", f"{self.front.label}/{self.rear.label}")

    @property
    def axles(self) -> tuple[AxleDrive, AxleDrive]:
        return (self.front, self.rear)

    @property
    def machines(self) -> int:
        """Total number of machines."""
        return self.front.machines + self.rear.machines

    @property
    def driven_axles(self) -> int:
        return sum(1 for a in self.axles if a != AxleDrive.NONE)


PRESETS: dict[str, Topology] = {
    "SM-SA": Topology(AxleDrive.CENTRAL, AxleDrive.NONE, "SM-SA"),
    "DM-DA": Topology(AxleDrive.CENTRAL, AxleDrive.CENTRAL, "DM-DA"),
    "IWM-SA": Topology(AxleDrive.IN_WHEEL, AxleDrive.NONE, "IWM-SA"),
    "IWM-DA": Topology(AxleDrive.IN_WHEEL, AxleDrive.IN_WHEEL, "IWM-DA"),
}


def topology(name: str | Topology) -> Topology:
    """A preset by name (SM-SA, DM-DA, IWM-SA, IWM-DA) or a "FRONT/REAR" combination."""
    if isinstance(name, Topology):
        return name
    key = name.strip()
    for preset, value in PRESETS.items():
        if key.upper() == preset:
            return value
    if "/" in key:
        front, _, rear = key.lower().partition("/")
        axles = []
        for word in (front.strip(), rear.strip()):
            word = word.replace("_", "-").replace("inwheel", "in-wheel")
            if word not in _AXLE_WORDS:
                raise unknown_name("axle drive", word, _AXLE_WORDS)
            axles.append(_AXLE_WORDS[word])
        for known in PRESETS.values():
            if known.axles == tuple(axles):
                return known
        return Topology(axles[0], axles[1])
    raise unknown_name("topology", name, [*PRESETS, "FRONT/REAR (e.g. none/central)"])
