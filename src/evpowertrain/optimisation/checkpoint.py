"""Checkpoints of an NSGA-II run as data only: no pickle, nothing in a file can run code.

A checkpoint file `<name>.ckpt` is one line of JSON, the header, then the payload: an `.npz`
archive (as numpy's `np.savez` writes it, uncompressed, read back with `allow_pickle=False`)
of plain numeric arrays. The header, in canonical form (sorted keys, no spaces), is

    {"fingerprint":"…","format":"evpowertrain.checkpoint/2","generation":7,
     "payload_bytes":18210,"payload_sha256":"…"}

`read` checks a file before it uses anything of it, in this order: its name, its size, the
header (strict JSON, exactly these keys and types, in canonical form), the format version, the
payload's length and SHA-256, the fingerprint of the run; only then does it open the archive
(stored members only, no more than `MAX_BYTES` unpacked) and check every array's dtype and
shape against the problem, then its values (`_check_values`): finite where a run's are, every
design within the design space's bounds (whole cells where a variable is whole), the front
non-dominated, sorted and distinct as `pareto.merge` leaves it, the ranks those of the
population's non-dominated sorting, the history counting as a run counts, the hypervolume scale
the study's (or, where the run took its own, finite with ideal < nadir and no worse than the
front's best) and the last generation's hypervolume that of the front. Any failure is one
`EvptError` line naming the file and the fault.

The checksum tells damage from a whole file, not a forged one from a file evpowertrain wrote:
anyone who can write the folder can also recompute it. What the values mean is checked where
the problem is known: `nsga2.check_checkpoint` evaluates the front and the population again and
refuses the file unless they give its objectives and constraint values bit for bit.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from evpowertrain.errors import EvptError
from evpowertrain.files import write_bytes
from evpowertrain.optimisation.pareto import hypervolume, non_dominated

FORMAT = "evpowertrain.checkpoint/2"
SUFFIX = ".ckpt"
#: A checkpoint's file name: letters, digits, '_' and '-', then the suffix.
NAME = re.compile(r"[A-Za-z0-9_\-]+\.ckpt")
#: The largest checkpoint read (a front of a million 3-objective designs is ~64 MB).
MAX_BYTES = 256 * 2**20
MAX_HEADER_BYTES = 4096
HEADER_KEYS = {
    "format": str,
    "fingerprint": str,
    "generation": int,
    "payload_bytes": int,
    "payload_sha256": str,
}
HISTORY_INT = ("generation", "generations", "evaluations", "front_size")
HISTORY_FLOAT = ("feasible_share", "hypervolume")
_MASK64 = (1 << 64) - 1


@dataclass(frozen=True)
class Expected:
    """What a checkpoint of one run must fit: its problem's objectives and constraints, its
    design space (variable `names`, `lower` and `upper` bounds, the `integer` ones), its
    population and generations, and the hypervolume scale the study fixes (`ideal`, `nadir`;
    None: the run takes its own from its first feasible generation)."""

    n_obj: int
    n_constr: int
    population: int
    generations: int
    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    integer: np.ndarray
    ideal: np.ndarray | None = None
    nadir: np.ndarray | None = None

    @property
    def n_var(self) -> int:
        return len(self.names)


@dataclass(frozen=True)
class Checkpoint:
    """One run after `generation` generations.

    The population as pymoo holds it (`pop_x` designs, `pop_f` objectives, `pop_g` constraint
    values, `pop_cv` (n, 1) violations, `pop_rank` and `pop_crowding` from the last survival,
    `pop_born` the generation each design was made in); the archive (`front_x`, `front_f`:
    the non-dominated set of every feasible design evaluated so far); the hypervolume scale
    (`ideal`, `nadir`, None until a generation had a feasible design); the design closest to
    feasibility while there is none (`closest_x`, `closest_g`); the history by column; and the
    random generator's PCG64 state (`bit_generator.state` of numpy)."""

    fingerprint: str
    generation: int
    pop_x: np.ndarray
    pop_f: np.ndarray
    pop_g: np.ndarray
    pop_cv: np.ndarray
    pop_rank: np.ndarray
    pop_crowding: np.ndarray
    pop_born: np.ndarray
    front_x: np.ndarray
    front_f: np.ndarray
    ideal: np.ndarray | None
    nadir: np.ndarray | None
    closest_x: np.ndarray | None
    closest_g: np.ndarray | None
    history: dict[str, np.ndarray]
    rng_state: dict


def write(path: Path, checkpoint: Checkpoint) -> None:
    """Write `checkpoint` to `path` atomically (a kill leaves the previous file whole)."""
    write_encoded(path, encode(checkpoint))


def encode(checkpoint: Checkpoint) -> bytes:
    """The bytes of the checkpoint file of `checkpoint` (the same run, the same bytes)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED) as archive:  # as np.savez writes
        for name, array in _arrays(checkpoint).items():
            # A ZipInfo of its own dates the member 1980-01-01: the same run, the same bytes.
            with archive.open(zipfile.ZipInfo(f"{name}.npy"), "w") as member:
                np.lib.format.write_array(member, array, allow_pickle=False)
    payload = buffer.getvalue()
    header = {
        "format": FORMAT,
        "fingerprint": checkpoint.fingerprint,
        "generation": checkpoint.generation,
        "payload_bytes": len(payload),
        "payload_sha256": hashlib.sha256(payload).hexdigest(),
    }
    return _canonical(header) + b"\n" + payload


def write_encoded(path: Path, data: bytes) -> None:
    """Write a checkpoint's bytes (`encode`; e.g. sent from a worker) to `path` atomically."""
    if not NAME.fullmatch(path.name):
        raise EvptError(f"checkpoint {path}: not a checkpoint name (letters, digits, _ -, .ckpt)")
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes(path, data)


def refused(path: Path, what: str) -> EvptError:
    """The one-line error for the checkpoint `path`, which is `what`."""
    return EvptError(f"checkpoint {path}: {what}; delete it or run without --resume")


def read(path: Path, fingerprint: str, expected: Expected) -> Checkpoint:
    """The checkpoint in `path` of the run `fingerprint` that fits `expected` (its problem,
    design space and settings); EvptError if it is anything else, damaged, or holds what no
    run of that problem writes (nothing of it is used then)."""
    n_var, n_obj, n_constr = expected.n_var, expected.n_obj, expected.n_constr
    population = expected.population

    def fail(what: str) -> EvptError:
        return refused(path, what)

    if not NAME.fullmatch(path.name):
        raise fail("not a checkpoint file name (letters, digits, _ and -, then .ckpt)")
    try:
        if path.is_symlink() or not path.is_file():
            raise fail("not a regular file")
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise fail(f"{size} bytes, more than the {MAX_BYTES} a checkpoint may hold")
        with open(path, "rb") as fh:
            data = fh.read(MAX_BYTES + 1)
    except OSError as exc:
        raise fail(f"cannot be read ({exc.strerror or exc.__class__.__name__})") from None
    end = data.find(b"\n", 0, MAX_HEADER_BYTES)
    if end < 0:
        raise fail("no header line (the file is damaged or not a checkpoint)")
    header = _header(data[:end], fail)
    payload = data[end + 1 :]
    if len(payload) != header["payload_bytes"]:
        raise fail(
            f"payload of {len(payload)} bytes, the header says {header['payload_bytes']} "
            "(the file is truncated or damaged)"
        )
    if hashlib.sha256(payload).hexdigest() != header["payload_sha256"]:
        raise fail("checksum mismatch (the file is damaged)")
    if header["fingerprint"] != fingerprint:
        raise fail("written by a different study or settings")
    arrays = _payload(payload, fail)
    generation = header["generation"]
    n_pop = len(arrays["pop_x"])
    n_front = len(arrays["front_x"])
    shapes = {
        "pop_x": (n_pop, n_var),
        "pop_f": (n_pop, n_obj),
        "pop_g": (n_pop, n_constr),
        "pop_cv": (n_pop, 1),
        "pop_rank": (n_pop,),
        "pop_crowding": (n_pop,),
        "pop_born": (n_pop,),
        "front_x": (n_front, n_var),
        "front_f": (n_front, n_obj),
        "ideal": ((n_obj,), (0,)),
        "nadir": ((n_obj,), (0,)),
        "closest_x": ((n_var,), (0,)),
        "closest_g": ((n_constr,), (0,)),
        "rng_state": (6,),
        **{f"history_{k}": (generation,) for k in (*HISTORY_INT, *HISTORY_FLOAT)},
    }
    for name, shape in shapes.items():
        allowed = shape if isinstance(shape[0], tuple) else (shape,)
        if arrays[name].shape not in allowed:
            raise fail(
                f"{name} has shape {arrays[name].shape}, expected {' or '.join(map(str, allowed))}"
            )
    if not 1 <= n_pop <= population:
        raise fail(f"a population of {n_pop}, expected 1 to {population}")
    if generation < 1 or not np.array_equal(
        arrays["history_generation"], np.arange(1, generation + 1)
    ):
        raise fail(f"its history does not number generations 1 to {generation}")
    for pair in (("ideal", "nadir"), ("closest_x", "closest_g")):
        if len({arrays[k].size == 0 for k in pair}) != 1:
            raise fail(f"{pair[0]} and {pair[1]} must be both given or both empty")
    if (arrays["pop_rank"] < -1).any():
        raise fail("pop_rank holds a rank below -1")
    rng = [int(v) for v in arrays["rng_state"]]
    if rng[4] not in (0, 1) or rng[5] > 0xFFFFFFFF:
        raise fail("rng_state is not a PCG64 state")
    _check_values(arrays, generation, expected, fail)
    return Checkpoint(
        fingerprint=header["fingerprint"],
        generation=generation,
        **{k: arrays[k] for k in shapes if k.startswith(("pop_", "front_"))},
        ideal=_optional(arrays["ideal"]),
        nadir=_optional(arrays["nadir"]),
        closest_x=_optional(arrays["closest_x"]),
        closest_g=_optional(arrays["closest_g"]),
        history={k: arrays[f"history_{k}"] for k in (*HISTORY_INT, *HISTORY_FLOAT)},
        rng_state={
            "bit_generator": "PCG64",
            "state": {"state": (rng[0] << 64) | rng[1], "inc": (rng[2] << 64) | rng[3]},
            "has_uint32": rng[4],
            "uinteger": rng[5],
        },
    )


# ---- the values ----


def _check_values(a: dict[str, np.ndarray], generation: int, e: Expected, fail) -> None:
    """Refuse arrays (of the right shapes) that no run of the problem `e` writes."""
    _finite(a, fail)
    pop_x, front_x, front_f = a["pop_x"], a["front_x"], a["front_f"]
    for name in ("pop_x", "front_x", "closest_x"):
        _in_space(name, a[name].reshape(-1, e.n_var), e, fail)
    if len(np.unique(pop_x, axis=0)) != len(pop_x):
        raise fail("pop_x holds a design twice (NSGA-II keeps each once)")
    if not np.array_equal(np.unique(front_x, axis=0), front_x):
        raise fail("front_x is not sorted by design with each once, as a run's front is")
    if len(non_dominated(front_f)) != len(front_f):
        raise fail("front_f holds a dominated design: not a front")
    _check_population(a, generation, fail)
    _check_history(a, generation, e, fail)
    _check_scale(a, e, fail)


def _finite(a: dict[str, np.ndarray], fail) -> None:
    """Designs, objectives, the scale and the history's shares and hypervolumes finite; the
    constraint values and violations never NaN (a run maps a missing value to a number)."""
    names = ("pop_x", "pop_f", "front_x", "front_f", "ideal", "nadir", "closest_x")
    for name in (*names, "history_feasible_share", "history_hypervolume"):
        bad = ~np.isfinite(a[name])
        if bad.any():
            raise fail(f"{_at(name, bad)} is {a[name][bad][0]}, not a finite number")
    for name in ("pop_g", "pop_cv", "closest_g"):
        bad = np.isnan(a[name])
        if bad.any():
            raise fail(f"{_at(name, bad)} is NaN")
    if (a["pop_cv"] < 0).any():
        raise fail(f"{_at('pop_cv', a['pop_cv'] < 0)} is negative: not a violation")


def _at(name: str, bad: np.ndarray) -> str:
    """Where the first True of `bad` is in array `name`: its design, or its generation."""
    k = int(np.argwhere(bad)[0][0])
    if name.startswith("history_"):
        return f"{name} of generation {k + 1}"
    return f"{name} of design {k}" if bad.ndim == 2 else f"{name}[{k}]"


def _in_space(name: str, x: np.ndarray, e: Expected, fail) -> None:
    """Every row of `x` within the bounds of the design space, whole where it must be."""
    outside = (x < e.lower) | (x > e.upper)
    if outside.any():
        row, col = (int(v) for v in np.argwhere(outside)[0])
        raise fail(
            f"{name} design {row} has {e.names[col]} = {x[row, col]:g}, outside the design "
            f"space ({e.lower[col]:g} to {e.upper[col]:g})"
        )
    whole = x[:, e.integer]
    fractional = whole != np.round(whole)
    if fractional.any():
        row, col = (int(v) for v in np.argwhere(fractional)[0])
        column = np.flatnonzero(e.integer)[col]
        raise fail(f"{name} design {row} has {e.names[column]} = {whole[row, col]:g}, not whole")


def _check_population(a: dict[str, np.ndarray], generation: int, fail) -> None:
    """Ranks and crowding as pymoo's survival leaves them: the feasible designs ranked by
    non-dominated sorting of their objectives, each with a crowding distance (>= 0, infinite
    at a front's ends); the infeasible unranked (-1) and without one (NaN); each design made
    in a generation of the run."""
    rank, crowding, born = a["pop_rank"], a["pop_crowding"], a["pop_born"]
    feasible = a["pop_cv"][:, 0] <= 0
    if not np.array_equal(rank < 0, ~feasible):
        k = int(np.argmax((rank < 0) != ~feasible))
        raise fail(
            f"pop_rank of design {k} is {rank[k]}, but the design is "
            f"{'feasible (ranked from 0)' if feasible[k] else 'infeasible (unranked, -1)'}"
        )
    expected = np.full(len(rank), -1)
    if feasible.any():
        fronts = NonDominatedSorting().do(a["pop_f"][feasible])
        index = np.flatnonzero(feasible)
        for r, front in enumerate(fronts):
            expected[index[front]] = r
    if not np.array_equal(rank, expected):
        k = int(np.argmax(rank != expected))
        raise fail(
            f"pop_rank of design {k} is {rank[k]}; the sorting of the population's objectives "
            f"ranks it {expected[k]}"
        )
    if not np.array_equal(np.isnan(crowding), rank < 0) or (crowding < 0).any():
        raise fail("pop_crowding is not a crowding distance for each ranked design (>= 0)")
    if ((born < 1) | (born > generation)).any():
        k = int(np.argmax((born < 1) | (born > generation)))
        raise fail(f"pop_born of design {k} is {born[k]}, not a generation 1 to {generation}")


def _check_history(a: dict[str, np.ndarray], generation: int, e: Expected, fail) -> None:
    """The history as a run of `e` records it: generation `generation` of its `generations`,
    evaluations counted up (at least the population and the front evaluated), shares of
    feasible designs 0-1 and front sizes ending at the front's; the front empty exactly while
    no generation had a feasible design, and a closest infeasible design recorded exactly
    when some generation had none."""
    if generation > e.generations or (a["history_generations"] != e.generations).any():
        raise fail(f"its history is not of a run of {e.generations} generations")
    evaluations, share = a["history_evaluations"], a["history_feasible_share"]
    sizes = a["history_front_size"]
    if (evaluations < 1).any() or (np.diff(evaluations) < 0).any():
        raise fail("history_evaluations is not a count that never falls")
    if evaluations[-1] < max(len(a["pop_x"]), len(a["front_x"])):
        raise fail("history_evaluations counts fewer designs than the population or front hold")
    if ((share < 0) | (share > 1)).any():
        raise fail("history_feasible_share is not a share from 0 to 1")
    if (sizes < 0).any() or sizes[-1] != len(a["front_x"]):
        raise fail(f"history_front_size ends at {sizes[-1]}, its front holds {len(a['front_x'])}")
    if not np.array_equal(sizes > 0, np.cumsum(share > 0) > 0):
        raise fail("history_front_size is not 0 exactly until a generation had a feasible design")
    if (a["closest_x"].size > 0) != bool((share == 0).any()):
        raise fail(
            "closest_x (the design closest to feasibility) is not recorded exactly when a "
            "generation had no feasible design"
        )
    if a["closest_g"].size and not (a["closest_g"] > 0).any():
        raise fail("closest_g violates no constraint: not an infeasible design")
    if (a["history_hypervolume"] < 0).any():
        raise fail("history_hypervolume is negative")


def _check_scale(a: dict[str, np.ndarray], e: Expected, fail) -> None:
    """The hypervolume scale: the study's when it fixes one; else absent exactly while the
    front is empty, with ideal < nadir and the front's best no worse than the ideal (the
    first feasible generation's best, which the front can only improve on). The last
    generation's hypervolume is the front's on that scale (0 without one)."""
    ideal, nadir, front_f = a["ideal"], a["nadir"], a["front_f"]
    if e.ideal is not None and e.nadir is not None:
        if not (np.array_equal(ideal, e.ideal) and np.array_equal(nadir, e.nadir)):
            raise fail("ideal and nadir are not the study's [hypervolume] scale")
    elif (ideal.size > 0) != (len(front_f) > 0):
        raise fail("ideal and nadir are not given exactly when the front holds a design")
    elif ideal.size and not ((ideal < nadir).all() and (front_f.min(axis=0) <= ideal).all()):
        raise fail(
            "ideal and nadir are not a scale the run took (ideal < nadir, and the ideal no "
            "better than the front's best: the run's first feasible designs are in or behind it)"
        )
    last = float(a["history_hypervolume"][-1])
    expected = hypervolume(front_f, ideal, nadir) if ideal.size else 0.0
    if last != expected:
        raise fail(f"history_hypervolume ends at {last!r}, the front's is {expected!r}")


# ---- the payload's arrays ----

_FLOAT = np.dtype("<f8")
_INT = np.dtype("<i8")
_UINT = np.dtype("<u8")
DTYPES = {
    **dict.fromkeys(("pop_x", "pop_f", "pop_g", "pop_cv", "pop_crowding"), _FLOAT),
    **dict.fromkeys(("pop_rank", "pop_born"), _INT),
    **dict.fromkeys(("front_x", "front_f", "ideal", "nadir", "closest_x", "closest_g"), _FLOAT),
    "rng_state": _UINT,
    **{f"history_{k}": _INT for k in HISTORY_INT},
    **{f"history_{k}": _FLOAT for k in HISTORY_FLOAT},
}


def _arrays(c: Checkpoint) -> dict[str, np.ndarray]:
    state = c.rng_state
    if state["bit_generator"] != "PCG64":
        raise ValueError(f"cannot save a {state['bit_generator']} generator")
    s, inc = state["state"]["state"], state["state"]["inc"]
    rng = [s >> 64, s & _MASK64, inc >> 64, inc & _MASK64, state["has_uint32"], state["uinteger"]]
    values = {
        "pop_x": c.pop_x,
        "pop_f": c.pop_f,
        "pop_g": c.pop_g,
        "pop_cv": c.pop_cv,
        "pop_rank": c.pop_rank,
        "pop_crowding": c.pop_crowding,
        "pop_born": c.pop_born,
        "front_x": c.front_x,
        "front_f": c.front_f,
        "ideal": _or_empty(c.ideal),
        "nadir": _or_empty(c.nadir),
        "closest_x": _or_empty(c.closest_x),
        "closest_g": _or_empty(c.closest_g),
        "rng_state": np.array(rng, dtype=np.uint64),
        **{f"history_{k}": v for k, v in c.history.items()},
    }
    return {k: np.ascontiguousarray(values[k], dtype=DTYPES[k]) for k in DTYPES}


def _or_empty(a: np.ndarray | None) -> np.ndarray:
    return np.zeros(0) if a is None else a


def _optional(a: np.ndarray) -> np.ndarray | None:
    return None if a.size == 0 else a


def _payload(payload: bytes, fail) -> dict[str, np.ndarray]:
    """The arrays of a checksummed payload: every member stored (not compressed, so no
    member unpacks to more than the file holds), each a plain array of the expected dtype."""
    try:
        with zipfile.ZipFile(io.BytesIO(payload)) as archive:
            infos = archive.infolist()
        names = sorted(i.filename for i in infos)
        if names != sorted(f"{k}.npy" for k in DTYPES):
            raise fail(f"its arrays are {names}, not those of a checkpoint")
        if any(i.compress_type != zipfile.ZIP_STORED for i in infos):
            raise fail("its arrays are compressed, which evpowertrain never writes")
        with np.load(io.BytesIO(payload), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in DTYPES}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise fail(f"its arrays cannot be read ({exc})") from None
    for name, dtype in DTYPES.items():
        if arrays[name].dtype != dtype:
            raise fail(f"{name} is of dtype {arrays[name].dtype}, expected {dtype}")
    return arrays


# ---- the header ----


def _canonical(header: dict) -> bytes:
    return json.dumps(header, sort_keys=True, separators=(",", ":"), ensure_ascii=True).encode()


def _header(line: bytes, fail) -> dict:
    """The header line, parsed strictly: canonical JSON of exactly `HEADER_KEYS`."""

    def unique(pairs):
        keys = [k for k, _ in pairs]
        if len(set(keys)) != len(keys):
            raise ValueError("a key is repeated")
        return dict(pairs)

    def no_constant(name):
        raise ValueError(f"{name} is not JSON")

    try:
        header = json.loads(
            line.decode("ascii"), object_pairs_hook=unique, parse_constant=no_constant
        )
    except (UnicodeDecodeError, ValueError):
        raise fail("its header is not JSON (the file is damaged or not a checkpoint)") from None
    if not isinstance(header, dict) or not isinstance(header.get("format"), str):
        raise fail("its header names no format (not a checkpoint)")
    if header["format"] != FORMAT:
        raise fail(f"format {header['format']!r}, expected {FORMAT!r}")
    if set(header) != set(HEADER_KEYS):
        raise fail(f"its header has keys {sorted(header)}, expected {sorted(HEADER_KEYS)}")
    for key, kind in HEADER_KEYS.items():
        value = header[key]
        if type(value) is not kind or (isinstance(value, int) and value < 0):
            raise fail(
                f"header {key} = {value!r} is not a {'count' if kind is int else kind.__name__}"
            )
    if not re.fullmatch(r"[0-9a-f]{64}", header["payload_sha256"]):
        raise fail("header payload_sha256 is not a SHA-256 digest")
    if _canonical(header) != line:
        raise fail("its header is not in canonical form (the file is damaged)")
    return header
