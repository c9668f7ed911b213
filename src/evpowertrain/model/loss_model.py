"""A physical loss model of a permanent-magnet traction machine and its inverter, and its
rendering as a loss map (the file format of docs/motor-map.md).

Each loss is a vectorised function of speed w (rad/s) and torque T (N m), in W. Quantities are
per unit (p.u.): speed `n = w / w_b` with base speed `w_b = P_rated / T_peak`, torque
`t = |T| / T_peak`, currents in p.u. of the current at peak torque below base speed, flux in
p.u. of the no-load magnet flux, and every `k_*` a loss in p.u. of `P_rated` (at 1 p.u.
current, at base speed, or at base frequency and full flux). The electrical frequency is
`f = p w / 2 pi`, so `f / f_b = n` for any pole-pair count `p`. The loss depends on |T| only:
generating mirrors motoring.

Equations (the coefficients' meaning and units are in `COEFFICIENTS`; docs/motor-map.md,
section 4, has the fitted values):

    i_q   = t                                                       torque current (magnets)
    psi_d = sqrt(clip(v_max^2 / n^2 - (x_q t)^2, 0, 1))             voltage limit, field weakening
    i_d   = k_fw (1 - psi_d)                                        field-weakening current
    i     = sqrt(i_q^2 + i_d^2)
    copper          P_r k_cu i^2                                    3 I^2 R
    iron_hysteresis P_r k_hyst n   (psi_d^2 + a_hyst i)             ~ f B^2
    iron_eddy       P_r k_eddy n^2 (psi_d^2 + a_eddy i)             ~ f^2 B^2
    iron_build      (k_build - 1) (iron_hysteresis + iron_eddy)     built machine's excess
    mechanical      P_r (k_fric n + k_wind n^3)                     bearings ~ n, windage ~ n^3
    inverter_switching  P_r k_sw i                                  ~ |I|
    inverter_conduction P_r k_cond i^2                              ~ I^2

The motor loss is the sum of the first five terms; the system (map) loss adds the inverter.
`B^2 = psi_d^2 + a i` is the flux density the iron sees: the magnet's d-axis flux after field
weakening, raised by the armature reaction of the stator current (`a_*`). `iron_build` is the
iron loss that a machine built and fed by a PWM inverter has beyond a finite-element model of
it with sinusoidal currents and nominal steel data (PWM harmonics, cutting stress): the
`fe_equivalent` motor loss leaves it out.

`scripts/make_motor_map.py` (the superseded assumed LEAF map) is this model with
`v_max = sqrt(1 + x_q^2)`, `a_hyst = a_eddy = 0` and `k_build = 1`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import NamedTuple

import numpy as np

from evpowertrain.model.motor_map import MAP_FORMAT, RPM_PER_RAD_S, efficiency_from_loss


class Coefficient(NamedTuple):
    """What a coefficient means, its unit and the physical range a fit may move it in."""

    unit: str
    meaning: str
    lower: float
    upper: float


#: Every coefficient of the model: name -> (unit, meaning, lower and upper bound of a fit).
COEFFICIENTS: dict[str, Coefficient] = {
    "k_cu": Coefficient(
        "p.u. of P_rated at 1 p.u. current",
        "stator copper loss 3 I^2 R at the current of peak torque",
        0.0,
        0.3,
    ),
    "x_q": Coefficient(
        "p.u. magnet flux per p.u. torque current",
        "q-axis flux of the torque current (L_q I / psi_m): sets how field weakening "
        "deepens with torque",
        0.0,
        5.0,
    ),
    "v_max": Coefficient(
        "p.u. of the no-load back-EMF at base speed",
        "voltage limit: at zero torque field weakening starts at v_max x base speed",
        0.5,
        10.0,
    ),
    "k_fw": Coefficient(
        "p.u. current",
        "characteristic current psi_m / L_d: field-weakening current when the d-axis flux "
        "is cancelled",
        0.0,
        3.0,
    ),
    "k_hyst": Coefficient(
        "p.u. of P_rated at base frequency, full flux",
        "iron hysteresis loss (~ f B^2) at no load",
        0.0,
        0.05,
    ),
    "a_hyst": Coefficient(
        "p.u. flux^2 per p.u. current",
        "rise of the hysteresis loss with current (armature reaction): B^2 = psi_d^2 + a i",
        0.0,
        5.0,
    ),
    "k_eddy": Coefficient(
        "p.u. of P_rated at base frequency, full flux",
        "iron and magnet eddy-current loss (~ f^2 B^2) at no load",
        0.0,
        0.05,
    ),
    "a_eddy": Coefficient(
        "p.u. flux^2 per p.u. current",
        "rise of the eddy-current loss with current (armature reaction)",
        0.0,
        5.0,
    ),
    "k_build": Coefficient(
        "-",
        "iron loss of the built, PWM-fed machine / iron loss of its finite-element model "
        "(build factor)",
        0.5,
        5.0,
    ),
    "k_fric": Coefficient(
        "p.u. of P_rated at base speed", "bearing and seal friction loss (~ speed)", 0.0, 0.01
    ),
    "k_wind": Coefficient("p.u. of P_rated at base speed", "windage loss (~ speed^3)", 0.0, 0.01),
    "k_sw": Coefficient(
        "p.u. of P_rated at 1 p.u. current", "inverter switching loss (~ |I|)", 0.0, 0.2
    ),
    "k_cond": Coefficient(
        "p.u. of P_rated at 1 p.u. current", "inverter conduction loss (~ I^2)", 0.0, 0.2
    ),
}

#: The loss components in W, in the order they are reported.
COMPONENTS = (
    "copper",
    "iron_hysteresis",
    "iron_eddy",
    "iron_build",
    "mechanical",
    "inverter_switching",
    "inverter_conduction",
)
MOTOR_COMPONENTS = COMPONENTS[:5]
INVERTER_COMPONENTS = COMPONENTS[5:]
#: The components that brake the shaft at zero torque (the rest the battery feeds).
SHAFT_COMPONENTS = ("iron_hysteresis", "iron_eddy", "iron_build", "mechanical")


@dataclass(frozen=True)
class LossCoefficients:
    """The model's coefficients (meaning, unit and bounds in `COEFFICIENTS`)."""

    k_cu: float
    x_q: float
    v_max: float
    k_fw: float
    k_hyst: float
    a_hyst: float
    k_eddy: float
    a_eddy: float
    k_build: float
    k_fric: float
    k_wind: float
    k_sw: float
    k_cond: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    def replace(self, **values: float) -> LossCoefficients:
        return LossCoefficients(**{**self.as_dict(), **values})


assert [f.name for f in fields(LossCoefficients)] == list(COEFFICIENTS)

#: The assumed coefficients of the superseded LEAF map (scripts/make_motor_map.py, table in
#: docs/motor-map.md section 2) in this model's terms: the starting point of a fit.
ASSUMED_LEAF = LossCoefficients(
    k_cu=0.052,
    x_q=1.2,
    v_max=math.sqrt(1.0 + 1.2**2),
    k_fw=0.8,
    k_hyst=0.0035,
    a_hyst=0.0,
    k_eddy=0.0015,
    a_eddy=0.0,
    k_build=1.0,
    k_fric=0.0006,
    k_wind=0.00012,
    k_sw=0.011,
    k_cond=0.008,
)


@dataclass(frozen=True)
class LossModel:
    """A machine's ratings and loss coefficients."""

    rated_power_w: float
    peak_torque_nm: float
    coefficients: LossCoefficients

    @property
    def base_speed_rad_s(self) -> float:
        """w_b = P_rated / T_peak: where the constant-power envelope starts."""
        return self.rated_power_w / self.peak_torque_nm

    def speed_pu(self, speed_rad_s) -> np.ndarray:
        return np.asarray(speed_rad_s, dtype=float) / self.base_speed_rad_s

    def torque_pu(self, torque_nm) -> np.ndarray:
        return np.abs(np.asarray(torque_nm, dtype=float)) / self.peak_torque_nm


def flux_pu(model: LossModel, speed_rad_s, torque_nm) -> np.ndarray:
    """d-axis flux psi_d (p.u. of magnet flux) under the voltage limit
    n^2 (psi_d^2 + (x_q t)^2) <= v_max^2; 1 below field weakening."""
    c = model.coefficients
    n, t = np.broadcast_arrays(model.speed_pu(speed_rad_s), model.torque_pu(torque_nm))
    with np.errstate(divide="ignore"):
        room = c.v_max**2 / n**2 - (c.x_q * t) ** 2  # n = 0: inf, no field weakening
    return np.sqrt(np.clip(room, 0.0, 1.0))


def currents_pu(model: LossModel, speed_rad_s, torque_nm) -> tuple[np.ndarray, np.ndarray]:
    """(i_q, |i_d|) in p.u.: torque current ~ torque, field-weakening current
    k_fw (1 - psi_d) = (psi_m - psi_d) / L_d."""
    psi = flux_pu(model, speed_rad_s, torque_nm)
    i_q = np.broadcast_to(model.torque_pu(torque_nm), psi.shape)
    return i_q, model.coefficients.k_fw * (1.0 - psi)


def loss_components_w(model: LossModel, speed_rad_s, torque_nm) -> dict[str, np.ndarray]:
    """Each loss component (`COMPONENTS`) in W at the given speeds (rad/s) and torques (N m)."""
    c = model.coefficients
    p_r = model.rated_power_w
    psi = flux_pu(model, speed_rad_s, torque_nm)
    n = np.broadcast_to(model.speed_pu(speed_rad_s), psi.shape)
    i_q, i_d = currents_pu(model, speed_rad_s, torque_nm)
    i2 = i_q**2 + i_d**2
    i = np.sqrt(i2)
    hysteresis = p_r * c.k_hyst * n * (psi**2 + c.a_hyst * i)
    eddy = p_r * c.k_eddy * n**2 * (psi**2 + c.a_eddy * i)
    return {
        "copper": p_r * c.k_cu * i2,
        "iron_hysteresis": hysteresis,
        "iron_eddy": eddy,
        "iron_build": (c.k_build - 1.0) * (hysteresis + eddy),
        "mechanical": p_r * (c.k_fric * n + c.k_wind * n**3),
        "inverter_switching": p_r * c.k_sw * i,
        "inverter_conduction": p_r * c.k_cond * i2,
    }


def motor_loss_w(
    model: LossModel, speed_rad_s, torque_nm, *, fe_equivalent: bool = False
) -> np.ndarray:
    """Motor loss (W); `fe_equivalent` leaves out `iron_build`, as a finite-element model of
    the machine with sinusoidal currents computes it."""
    parts = loss_components_w(model, speed_rad_s, torque_nm)
    names = [m for m in MOTOR_COMPONENTS if not (fe_equivalent and m == "iron_build")]
    return np.sum([parts[m] for m in names], axis=0)


def inverter_loss_w(model: LossModel, speed_rad_s, torque_nm) -> np.ndarray:
    parts = loss_components_w(model, speed_rad_s, torque_nm)
    return parts["inverter_switching"] + parts["inverter_conduction"]


def system_loss_w(model: LossModel, speed_rad_s, torque_nm) -> np.ndarray:
    """Motor plus inverter loss (W): DC input minus shaft output, what a map's `loss_w` holds."""
    parts = loss_components_w(model, speed_rad_s, torque_nm)
    return np.sum([parts[m] for m in COMPONENTS], axis=0)


def system_efficiency(model: LossModel, speed_rad_s, torque_nm) -> np.ndarray:
    """Motor and inverter efficiency (0-1; 0 where the shaft power is 0)."""
    w, t = np.broadcast_arrays(np.asarray(speed_rad_s, float), np.asarray(torque_nm, float))
    return efficiency_from_loss(t * w, system_loss_w(model, w, t))


def constant_power_envelope_nm(model: LossModel, speed_rad_s) -> np.ndarray:
    """min(T_peak, P_rated / w): the rating's motoring torque limit at each speed."""
    w = np.maximum(np.asarray(speed_rad_s, dtype=float), 1e-12)
    return np.minimum(model.peak_torque_nm, model.rated_power_w / w)


def map_dict(
    model: LossModel,
    speed_rpm,
    torque_nm,
    max_torque_nm,
    *,
    name: str,
    source: str,
) -> dict:
    """The model's system loss on a speed (rpm) x torque (N m) grid as a map in the file format
    `evpowertrain.motor_map/1`, with the motoring envelope `max_torque_nm` (one value per
    speed; generating is its mirror), and `no_load_drag_w`: the part of the zero-torque loss
    at each speed that brakes the shaft (iron and mechanical; not the field-weakening copper
    or the inverter's, which the battery feeds), what a coast-down with the machine turning
    measures. Rounded as the files are: speeds 0.1 rpm, torques and envelopes 0.01 N m,
    losses 0.1 W."""
    speed_rpm = np.asarray(speed_rpm, dtype=float)
    torque_nm = np.asarray(torque_nm, dtype=float)
    loss = system_loss_w(model, speed_rpm[:, None] / RPM_PER_RAD_S, torque_nm[None, :])
    envelope = np.round(np.asarray(max_torque_nm, dtype=float), 2)
    parts = loss_components_w(model, speed_rpm / RPM_PER_RAD_S, np.zeros_like(speed_rpm))
    drag = np.sum([parts[name] for name in SHAFT_COMPONENTS], axis=0)
    return {
        "format": MAP_FORMAT,
        "name": name,
        "source": source,
        "rated_power_kw": model.rated_power_w / 1e3,
        "speed_rpm": _rounded(speed_rpm, 1),
        "torque_nm": _rounded(torque_nm, 2),
        "max_torque_nm": _rounded(envelope, 2),
        "min_torque_nm": _rounded(-envelope, 2),
        "no_load_drag_w": _rounded(drag, 1),
        "loss_w": [_rounded(row, 1) for row in loss],
    }


def _rounded(values: np.ndarray, digits: int) -> list[float]:
    """Values rounded to `digits` decimals as Python floats, with no negative zero."""
    return [round(float(v), digits) + 0.0 for v in values]
