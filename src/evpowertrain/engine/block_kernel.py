"""The block kernel: blocks of designs side by side over one cycle (placeholder: the reference
kernel, until the vectorised form lands)."""

from __future__ import annotations

from numba import njit

from evpowertrain.engine.cycle_kernel import simulate_batch


@njit(cache=True)
def simulate_blocks(designs, maps, battery, split, steps, out):
    """Every design over the cycle `steps`: fills `out` (no trace)."""
    simulate_batch(designs, maps, battery, split, steps, out)
