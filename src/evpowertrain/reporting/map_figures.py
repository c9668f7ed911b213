"""Figures of motor maps, each drawn from saved result tables so that it can be redrawn without
simulating: `draw_operating_points` returns the `matplotlib.figure.Figure` (no pyplot state),
`operating_points_figure` writes it as PNG and SVG with `front_figures.save`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from evpowertrain.model.motor_map import RPM_PER_RAD_S, MotorMap
from evpowertrain.model.vehicle import Vehicle
from evpowertrain.reporting.front_figures import OKABE_ITO, plain, save

#: Operating points of the front and the rear axle: Okabe-Ito vermillion and blue, a pair told
#: apart by colour-blind readers too (the explorer's detail view uses them as well).
AXLE_COLOURS = {"front": OKABE_ITO[4], "rear": OKABE_ITO[0]}
EFFICIENCY_LEVELS = [0.70, 0.80, 0.85, 0.88, 0.90, 0.92, 0.94, 0.95, 0.96]


def map_efficiency_grid(motor_map: MotorMap, power_kw: float, n: int = 121):
    """Speed (rpm), torque (N m) and efficiency grids of `motor_map` scaled to `power_kw`,
    with points outside the envelope masked."""
    scale = power_kw / motor_map.rated_power_kw
    speed = np.linspace(0.0, motor_map.max_speed_rad_s, n)
    torque_base = np.linspace(-motor_map.peak_torque_nm, motor_map.peak_torque_nm, n)
    w, t = np.meshgrid(speed, torque_base)
    eta = motor_map.efficiency(t, w)
    limit = motor_map.max_torque_nm(w)
    eta = np.ma.masked_where((np.abs(t) > limit) | (w <= 0), eta)
    return w * RPM_PER_RAD_S, t * scale, eta, speed * RPM_PER_RAD_S, limit[0] * scale


def draw_operating_points(vehicle: Vehicle, points: pd.DataFrame) -> Figure:
    """The paper's Figures 7-8 with operating points: per topology, its front machine's map
    (scaled to the rating) and where each machine worked over the cycle.

    `points` has columns topology, axle, drive, machine_kw, machine_speed_rpm,
    machine_torque_nm (one row per machine and time step, as written by the fixed-power study).
    """
    topologies = list(dict.fromkeys(points["topology"]))
    cols = min(2, len(topologies))
    rows = int(np.ceil(len(topologies) / cols))
    fig = Figure(figsize=(6.2 * cols, 4.4 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, topo in zip(axes.flat, topologies, strict=False):
        sel = points[points["topology"] == topo]
        front = sel[sel["axle"] == "front"]
        first = front if len(front) else sel
        drive = first["drive"].iloc[0]
        motor_map = vehicle.in_wheel_map if drive == "in-wheel" else vehicle.central_map
        kw = float(first["machine_kw"].iloc[0])
        rpm, torque, eta, env_rpm, env_t = map_efficiency_grid(motor_map, kw)
        filled = ax.contourf(
            rpm, torque, eta, levels=EFFICIENCY_LEVELS + [1.0], cmap="viridis", extend="min"
        )
        ax.plot(env_rpm, env_t, "k-", lw=1.2)
        ax.plot(env_rpm, -env_t, "k-", lw=1.2)
        for axle, marker in (("front", "o"), ("rear", "x")):
            colour = AXLE_COLOURS[axle]
            pts = sel[sel["axle"] == axle]
            if len(pts):
                label = f"{axle}: {pts['machine_kw'].iloc[0]:g} kW {pts['drive'].iloc[0]}"
                ax.scatter(
                    pts["machine_speed_rpm"],
                    pts["machine_torque_nm"],
                    s=4,
                    c=colour,
                    marker=marker,
                    alpha=0.5,
                    label=label,
                    linewidths=0.5,
                )
        ax.set_title(plain(f"{topo}: {motor_map.name}, {kw:g} kW per machine"), fontsize=9)
        ax.set_xlabel("machine speed (rpm)")
        ax.set_ylabel("machine torque (N m)")
        ax.legend(loc="upper right", fontsize=7, markerscale=3)
        fig.colorbar(filled, ax=ax, label="efficiency")
    for ax in list(axes.flat)[len(topologies) :]:
        ax.set_visible(False)
    fig.tight_layout()
    return fig


def operating_points_figure(vehicle: Vehicle, points: pd.DataFrame, path: Path) -> list[Path]:
    """`draw_operating_points` written as PNG and SVG next to `path`; returns both paths."""
    return save(draw_operating_points(vehicle, points), path)
