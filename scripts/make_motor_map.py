"""Write a modelled (not measured) traction-machine loss map in evpowertrain.motor_map/1 format.

Default: first-generation Nissan LEAF EM57 IPMSM (80 kW, 280 N m, 10,500 rpm).
``--preset induction-60kw`` writes a 60 kW induction machine used by the loader tests.

Usage: python scripts/make_motor_map.py [--preset NAME] [--out PATH] [--plot PNG]
Units: speed w in rad/s (rpm only in the file and tables), torque in N m, power and loss in W.
Coefficients k_* are per-unit of rated power, at 1 p.u. (rated) current or at base speed.
Equations and the coefficient table: docs/motor-map.md.
"""

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RPM = 2.0 * np.pi / 60.0  # rad/s per rpm


@dataclass(frozen=True)
class Machine:
    """Ratings and loss coefficients (p.u. of rated power unless noted)."""

    name: str
    kind: str  # "pmsm" or "induction"
    p_rated_w: float
    t_peak_nm: float
    n_max_rpm: float
    pole_pairs: int
    k_cu: float  # stator copper loss 3 I^2 R at 1 p.u. current
    k_rotor: float  # rotor cage copper loss at 1 p.u. torque current (induction only)
    k_fw: float  # PMSM psi_m/L_d in p.u. current: FW |i_d| on the envelope = k_fw (1 - w_b/w)
    x_q: float  # PMSM effective q-axis flux L_q I_rated/psi_m, p.u. (sets light-load FW onset)
    k_mag: float  # induction magnetising current at full flux, p.u.
    tau_flux: float  # induction: load (fraction of envelope torque) from which flux is full
    k_hyst: float  # hysteresis loss at base frequency and full flux (~ f B^2)
    k_eddy: float  # eddy-current loss at base frequency and full flux (~ f^2 B^2)
    k_fric: float  # bearing friction loss at base speed (~ speed)
    k_wind: float  # windage loss at base speed (~ speed^3)
    k_sw: float  # inverter switching loss at 1 p.u. current (~ |I|)
    k_cond: float  # inverter conduction loss at 1 p.u. current (~ I^2)
    w_base = property(lambda self: self.p_rated_w / self.t_peak_nm)  # base speed, rad/s


LEAF = Machine(
    name="Nissan LEAF EM57 80 kW IPMSM (loss model)",
    kind="pmsm",
    p_rated_w=80e3,
    t_peak_nm=280.0,
    n_max_rpm=10500.0,
    pole_pairs=4,  # 8-pole EM57: f_e = 182 Hz at base speed, 700 Hz at 10,500 rpm
    k_cu=0.052,  # 4.2 kW 3I^2R at rated current: most of the 6.1 kW rated-corner loss
    k_rotor=0.0,  # no rotor cage (magnet eddy loss is lumped into k_eddy)
    k_fw=0.8,  # psi_m/L_d < 1 p.u.: FW holds to any speed with |I| <= 1 p.u. on envelope
    x_q=1.2,  # effective value (no reluctance torque modelled): no-load FW from 4260 rpm
    k_mag=0.0,
    tau_flux=1.0,  # magnets give the flux: no magnetising current
    k_hyst=0.0035,  # 280 W at 182 Hz, full flux: thin Si-steel, hysteresis-dominated (assumed)
    k_eddy=0.0015,  # 120 W at 182 Hz incl. magnet eddy: ~0.4 x hysteresis at base (assumed)
    k_fric=0.0006,  # 48 W at base speed (0.17 N m drag): two bearings plus seal (assumed)
    k_wind=0.00012,  # 10 W at base, 550 W at 10,500 rpm: rotor windage (assumed)
    k_sw=0.011,  # 880 W at rated current: IGBT switching, ~5 kHz, ~375 V link (assumed)
    k_cond=0.008,  # 640 W at rated current: conduction; inverter 98.2 % at the corner (assumed)
)

INDUCTION = Machine(
    name="Generic 60 kW induction machine (loss model, test fixture)",
    kind="induction",
    p_rated_w=60e3,
    t_peak_nm=250.0,
    n_max_rpm=12000.0,
    pole_pairs=2,  # 4-pole cage machine
    k_cu=0.040,  # stator 2.4 kW at 1 p.u. current; I^2 includes magnetising part (assumed)
    k_rotor=0.022,  # rotor cage 1.3 kW at rated torque current, i.e. slip loss (assumed)
    k_fw=0.0,
    x_q=0.0,  # no magnets: field weakening reduces the magnetising current instead
    k_mag=0.30,  # magnetising current 0.30 p.u. of rated current at full flux (assumed)
    tau_flux=0.05,  # full flux above 5 % load, sqrt(load/0.05) below, de-excited at 0 N m
    k_hyst=0.0050,
    k_eddy=0.0035,  # above the PMSM's: stator and rotor iron (assumed)
    k_fric=0.0005,
    k_wind=0.0001,  # similar to the PMSM (assumed)
    k_sw=0.0060,
    k_cond=0.0080,  # 360 W + 480 W at rated current (assumed)
)

PRESETS = {
    "leaf-80kw": (LEAF, "src/evpowertrain/data/maps/leaf_80kw_pmsm.json"),
    "induction-60kw": (INDUCTION, "tests/data/induction_60kw.json"),
}


def max_torque_nm(m: Machine, w: np.ndarray) -> np.ndarray:
    """Motoring envelope in N m at speed w (rad/s): min(T_peak, P_rated / w)."""
    return np.minimum(m.t_peak_nm, m.p_rated_w / np.maximum(np.asarray(w, dtype=float), 1e-9))


def flux_pu(m: Machine, w: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Main (d-axis) flux density B, p.u. of full flux, at speed w (rad/s) and torque t (N m).

    PMSM: voltage limit n^2 (psi_d^2 + (x_q i_q)^2) <= 1 + x_q^2 with n = w/w_base, met by rated
    current at base speed, so psi_d = w_base/w on the envelope and FW starts later at light load.
    Induction: flux w_base/w above base speed, times sqrt(load/tau_flux) at light load.
    """
    n = np.asarray(w) / m.w_base
    if m.kind == "pmsm":
        i_q = np.abs(t) / m.t_peak_nm
        with np.errstate(divide="ignore"):
            room = (1.0 + m.x_q**2) / n**2 - (m.x_q * i_q) ** 2
        return np.sqrt(np.clip(room, 0.0, 1.0))
    fw = np.minimum(1.0, 1.0 / np.maximum(n, 1e-12))
    load = np.abs(t) / max_torque_nm(m, w)  # fraction of the available torque
    return fw * np.sqrt(np.minimum(1.0, load / m.tau_flux))


def currents_pu(m: Machine, w: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(i_q, |i_d|) in p.u. of rated current: torque-producing, field-weakening/magnetising."""
    t_pu = np.abs(t) / m.t_peak_nm
    if m.kind == "pmsm":  # torque constant set by the magnets: i_q proportional to torque
        return t_pu, m.k_fw * (1.0 - flux_pu(m, w, t))  # |i_d| = (psi_m - psi_d) / L_d
    phi = flux_pu(m, w, t)  # induction: T ~ flux * i_q, magnetising current ~ flux
    i_q = np.divide(t_pu, phi, out=np.zeros_like(phi), where=phi > 0)
    return i_q, m.k_mag * phi


def copper_loss_w(m: Machine, w, t):
    """Stator 3 I^2 R (I^2 = i_q^2 + i_d^2, p.u.) plus rotor cage loss (~ i_q^2), W."""
    i_q, i_d = currents_pu(m, w, t)
    return m.p_rated_w * (m.k_cu * (i_q**2 + i_d**2) + m.k_rotor * i_q**2)


def iron_loss_w(m: Machine, w, t):
    """Hysteresis (~ f B^2) + eddy current (~ f^2 B^2), f relative to base frequency, W."""
    f_e = m.pole_pairs * np.asarray(w) / (2 * np.pi)  # electrical frequency, Hz
    f_rel = f_e / (m.pole_pairs * m.w_base / (2 * np.pi))
    return m.p_rated_w * (m.k_hyst * f_rel + m.k_eddy * f_rel**2) * flux_pu(m, w, t) ** 2


def mechanical_loss_w(m: Machine, w, t):
    """Bearing friction (~ speed) + windage (~ speed^3), W; independent of torque."""
    n_rel = np.asarray(w) / m.w_base * np.ones_like(t)
    return m.p_rated_w * (m.k_fric * n_rel + m.k_wind * n_rel**3)


def inverter_loss_w(m: Machine, w, t):
    """Switching (~ |I|) + conduction (~ I^2), W."""
    i_q, i_d = currents_pu(m, w, t)
    i2 = i_q**2 + i_d**2
    return m.p_rated_w * (m.k_sw * np.sqrt(i2) + m.k_cond * i2)


def total_loss_w(m: Machine, w, t) -> np.ndarray:
    """Electrical input minus mechanical output, W (>= 0); the same for +t and -t."""
    w, t = np.broadcast_arrays(np.asarray(w, float), np.asarray(t, float))
    parts = (copper_loss_w, iron_loss_w, mechanical_loss_w, inverter_loss_w)
    return sum(f(m, w, t) for f in parts)


def efficiency(w, t, loss):
    """Motoring P/(P+L), generating (|P|-L)/|P|; NaN where mechanical power is zero."""
    p = np.abs(np.asarray(w) * np.asarray(t))
    with np.errstate(divide="ignore", invalid="ignore"):
        eta = np.where(np.asarray(t) >= 0, p / (p + loss), (p - loss) / p)
    return np.where(p > 0, eta, np.nan)


def grid(m: Machine) -> tuple[np.ndarray, np.ndarray]:
    """Speed (rpm) x torque (N m) grid: LEAF 43 x 57 with base speed on-grid; induction 25 x 31."""
    if m is LEAF:
        base_rpm = np.floor(m.w_base / RPM * 10) / 10  # just below base: envelope there = T_peak
        n = np.concatenate(
            [
                [0, 250, 500],
                np.arange(750, 2501, 250),
                [base_rpm],
                np.arange(3000, m.n_max_rpm + 1, 250),
            ]
        )
        return n, np.linspace(-m.t_peak_nm, m.t_peak_nm, 57)
    return np.linspace(0, m.n_max_rpm, 25), np.round(np.linspace(-250.0, 250.0, 31), 3)


def check(m: Machine, n_rpm, t_nm, loss) -> list[str]:
    """Print the target checks and a coarse efficiency table; return a list of failures."""
    w, t = n_rpm[:, None] * RPM, t_nm[None, :]
    inside = np.abs(t) <= max_torque_nm(m, w) + 1e-9
    eta = np.where(inside, efficiency(w, t, loss), np.nan)
    mot = np.where(t > 0, eta, np.nan)
    i, j = np.unravel_index(np.nanargmax(mot), mot.shape)
    peak, n_pk, t_pk, wb = mot[i, j], n_rpm[i], t_nm[j], m.w_base
    corner = float(efficiency(wb, m.t_peak_nm, total_loss_w(m, wb, m.t_peak_nm)))
    low = (np.abs(t) < 0.1 * m.t_peak_nm) | (n_rpm[:, None] < 1000)
    bad = inside & ~low & ~(eta >= 0.80)
    z = np.argmin(np.abs(t_nm))  # zero-torque column
    print(m.name)
    print(f"  peak motoring efficiency {100 * peak:.2f} % at {n_pk:.0f} rpm, {t_pk:.0f} N m")
    print(f"  rated corner ({m.t_peak_nm:.0f} N m, {wb / RPM:.0f} rpm): {100 * corner:.2f} %")
    print(f"  spin loss at zero torque, max speed: {loss[-1, z]:.0f} W")
    print(f"  grid points < 80 % inside envelope, |T| >= 10 % peak, >= 1000 rpm: {bad.sum()}")
    print("  motoring efficiency % (rows rpm, columns N m; '-' outside envelope)")
    cols = [v for v in (10, 30, 60, 90, 130, 200, 250, 280) if v <= m.t_peak_nm]
    print("    rpm " + "".join(f"{c:>6}" for c in cols))
    for n in (500, 1000, 2000, wb / RPM, 4000, 5000, 6000, 8000, m.n_max_rpm):
        wn = n * RPM
        row = [
            efficiency(wn, c, total_loss_w(m, wn, c))
            if c <= max_torque_nm(m, wn) + 1e-9
            else np.nan
            for c in cols
        ]
        print(f"  {n:6.0f} " + "".join("     -" if np.isnan(e) else f"{100 * e:6.1f}" for e in row))
    fails = []
    if m is LEAF:
        if not 0.960 <= peak <= 0.970:
            fails.append(f"peak efficiency {peak:.4f} not in [0.960, 0.970]")
        if not (3500 <= n_pk <= 6500 and 60 <= t_pk <= 130):
            fails.append(f"peak at {n_pk:.0f} rpm, {t_pk:.0f} N m: not 3500-6500 rpm, 60-130 N m")
        if not 0.92 <= corner <= 0.94:
            fails.append(f"rated-corner efficiency {corner:.4f} not in [0.92, 0.94]")
    elif not 0.93 <= peak <= 0.95:
        fails.append(f"induction peak efficiency {peak:.4f} not in [0.93, 0.95]")
    if bad.any():
        pts = ", ".join(
            f"{n_rpm[a]:.0f} rpm/{t_nm[b]:.0f} N m: {100 * eta[a, b]:.1f} %"
            for a, b in np.argwhere(bad)
        )
        fails.append(f"below 80 % outside the low-torque/low-speed zone: {pts}")
    if not (np.isfinite(loss).all() and (loss >= 0).all()):
        fails.append("loss not finite and >= 0 everywhere")
    if not (loss[0, z] == 0 and (loss[1:, z] > 0).all()):
        fails.append("zero-torque loss must be 0 at standstill and > 0 at speed")
    return fails


def map_json(m: Machine, n_rpm, t_nm, loss, preset: str) -> str:
    """Serialise to evpowertrain.motor_map/1 with one loss row per line (stable, small)."""
    t_max = np.round(max_torque_nm(m, n_rpm * RPM), 2)
    doc = {
        "format": "evpowertrain.motor_map/1",
        "name": m.name,
        "source": (
            f"Modelled, not measured: scripts/make_motor_map.py --preset {preset}. "
            "Loss = copper 3I^2R (i_q ~ torque, plus d-axis field-weakening or "
            "magnetising current) + iron (hysteresis ~f B^2 + eddy ~f^2 B^2, B falling "
            "to base/speed in field weakening) + friction (~speed) + windage (~speed^3) "
            "+ inverter switching (~|I|) + conduction (~I^2); same loss for +/-torque. "
            "Coefficients: docs/motor-map.md."
        ),
        "rated_power_kw": m.p_rated_w / 1e3,
        "speed_rpm": [float(v) for v in n_rpm],
        "torque_nm": [float(v) for v in t_nm],
        "max_torque_nm": [float(v) for v in t_max],
        "min_torque_nm": [float(-v) for v in t_max],
    }
    lines = ["{"] + [f"  {json.dumps(k)}: {json.dumps(v)}," for k, v in doc.items()]
    rows = [json.dumps([round(float(x), 1) for x in r]) for r in loss]
    lines += ['  "loss_w": [', ",\n".join("    " + r for r in rows), "  ]", "}"]
    return "\n".join(lines) + "\n"


def plot(m: Machine, path: Path) -> None:
    """Efficiency contours of the model (fine grid) with the envelope; Agg backend, PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_f, t_f = np.linspace(0, m.n_max_rpm, 300), np.linspace(-m.t_peak_nm, m.t_peak_nm, 301)
    w, t = n_f[:, None] * RPM, t_f[None, :]
    eta = efficiency(w, t, total_loss_w(m, w, t))
    eta = 100 * np.where(np.abs(t) <= max_torque_nm(m, w), eta, np.nan).T
    fig, ax = plt.subplots(figsize=(8, 6))
    levels = [70, 80, 85, 88, 90, 92, 94, 95, 96, 96.5, 97]
    cs = ax.contourf(n_f, t_f, eta, levels=levels, cmap="viridis", extend="both")
    ax.contour(n_f, t_f, eta, levels=levels, colors="k", linewidths=0.4)
    env = max_torque_nm(m, n_f * RPM)
    ax.plot(n_f, env, "r-", n_f, -env, "r-", lw=1.5)
    ax.set(xlabel="speed [rpm]", ylabel="torque [N m]", title=f"{m.name}: efficiency (modelled)")
    fig.colorbar(cs, ax=ax, label="efficiency [%]")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=sorted(PRESETS), default="leaf-80kw")
    ap.add_argument("--out", type=Path, help="output JSON (default depends on the preset)")
    ap.add_argument("--plot", type=Path, help="also write an efficiency-contour PNG (use /tmp)")
    args = ap.parse_args(argv)
    m, default_out = PRESETS[args.preset]
    n_rpm, t_nm = grid(m)
    loss = np.round(total_loss_w(m, n_rpm[:, None] * RPM, t_nm[None, :]), 1)
    fails = check(m, n_rpm, t_nm, loss)
    if fails:
        print("FAILED:\n  " + "\n  ".join(fails), file=sys.stderr)
        return 1
    out = args.out or ROOT / default_out
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(map_json(m, n_rpm, t_nm, loss, args.preset))
    print(f"wrote {out} ({out.stat().st_size / 1024:.1f} kB, {len(n_rpm)} x {len(t_nm)})")
    if args.plot:
        plot(m, args.plot)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
