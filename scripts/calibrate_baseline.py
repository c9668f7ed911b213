"""Calibrate the LEAF baseline's one free road-load number on the paper's SM-SA case study.

The paper gives 16.5 kWh/100 km over the CADC for the case-study vehicle (Table 5). The
frontal area of the LEAF is not published, so it is the calibrated quantity: with the measured
drag coefficient (0.32), the top of the usual rolling-resistance range (0.010) and the bottom of
the usual gearbox-efficiency range (0.97), this script finds the frontal area that gives
16.5 kWh/100 km by bisection, and prints the resulting Table 5 row and the NEDC range.

    python scripts/calibrate_baseline.py            # prints the calibrated value
"""

from __future__ import annotations

import argparse

import evpowertrain as evpt

TARGET_KWH_PER_100KM = 16.5  # paper, Table 5, SM-SA / case study


def energy(vehicle, area_m2: float):
    changed = vehicle.with_changes(body={"frontal_area_m2": area_m2})
    row = evpt.evaluate(changed, evpt.default_design(changed, "SM-SA")).iloc[0]
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", type=float, default=TARGET_KWH_PER_100KM)
    args = parser.parse_args()
    vehicle = evpt.load_vehicle()
    low, high = 1.5, 4.0
    while high - low > 1e-4:
        mid = 0.5 * (low + high)
        if energy(vehicle, mid).energy_kwh_per_100km > args.target:
            high = mid
        else:
            low = mid
    row = energy(vehicle, round(high, 3))
    body = vehicle.body
    print(
        f"drag coefficient {body.drag_coefficient}, rolling resistance "
        f"{body.rolling_resistance}, gearbox efficiency {vehicle.gearbox.efficiency}"
    )
    print(f"frontal area for {args.target} kWh/100 km: {high:.4f} m2 (use {round(high, 3)})")
    print(
        f"at {round(high, 3)} m2: energy {row.energy_kwh_per_100km:.3f} kWh/100 km, "
        f"0-100 km/h {row.accel_0_100_s:.2f} s, NEDC range {row.range_nedc_km:.1f} km"
    )


if __name__ == "__main__":
    main()
