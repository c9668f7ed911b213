#!/usr/bin/env bash
# Regenerate the packaged fitted LEAF EM57 maps and their fit reports from the reference data
# in scripts/reference-maps/ (PROVENANCE.md there): one loss model fitted to the digitised
# motor x inverter efficiency and the finite-element loss split, written with the rating's
# constant-power envelope at the machine's measured peak power (the default), at its
# nameplate 80 kW, and with the car's digitised voltage-limited envelope.
# Deterministic: running it again gives the same files (tests/test_map_fit.py checks the maps).
# Usage: scripts/make_leaf_maps.sh   (from anywhere; EVPT=path/to/evpt to choose the command)
set -euo pipefail
cd "$(dirname "$0")/.."
EVPT="${EVPT:-evpt}"

"$EVPT" map fit scripts/reference-maps/leaf_em57.toml \
    --out src/evpowertrain/data/maps/leaf_em57.json \
    --report docs/figures/leaf_em57_fit --overwrite
"$EVPT" map fit scripts/reference-maps/leaf_em57_nameplate.toml \
    --out src/evpowertrain/data/maps/leaf_em57_nameplate.json \
    --report docs/figures/leaf_em57_nameplate_fit --overwrite
"$EVPT" map fit scripts/reference-maps/leaf_em57_voltage_limited.toml \
    --out src/evpowertrain/data/maps/leaf_em57_voltage_limited.json \
    --report docs/figures/leaf_em57_voltage_limited_fit --overwrite
