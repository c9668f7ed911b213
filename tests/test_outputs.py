"""Nothing lost, nothing silently wrong: a run killed while it writes leaves every earlier
output whole, a full disk is one line naming the file, one run at a time writes a folder, and a
finished run is not replaced without --overwrite. The runs are tiny (population 8, 3
generations, one topology); the kill and disk-full tests run `evpt` in a subprocess."""

import json
import os
import random
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from evpowertrain import files
from evpowertrain.cli import run
from evpowertrain.folders import MANIFEST_FILE

TINY = """
name = "tiny-out"
topologies = ["IWM-SA"]
objectives = ["energy", "accel"]
seed = 3
[[constraints]]
metric = "range"
min = 175.0
[algorithm]
population = 8
generations = {generations}
"""

CODE = "from evpowertrain.cli import main; main()"


def _evpt(*args, **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", CODE, *map(str, args)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


def _outputs(folder: Path) -> dict[str, bytes]:
    """Every output file in `folder` by name (not the checkpoints, the lock, the manifest or
    temporaries)."""
    found = {}
    for path in folder.iterdir():
        own = path.name in (files.LOCK_FILE, MANIFEST_FILE)
        if path.is_file() and not own and not path.name.endswith(".tmp"):
            found[path.name] = path.read_bytes()
    return found


def _same(name: str, data: bytes) -> bytes:
    """`data` with what differs between two runs of the same study removed (the run time)."""
    return re.sub(rb"Run time: [0-9.]+ s\.", b"Run time: s.", data) if name == "report.md" else data


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A folder with a study file (tiny.toml) and a finished run of it in `old`."""
    folder = tmp_path_factory.mktemp("outputs")
    (folder / "tiny.toml").write_text(TINY.format(generations=3))
    assert run(["optimise", str(folder / "tiny.toml"), "--out", str(folder / "old")]) == 0
    return folder


def _copy(finished: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(finished / "old", out)
    return out


def test_sigkill_while_writing_leaves_every_output_old_or_new_whole(finished, tmp_path):
    """Rerun the finished study with another seed (--overwrite) and SIGKILL it at a random
    moment after its first output is replaced: each file is the old run's bytes or the
    uninterrupted new run's, never part of one; the lock goes with the killed process."""
    study, old = finished / "tiny.toml", _outputs(finished / "old")
    ref = tmp_path / "ref"  # the uninterrupted new run, and how long its writing takes
    shutil.copytree(finished / "old", ref)
    first = (ref / "fronts.csv").stat().st_ino
    proc = _evpt("optimise", study, "--out", ref, "--seed", 9, "--overwrite")
    while proc.poll() is None and (ref / "fronts.csv").stat().st_ino == first:
        time.sleep(0.005)
    began = time.perf_counter()
    assert proc.wait(timeout=120) == 0, proc.stderr.read()
    writing_s = time.perf_counter() - began
    new = {name: _same(name, data) for name, data in _outputs(ref).items()}
    assert new.keys() == old.keys()
    assert new["fronts.csv"] != old["fronts.csv"] and new["report.md"] != _same(
        "report.md", old["report.md"]
    )

    mixed = 0
    for seed in range(3):
        out = tmp_path / f"killed{seed}"
        shutil.copytree(finished / "old", out)
        first = (out / "fronts.csv").stat().st_ino
        proc = _evpt("optimise", study, "--out", out, "--seed", 9, "--overwrite")
        while proc.poll() is None and (out / "fronts.csv").stat().st_ino == first:
            time.sleep(0.002)
        time.sleep(random.Random(seed).uniform(0.0, 0.6 * writing_s))
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=60) in (-signal.SIGKILL, 0)  # 0: it finished first
        left = _outputs(out)
        assert left.keys() == old.keys()
        states = set()
        for name, data in left.items():
            assert data, f"{name} is empty"
            if _same(name, old[name]) == new[name]:
                continue  # the same in both runs (no_feasible.json): says nothing
            if data == old[name]:
                states.add("old")
            else:
                assert _same(name, data) == new[name], f"{name} is neither old nor new"
                states.add("new")
        mixed += states == {"old", "new"}
        strays = [p.name for p in out.iterdir() if p.name.endswith(".tmp")]
        assert all(re.fullmatch(r"\..+\.[0-9a-f]{8}\.tmp", name) for name in strays)
        with files.folder_lock(out):  # the OS released the killed run's lock
            assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]  # strays removed
    assert mixed >= 1, "no kill landed while the outputs were being written"


def test_a_full_disk_during_sweep_is_one_line_naming_the_file(finished, tmp_path):
    """`evpt sweep` under a file-size limit (the write gets EFBIG): status 2, one line naming
    the file it could not write (the first too big: the manifest, the journal of finished
    chunks or sweep_front.csv) and the cause, the earlier sweep_front.csv unchanged, no
    temporary left."""
    study, out = finished / "tiny.toml", tmp_path / "sweep"
    args = ["sweep", str(study), "--topology", "IWM-SA", "--out", str(out)]
    assert run([*args, "--points", "3"]) == 0
    before = (out / "sweep_front.csv").read_bytes()
    assert len(before) > 400

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (400, 400))

    proc = _evpt(*args, "--points", 4, preexec_fn=limit)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 2
    named = r"(sweep_front\.csv|evpt-manifest\.json|checkpoints/sweep__\S+/\S+)"
    assert re.fullmatch(f"error: cannot write {re.escape(str(out))}/{named}: File too large\n", err)
    assert (out / "sweep_front.csv").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [files.LOCK_FILE, MANIFEST_FILE, "checkpoints", "sweep_front.csv", "sweep_study.json"]
    )
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]


def test_a_second_run_into_a_folder_in_use_is_refused(finished, tmp_path, capsys):
    """A run into a folder another run writes exits 2 naming that process; the first run
    finishes unharmed."""
    study = tmp_path / "longer.toml"
    study.write_text(TINY.format(generations=12))
    out = tmp_path / "busy"
    first = _evpt("optimise", study, "--out", out)
    lock = out / files.LOCK_FILE
    while first.poll() is None and f"pid {first.pid}" not in (
        lock.read_text() if lock.exists() else ""
    ):
        time.sleep(0.005)
    assert run(["optimise", str(study), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert re.fullmatch(
        rf"error: {out} is in use by evpt optimise {re.escape(str(study))} \(pid {first.pid}\) "
        r"since \d{4}-\d\d-\d\d "
        r"\d\d:\d\d:\d\d\S*; wait for it or choose another --out\n",
        err,
    ), err
    assert first.wait(timeout=120) == 0, first.stderr.read()
    saved = json.loads((out / "study.json").read_text())
    assert saved["algorithm"]["generations"] == 12 and (out / "report.md").is_file()


@pytest.mark.parametrize("command", ["optimise", "report", "sweep"])
def test_every_command_that_writes_a_run_folder_takes_its_lock(finished, tmp_path, command, capsys):
    out = _copy(finished, tmp_path)
    study = str(finished / "tiny.toml")
    args = {
        "optimise": ["optimise", study, "--out", str(out), "--resume"],
        "report": ["report", str(out)],
        "sweep": ["sweep", study, "--topology", "IWM-SA", "--points", "3", "--out", str(out)],
    }[command]
    before = _outputs(out)
    with files.folder_lock(out):
        assert run(args) == 2
    assert f"{out} is in use by evpt (pid {os.getpid()}) since" in capsys.readouterr().err
    assert _outputs(out) == before


def test_a_rerun_into_a_finished_folder_is_refused(finished, tmp_path, capsys):
    out = _copy(finished, tmp_path)
    before = _outputs(out)
    assert run(["optimise", str(finished / "tiny.toml"), "--out", str(out)]) == 2
    assert capsys.readouterr().err == (
        f"error: {out} holds a finished run of study 'tiny-out'; "
        "use --resume to continue it or --overwrite to replace it\n"
    )
    assert (
        run(["optimise", str(finished / "tiny.toml"), "--out", str(out), "--resume", "--overwrite"])
        == 2
    )
    assert "--resume and --overwrite do not go together" in capsys.readouterr().err
    # killed before its outputs: its manifest says it is still running
    manifest = out / MANIFEST_FILE
    manifest.write_text(manifest.read_text().replace('"finished"', '"running"'))
    (out / "fronts.csv").unlink()
    assert run(["optimise", str(finished / "tiny.toml"), "--out", str(out)]) == 2
    assert capsys.readouterr().err == (
        f"error: {out} holds an unfinished (stopped) run of study 'tiny-out'; "
        "use --resume to continue it or --overwrite to start again\n"
    )
    del before["fronts.csv"]
    assert _outputs(out) == before


def test_overwrite_starts_clean(finished, tmp_path):
    """--overwrite removes the earlier run's checkpoints and the outputs it does not write
    again (the manifest lists them), and nothing else: a user's file in the folder stays."""
    out = _copy(finished, tmp_path)
    stale = out / "checkpoints" / "stale__SM-SA.ckpt"
    stale.write_bytes(b"an earlier run's")
    old_table = out / "an_old_optimum.csv"
    old_table.write_text("an earlier run's optimum table")
    manifest = json.loads((out / MANIFEST_FILE).read_text())
    manifest["files"] += ["checkpoints/stale__SM-SA.ckpt", "an_old_optimum.csv"]
    (out / MANIFEST_FILE).write_text(json.dumps(manifest))
    mine = out / "checkpoints" / "notes.txt"
    mine.write_text("a user's")
    assert (
        run(
            [
                "optimise",
                str(finished / "tiny.toml"),
                "--out",
                str(out),
                "--seed",
                "4",
                "--overwrite",
            ]
        )
        == 0
    )
    assert not stale.exists() and not old_table.exists()
    assert mine.read_text() == "a user's"
    assert json.loads((out / "study.json").read_text())["seed"] == 4
    assert (out / "fronts.csv").read_bytes() != (finished / "old" / "fronts.csv").read_bytes()


@pytest.mark.parametrize(
    "args",
    [
        ["optimise", "{study}", "--out", "{out}"],
        ["study", "paper", "--out", "{out}"],
        ["study", "fixed-power", "--out", "{out}"],
        ["sweep", "{study}", "--topology", "IWM-SA", "--out", "{out}"],
    ],
)
def test_an_empty_out_or_a_file_is_refused(finished, tmp_path, args, capsys):
    study = str(finished / "tiny.toml")
    file = tmp_path / "a-file"
    file.write_text("keep")
    for out, message in [
        ("", "Invalid value for '--out': an empty path is not allowed"),
        (str(file), f"--out = '{file}' is not allowed: a folder (this is a file)"),
        (str(file / "sub"), f"a folder ({file} is a file)"),
    ]:
        assert run([a.format(study=study, out=out) for a in args]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and message in err and err.count("\n") == 1, err
    assert file.read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]
