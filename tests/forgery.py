"""Runs of a tiny study and their checkpoints, genuine and forged, for the checkpoint tests
(tests/test_checkpoints.py, tests/test_hostile_checkpoints.py)."""

import hashlib
import io
import json
import shutil
import zipfile
from importlib import resources
from pathlib import Path

import numpy as np

from evpowertrain.cli import run

TINY = """
name = "tiny"
vehicle = "car.toml"
topologies = ["SM-SA", "IWM-SA"]
objectives = ["energy", "accel"]
seed = 3
[algorithm]
population = 10
generations = 4
checkpoint_every = 1
"""


def tiny_study(folder: Path, loss_factor: float = 1.0, study_text: str = TINY) -> Path:
    """A tiny study (`study_text`) in `folder` whose vehicle reads its central map from
    maps/machine.json (the packaged LEAF map, losses x `loss_factor`). Returns the study
    file."""
    data = resources.files("evpowertrain") / "data"
    write_map(folder, loss_factor)
    text = (data / "leaf_baseline.toml").read_text()
    assert 'map_file = "leaf_em57.json"' in text
    (folder / "car.toml").write_text(text.replace("leaf_em57.json", "maps/machine.json"))
    (folder / "s.toml").write_text(study_text)
    return folder / "s.toml"


def write_map(folder: Path, loss_factor: float) -> None:
    raw = json.loads((resources.files("evpowertrain") / "data/maps/leaf_em57.json").read_text())
    raw["loss_w"] = [[w * loss_factor for w in row] for row in raw["loss_w"]]
    (folder / "maps").mkdir(parents=True, exist_ok=True)
    (folder / "maps" / "machine.json").write_text(json.dumps(raw))


def contents(out: Path) -> dict[Path, bytes]:
    """Every file of a results folder but the folder lock (which each locked run rewrites)."""
    return {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != ".evpt.lock"}


def refused(study_file: Path, out: Path, capsys) -> str:
    """Run --resume, which must fail with one line and exit status 2, writing no result."""
    before = contents(out)
    capsys.readouterr()
    assert run(["optimise", str(study_file), "--out", str(out), "--resume"]) == 2
    _, err = capsys.readouterr()
    assert err.count("\n") == 1 and err.startswith("error: ")
    assert contents(out) == before  # ran nothing
    return err


def copy_run(finished, tmp_path) -> tuple[Path, Path]:
    study_file, out = finished
    shutil.copytree(study_file.parent, tmp_path / "run")
    return tmp_path / "run" / "s.toml", tmp_path / "run" / "out"


def forged(original: bytes, arrays: dict[str, np.ndarray], pickled: bool = False) -> bytes:
    """`original` with its payload replaced by `arrays` and a header that vouches for it (the
    right checksum and fingerprint): what someone who can write the folder could make."""
    header = json.loads(original.split(b"\n", 1)[0])
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, array in arrays.items():
            with archive.open(f"{name}.npy", "w") as member:
                np.lib.format.write_array(member, array, allow_pickle=pickled)
    payload = buffer.getvalue()
    header["payload_bytes"] = len(payload)
    header["payload_sha256"] = hashlib.sha256(payload).hexdigest()
    line = json.dumps(header, sort_keys=True, separators=(",", ":")).encode()
    return line + b"\n" + payload


def arrays_of(original: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(original.split(b"\n", 1)[1]), allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def checked(path: Path, study_file: Path, topo: str = "SM-SA") -> None:
    """Check `path` as the resume of `topo` in the tiny study would (`check_checkpoint`)."""
    from evpowertrain.optimisation.nsga2 import check_checkpoint
    from evpowertrain.optimisation.run import fingerprint, hv_scale, problem_for
    from evpowertrain.optimisation.study import load_study

    study = load_study(study_file)
    case = study.cases[0]
    problem = problem_for(study, case, topo)
    algorithm = study.algorithm
    check_checkpoint(
        path,
        fingerprint(study, case, topo),
        problem,
        algorithm.population,
        algorithm.generations,
        *hv_scale(study),
    )
