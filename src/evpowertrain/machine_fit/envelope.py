"""The map's motoring torque envelope: the rating's constant-power curve, or a digitised
peak-torque curve read from a CSV file (columns speed_rpm, max_torque_nm).

A digitised curve is interpolated linearly between its points, held at its first torque below
its first speed, and, when the spec asks (`envelope_beyond_last = "constant-power"`), extended
from its last point to the maximum speed at that point's power. It must lie within the rating
envelope min(T_peak, P_rated / w). The fit itself always selects points by the rating envelope
(`rating_nm`), so that maps differing only in their envelope get the same loss model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from evpowertrain.errors import invalid, read_csv
from evpowertrain.machine_fit.spec import CONSTANT_POWER, FitSpec

RPM = math.pi / 30.0  # rad/s per rpm
ENVELOPE_COLUMNS = ("speed_rpm", "max_torque_nm")


@dataclass(frozen=True)
class Envelope:
    """Motoring torque limit against speed; `speed_rpm`/`max_torque_nm` are the digitised
    points (empty for the constant-power envelope), `description` says how it was made."""

    peak_torque_nm: float
    rated_power_w: float
    max_speed_rpm: float
    speed_rpm: np.ndarray
    max_torque_nm: np.ndarray
    description: str
    power_w: float = 0.0  # the constant-power envelope's power (0: the rating's)

    def __call__(self, speed_rpm) -> np.ndarray:
        """The motoring torque limit (N m) at `speed_rpm`."""
        n = np.asarray(speed_rpm, dtype=float)
        if not self.speed_rpm.size:
            return rating_nm(self.peak_torque_nm, self.power_w or self.rated_power_w, n)
        inside = np.interp(n, self.speed_rpm, self.max_torque_nm)
        last_n, last_t = self.speed_rpm[-1], self.max_torque_nm[-1]
        beyond = last_t * last_n / np.maximum(n, 1e-12)  # constant power past the last point
        return np.where(n > last_n, beyond, inside)


def rating_nm(peak_torque_nm: float, rated_power_w: float, speed_rpm) -> np.ndarray:
    """The rating envelope min(T_peak, P_rated / w) in N m at `speed_rpm`."""
    w = np.maximum(np.asarray(speed_rpm, dtype=float) * RPM, 1e-12)
    return np.minimum(peak_torque_nm, rated_power_w / w)


def spec_envelope(spec: FitSpec) -> Envelope:
    """The envelope the spec asks for."""
    rating = (spec.peak_torque_nm, spec.rated_power_w, spec.max_speed_rpm)
    if spec.envelope == CONSTANT_POWER:
        power = spec.envelope_power_w
        base = power / spec.peak_torque_nm / RPM
        text = (
            f"constant power: min({spec.peak_torque_nm:g} N m, {power / 1e3:g} kW / w), "
            f"base speed {base:.1f} rpm"
        )
        if power != spec.rated_power_w:
            text += f" (the machine's measured peak power; rated {spec.rated_power_kw:g} kW)"
        return Envelope(*rating, np.empty(0), np.empty(0), text, power)
    path = spec.path(spec.envelope)
    label = f"envelope file {path.name}"
    if not (path.exists() or path.is_symlink()):
        raise invalid("envelope", spec.envelope, f"'{CONSTANT_POWER}' or an existing CSV file")
    table = read_csv(path, "envelope", label)
    speed, torque = (_column(table, c, label) for c in ENVELOPE_COLUMNS)
    if speed.size < 2 or np.any(np.diff(speed) <= 0):
        i = 1 + int(np.argmax(np.diff(speed) <= 0)) if speed.size >= 2 else 0
        raise invalid(f"{label}: speed_rpm at line {i + 2}", speed[i], "strictly increasing speeds")
    limit = rating_nm(spec.peak_torque_nm, spec.rated_power_w, speed) * (1 + 1e-9)
    for name, bad, allowed in (
        ("speed_rpm", speed < 0, ">= 0"),
        ("speed_rpm", speed > spec.max_speed_rpm, f"<= max_speed_rpm = {spec.max_speed_rpm:g}"),
        ("max_torque_nm", torque <= 0, "> 0"),
        (
            "max_torque_nm",
            torque > limit,
            f"within the rating min({spec.peak_torque_nm:g} N m, {spec.rated_power_kw:g} kW / w)",
        ),
    ):
        if bad.any():
            i = int(np.argmax(bad))
            value = speed[i] if name == "speed_rpm" else torque[i]
            raise invalid(f"{label}: {name} at line {i + 2}", value, allowed)
    text = (
        f"digitised peak torque {path.name} ({speed.size} points, {speed[0]:g}-{speed[-1]:g} "
        f"rpm), {torque[0]:g} N m below {speed[0]:g} rpm"
    )
    if speed[-1] < spec.max_speed_rpm:
        if spec.envelope_beyond_last != CONSTANT_POWER:
            raise invalid(
                f"{label}: last speed_rpm",
                speed[-1],
                f"max_speed_rpm = {spec.max_speed_rpm:g}, or set envelope_beyond_last = "
                f"'{CONSTANT_POWER}' to extend it",
            )
        power_kw = torque[-1] * speed[-1] * RPM / 1e3
        text += (
            f", extended beyond its last point at constant power ({power_kw:.1f} kW) "
            f"from {speed[-1]:g} to {spec.max_speed_rpm:g} rpm"
        )
    return Envelope(*rating, speed, torque, text)


def _column(table: pd.DataFrame, name: str, label: str) -> np.ndarray:
    if name not in table.columns:
        raise invalid(f"{label}: column", name, f"one of its columns {list(table.columns)}")
    values = pd.to_numeric(table[name], errors="coerce").to_numpy(float)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise invalid(f"{label}: {name} at line {bad[0] + 2}", table[name].iloc[bad[0]], "a number")
    return values
