"""What numba compiles the block kernels to on the CPU it compiles for: the vector registers a
loop over a block's lanes runs in, and whether LLVM gathers its table look-ups.

The CPU numba compiles for is the host, or the one NUMBA_CPU_NAME names. NUMBA_CPU_FEATURES
gives its instruction sets; left unset beside NUMBA_CPU_NAME, numba takes the host's (so
`NUMBA_CPU_NAME=znver3` alone, on an AVX-512 host, builds AVX-512 code tuned for Zen 3), and
set empty (`NUMBA_CPU_FEATURES=`) it lets LLVM take the named CPU's own (Zen 3: AVX2, no
AVX-512). numba's cache keys its files on both, so builds for two CPUs do not clash.

Two probes, compiled afresh for that CPU, answer the questions in its own terms: a loop over
lane arrays inside a step loop, as the block kernel's are (`probe_arithmetic`: which vector
registers, `vector_form`), and the same with a table look-up whose index is made in a loop of
its own (`probe_lookup`: gathered or not). For the codegen test (tests/test_block_kernel.py)
and the benchmark's description of the machine (benchmarks/throughput.py).
"""

from __future__ import annotations

import math
import re

import numba
import numpy as np
from numba import njit

from evpowertrain.engine.lanes import LANES, lanes, uint32_lanes


def _packed(ops: str) -> dict[str, re.Pattern[str]]:
    """Packed double-precision instructions `ops` (alternatives of a regular expression) on
    each kind of vector register, by its name."""
    return {
        "zmm": re.compile(rf"\bv?(?:{ops})pd\b[^\n]*%zmm"),
        "ymm": re.compile(rf"\bv?(?:{ops})pd\b[^\n]*%ymm"),
        "xmm": re.compile(rf"\bv?(?:{ops})pd\b[^\n]*%xmm"),
        "sve": re.compile(rf"\bf(?:{ops})\s+z\d+\.d\b"),
        "neon": re.compile(rf"\bf(?:{ops})\s+v\d+\.2d\b"),
    }


#: Packed double-precision arithmetic by vector register: x86's xmm (SSE2, 2 doubles), ymm
#: (AVX2, 4) and zmm (AVX-512, 8); ARM NEON's v registers (".2d", 2) and SVE's z registers
#: (".d", a multiple of 2). What a loop over lanes compiles to where LLVM vectorises it; a
#: scalar loop uses none of them.
PACKED = _packed(r"add|sub|mul|div|max|min|sqrt|fn?m(?:add|sub)\d{3}|maxnm|minnm|mla|mls|mad|msb")
#: The packed square root, by vector register.
SQRT = _packed("sqrt")
#: A call to a library function for the square root (which keeps a loop scalar): numba calls
#: one by its address (movabsq $sqrt, %rax; callq *%rax).
SQRT_CALL = re.compile(r"\b(?:call\w*|bl|movabsq)\s[^\n]*\bsqrt\b")
#: A vector gather (each lane's value loaded from an address of its own): AVX2 and AVX-512's
#: vgatherdpd and vgatherqpd, SVE's ld1d with a vector of offsets.
GATHER = re.compile(r"\bvgather[dq]pd\b|\bld1d\s+\{\s*z\d+\.d\s*\},[^\n]*\[[^\n]*z\d+\.d")


def machine_code(kernel, *args) -> str:
    """The machine code of `kernel` (a function, or a numba dispatcher's function) compiled
    afresh for the CPU numba compiles for, at the types of `args` (it runs once on them):
    numba does not show the code of a function it loaded from its cache."""
    fresh = njit(error_model="numpy")(getattr(kernel, "py_func", kernel))
    fresh(*args)
    return fresh.inspect_asm(fresh.signatures[0])


def probe_arithmetic(x, steps, out):
    """The block kernel's shape at its simplest: lane arrays, a step loop, loops over lanes."""
    a, total = lanes(), lanes()
    for j in range(LANES):
        a[j] = x[j]
        total[j] = 0.0
    for k in range(steps.size):
        s = steps[k]
        for j in range(LANES):
            total[j] += a[j] * s + math.sqrt(a[j] * s) / (a[j] + s)
    for j in range(LANES):
        out[j] = total[j]


def probe_lookup(table, x, steps, out):
    """The same with a table look-up, its index made in a loop of its own, as the block
    kernel's are (block_kernel.py)."""
    cell, total = uint32_lanes(), lanes()
    for j in range(LANES):
        total[j] = 0.0
    for k in range(steps.size):
        s = steps[k]
        for j in range(LANES):
            cell[j] = np.uint32(np.int32(x[j] * s))
        for j in range(LANES):
            c = cell[j]
            total[j] += (1.0 - x[j]) * table[c] + x[j] * table[c + np.uint64(1)]
    for j in range(LANES):
        out[j] = total[j]


def probe_code() -> tuple[str, str]:
    """The machine code of `probe_arithmetic` and of `probe_lookup`."""
    x = np.linspace(0.1, 0.9, LANES)
    steps = np.linspace(1.0, 2.0, 5)
    arithmetic = machine_code(probe_arithmetic, x, steps, np.empty(LANES))
    lookup = machine_code(probe_lookup, np.linspace(0.0, 1.0, 8), x, steps, np.empty(LANES))
    return arithmetic, lookup


def vector_form(asm: str) -> str | None:
    """The vector registers (a key of PACKED) that most of the packed arithmetic of `asm`
    uses, or None where it has none."""
    counts = {form: len(pattern.findall(asm)) for form, pattern in PACKED.items()}
    form = max(counts, key=lambda f: counts[f])
    return form if counts[form] > 0 else None


def target() -> dict:
    """The CPU numba compiles for (`cpu`, LLVM's name), where its instruction sets come from
    (`features`: "host", "the CPU's own", or the NUMBA_CPU_FEATURES string), and what the
    probes compile to there: `vector_registers` (a key of PACKED, or None) and `gathers`."""
    import llvmlite.binding as llvm  # type: ignore[import-untyped]  # (comes with numba)

    features = numba.config.CPU_FEATURES
    arithmetic, lookup = probe_code()
    return {
        "cpu": numba.config.CPU_NAME or llvm.get_host_cpu_name(),
        "features": "host" if features is None else (features or "the CPU's own"),
        "vector_registers": vector_form(arithmetic),
        "gathers": bool(GATHER.search(lookup)),
    }
