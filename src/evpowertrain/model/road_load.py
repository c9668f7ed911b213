"""Vehicle body and road load, eq. (1)-(3), with an optional road grade.

The road load comes in one of two forms: the paper's, from rolling resistance, drag coefficient
and frontal area (eq. 3); or a coast-down curve F = A + B v + C v^2 (N, v in m/s), the form of
every coast-down test and chassis dynamometer. The paper's form is the curve with
A = M g C_r, B = 0 and C = rho C_d A / 2 (`road_load_coefficients`); the engine works on the
curve. On a slope the constant term A scales with cos(theta), as rolling resistance does, and
the grade acts through the mass, M g sin(theta), in both forms.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def wheel_speed_rad_s(speed_mps, wheel_radius_m):
    """Eq. (1): w_w = v / r_w (rad/s)."""
    return speed_mps / wheel_radius_m


@njit(cache=True)
def wheel_torque_nm(force_n, wheel_radius_m):
    """Eq. (2): T_w = F r_w (N m), the total over all wheels."""
    return force_n * wheel_radius_m


@njit(cache=True)
def road_load_n(mass_kg, speed_mps, grade, crr, cda_m2, air_density, gravity):
    """Rolling, aerodynamic and grade forces (N) at a speed, as three values.

    The first two terms of eq. (3): M g C_r + 0.5 rho C_d A v^2, with the rolling term scaled by
    cos(theta) and a grade term M g sin(theta) added for a road of grade tan(theta) (the paper's
    roads are flat). At rest there is no rolling resistance.
    """
    theta = math.atan(grade)
    return road_load_on_slope_n(
        mass_kg, speed_mps, math.cos(theta), math.sin(theta), crr, cda_m2, air_density, gravity
    )


@njit(cache=True)
def road_load_on_slope_n(
    mass_kg, speed_mps, cos_theta, sin_theta, crr, cda_m2, air_density, gravity
):
    """`road_load_n` for a slope angle given by its cosine and sine (the engine computes them
    once per cycle step, not once per design and step)."""
    a_n, b_n_per_mps, c_n_per_mps2 = road_load_coefficients(
        mass_kg, crr, cda_m2, air_density, gravity
    )
    return road_load_curve_n(
        mass_kg, speed_mps, cos_theta, sin_theta, a_n, b_n_per_mps, c_n_per_mps2, gravity
    )


@njit(cache=True)
def road_load_coefficients(mass_kg, crr, cda_m2, air_density, gravity):
    """The paper's road load as a coast-down curve: A = M g C_r (N), B = 0 (N s/m),
    C = rho C_d A / 2 (N s^2/m^2)."""
    return mass_kg * gravity * crr, 0.0, 0.5 * air_density * cda_m2


@njit(cache=True)
def road_load_curve_n(
    mass_kg, speed_mps, cos_theta, sin_theta, a_n, b_n_per_mps, c_n_per_mps2, gravity
):
    """Road load of the curve F = A + B v + C v^2 on a slope, as three values (N): the
    rolling part A cos(theta) + B v (none at rest), the aerodynamic part C v^2 and the climb
    M g sin(theta). Coast-down tests do not split the B term between tyres and air; it is
    counted with rolling."""
    rolling = a_n * cos_theta + b_n_per_mps * speed_mps if speed_mps > 0.0 else 0.0
    aero = c_n_per_mps2 * speed_mps * speed_mps
    climb = mass_kg * gravity * sin_theta
    return rolling, aero, climb


@njit(cache=True)
def tractive_force_n(mass_kg, speed_mps, accel_mps2, grade, crr, cda_m2, air_density, gravity):
    """Eq. (3): F = M g C_r + 0.5 rho C_d A v^2 + M dv/dt (+ M g sin(theta) on a grade), N."""
    rolling, aero, climb = road_load_n(mass_kg, speed_mps, grade, crr, cda_m2, air_density, gravity)
    return mass_kg * accel_mps2 + rolling + aero + climb
