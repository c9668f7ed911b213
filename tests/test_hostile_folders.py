"""Hostile and careless output folders: links planted inside them, a user's own files in them,
another command's results, forged manifests. No command writes or removes a file outside its
folder or through a link, replaces a file it did not write, or mixes two studies' results; each
refusal is one line and exit status 2, with the folder as it was.

The runs are tiny (one topology, population 8, 3 generations) and share one finished run."""

import json
import os
import shutil
from pathlib import Path

import pytest

from evpowertrain import files
from evpowertrain.cli import run
from evpowertrain.errors import EvptError
from evpowertrain.folders import MANIFEST_FILE, claim, read_manifest

TINY = """
name = "tiny-guard"
topologies = ["IWM-SA"]
objectives = ["energy", "accel"]
seed = 3
{constraint}
[algorithm]
population = 8
generations = 3
checkpoint_every = 1
[[optima]]
name = "quick"
minimise = "energy"
constraints = [{{ metric = "accel", max = 12.0 }}]
"""
RANGE = '[[constraints]]\nmetric = "range"\nmin = {km}\n'
LEAF_SPEC = Path(__file__).parents[1] / "scripts" / "reference-maps" / "leaf_em57.toml"


def _study(folder: Path, name: str = "tiny.toml", km: float = 175.0, **changes) -> Path:
    text = TINY.format(constraint=RANGE.format(km=km))
    for old, new in changes.items():
        text = text.replace(old, new)
    path = folder / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A folder holding tiny.toml, other.toml (another study) and `old`, a finished run."""
    folder = tmp_path_factory.mktemp("guard")
    _study(folder)
    _study(folder, "other.toml", km=150.0, **{"tiny-guard": "other-study"})
    assert run(["optimise", str(folder / "tiny.toml"), "--out", str(folder / "old")]) == 0
    return folder


def _tree(folder: Path) -> dict[str, bytes | str]:
    """Every entry under `folder` (not following links): a file's bytes, a link's target."""
    out: dict[str, bytes | str] = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in [*dirnames, *filenames]:
            path = Path(dirpath) / name
            rel = str(path.relative_to(folder))
            if path.is_symlink():
                out[rel] = f"-> {os.readlink(path)}"
            elif path.is_file() and name != files.LOCK_FILE:
                out[rel] = path.read_bytes()
    return out


def _refused(args: list[str], capsys, *needles: str) -> str:
    capsys.readouterr()
    assert run([str(a) for a in args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    flat = " ".join(err.split())
    for needle in needles:
        assert needle in flat, (needle, err)
    return err


def _copy(finished: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(finished / "old", out, symlinks=True)
    return out


# ---- links inside the folder (item 1) ----


def test_overwrite_never_follows_a_checkpoints_link(finished, tmp_path, capsys):
    victim, out = tmp_path / "victim", tmp_path / "ovl"
    victim.mkdir()
    (victim / "thesis.txt").write_text("x")
    out.mkdir()
    (out / "checkpoints").symlink_to("../victim")
    study = finished / "tiny.toml"
    for extra in ([], ["--overwrite"], ["--resume"]):
        _refused(["optimise", study, "--out", out, *extra], capsys, "ovl")
    assert _tree(victim) == {"thesis.txt": b"x"}
    assert _tree(out) == {"checkpoints": "-> ../victim"}


def test_a_run_folder_whose_checkpoints_became_a_link_is_not_emptied(finished, tmp_path, capsys):
    """Our own run, its checkpoints folder swapped for a link to a user's folder holding a
    file of a checkpoint's very name: --overwrite refuses before removing anything."""
    out = _copy(finished, tmp_path)
    victim = tmp_path / "victim"
    shutil.move(out / "checkpoints", victim)
    (victim / "thesis.txt").write_text("x")
    (out / "checkpoints").symlink_to(victim)
    before = _tree(victim)
    _refused(
        ["optimise", finished / "tiny.toml", "--out", out, "--overwrite"],
        capsys,
        "checkpoints is a symbolic link",
    )
    assert _tree(victim) == before and (out / "fronts.csv").is_file()


def test_a_link_in_place_of_an_output_is_refused_not_followed(finished, tmp_path, capsys):
    """report.md of our run replaced by a link to a user's file: refused before the run
    (no output path inside the folder may be a link); the user's file is untouched."""
    out = _copy(finished, tmp_path)
    mine = tmp_path / "mine.md"
    mine.write_text("my notes")
    (out / "report.md").unlink()
    (out / "report.md").symlink_to(mine)
    for extra in ([], ["--overwrite"]):
        _refused(
            ["optimise", finished / "tiny.toml", "--out", out, *extra],
            capsys,
            "report.md" if extra else "holds a finished run",
        )
    _refused(["report", out], capsys, "report.md is a symbolic link")
    assert mine.read_text() == "my notes" and (out / "report.md").is_symlink()


def test_a_dangling_out_link_is_one_line(finished, tmp_path, capsys):
    (tmp_path / "gone").symlink_to(tmp_path / "nowhere")
    for out in ("gone", "gone/sub"):
        _refused(
            ["optimise", finished / "tiny.toml", "--out", tmp_path / out],
            capsys,
            "is a symbolic link to",
            "which does not exist",
        )
    assert not (tmp_path / "nowhere").exists()


# ---- a user's files (items 2 and 3) ----


def test_a_fresh_run_never_writes_over_a_folder_of_the_users_files(finished, tmp_path, capsys):
    docs = tmp_path / "mydocs"
    docs.mkdir()
    (docs / "report.md").write_text("my report")
    (docs / "fronts.csv").write_text("my,front\n")
    before = _tree(docs)
    study = finished / "tiny.toml"
    _refused(
        ["optimise", study, "--out", docs],
        capsys,
        "holds files evpowertrain did not write (fronts.csv, report.md)",
    )
    _refused(
        ["optimise", study, "--out", docs, "--overwrite"],
        capsys,
        "fronts.csv was not written by evpowertrain",
    )
    assert _tree(docs) == before


def test_overwrite_writes_beside_the_users_files_and_keeps_them(finished, tmp_path):
    out = tmp_path / "mixed"
    (out / "checkpoints").mkdir(parents=True)
    (out / "checkpoints" / "notes.txt").write_text("mine")
    (out / "thesis.tex").write_text("mine too")
    assert run(["optimise", str(finished / "tiny.toml"), "--out", str(out), "--overwrite"]) == 0
    assert (out / "thesis.tex").read_text() == "mine too"
    assert (out / "checkpoints" / "notes.txt").read_text() == "mine"
    listed = read_manifest(out)
    assert listed is not None and "thesis.tex" not in listed.files
    # and a second --overwrite still keeps them
    assert run(["optimise", str(finished / "tiny.toml"), "--out", str(out), "--overwrite"]) == 0
    assert (out / "thesis.tex").read_text() == "mine too"
    assert (out / "checkpoints" / "notes.txt").read_text() == "mine"


def test_a_users_notes_in_checkpoints_are_not_called_an_unfinished_run(finished, tmp_path, capsys):
    out = tmp_path / "notes"
    (out / "checkpoints").mkdir(parents=True)
    (out / "checkpoints" / "notes.txt").write_text("mine")
    err = _refused(["optimise", finished / "tiny.toml", "--out", out], capsys, "did not write")
    assert "unfinished" not in err


def test_explore_and_report_never_replace_a_users_page_or_report(finished, tmp_path, capsys):
    """A results folder without its manifest (hand-copied, say) and a user's explorer.html and
    report.md in it: explore and report refuse to replace them."""
    out = _copy(finished, tmp_path)
    (out / MANIFEST_FILE).unlink()
    (out / "explorer.html").write_text("<p>my page</p>")
    (out / "report.md").write_text("my report")
    _refused(["explore", out], capsys, "explorer.html was not written by evpowertrain")
    _refused(["report", out], capsys, "was not written by evpowertrain")
    assert (out / "explorer.html").read_text() == "<p>my page</p>"
    assert (out / "report.md").read_text() == "my report"


def test_explore_rewrites_its_own_page(finished, tmp_path):
    out = _copy(finished, tmp_path)
    assert run(["explore", str(out), "--designs-per-front", "1"]) == 0
    assert read_manifest(out).state == "finished"  # an added page changes no run's state


# ---- another command's results (item 3) ----


def test_studies_without_resume_refuse_a_finished_folder(finished, tmp_path, capsys):
    out = _copy(finished, tmp_path)
    before = _tree(out)
    _refused(
        ["study", "fixed-power", "--out", out],
        capsys,
        "holds the results of study 'tiny-guard'",
        "--overwrite",
    )
    assert _tree(out) == before
    fixed = tmp_path / "fixed"
    assert run(["study", "fixed-power", "--out", str(fixed)]) == 0
    before = _tree(fixed)
    _refused(
        ["study", "fixed-power", "--out", fixed],
        capsys,
        "holds a finished run of evpt study fixed-power; add --overwrite to replace it",
    )
    _refused(["optimise", finished / "tiny.toml", "--out", fixed], capsys, "holds the results of")
    assert _tree(fixed) == before


def test_overwrite_with_another_command_replaces_the_whole_run(finished, tmp_path):
    """fixed-power --overwrite into an optimisation's folder: the optimisation's files are
    gone once it finishes (its explorer page is the fixed-power one), a user's file stays."""
    out = _copy(finished, tmp_path)
    (out / "mine.txt").write_text("mine")
    assert run(["study", "fixed-power", "--out", str(out), "--overwrite"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"table5.csv", "summary.md", "explorer.html", "mine.txt"} <= names
    assert not names & {"fronts.csv", "study.json", "report.md", "quick.csv", "checkpoints"}
    assert read_manifest(out).kind == "fixed-power"
    page = (out / "explorer.html").read_text()
    assert "fixed-power" in page and "tiny-guard" not in page


def test_map_fit_reports_are_guarded_too(tmp_path, capsys):
    report = tmp_path / "report"
    report.mkdir()
    (report / "fit.md").write_text("my fit")
    args = ["map", "fit", LEAF_SPEC, "--out", tmp_path / "m.json", "--report", report]
    _refused(args, capsys, "holds files evpowertrain did not write (fit.md)")
    _refused([*args, "--overwrite"], capsys, "fit.md was not written by evpowertrain")
    assert (report / "fit.md").read_text() == "my fit" and not (tmp_path / "m.json").exists()
    fresh = tmp_path / "fresh"
    args[-1] = fresh
    assert run([str(a) for a in args]) == 0
    _refused(args, capsys, "holds a finished run of evpt map fit")
    assert run([str(a) for a in [*args, "--overwrite"]]) == 0


# ---- sweeps of another study or problem (item 8) ----


def test_a_sweep_of_another_study_into_a_run_folder_is_refused(finished, tmp_path, capsys):
    out = _copy(finished, tmp_path)
    before = _tree(out)
    _refused(
        ["sweep", finished / "other.toml", "--topology", "IWM-SA", "--points", "3", "--out", out],
        capsys,
        "holds an optimisation run of study 'tiny-guard', not of 'other-study'",
    )
    assert _tree(out) == before


def test_a_sweep_of_another_problem_is_not_compared_with_the_front(finished, tmp_path, capsys):
    """The same study name with another range constraint: the sweep is written, the front is
    not compared with it (and says why); with the same problem, it is."""
    out = _copy(finished, tmp_path)
    changed = _study(tmp_path, "changed.toml", km=150.0)
    args = ["sweep", changed, "--topology", "IWM-SA", "--points", "3", "--out", out]
    capsys.readouterr()
    assert run([str(a) for a in args]) == 0
    printed = " ".join(capsys.readouterr().out.split())
    assert "is of another problem than this sweep's" in printed and "hypervolume:" not in printed
    args[1] = finished / "tiny.toml"
    assert run([str(a) for a in args]) == 0
    assert "hypervolume: optimiser" in capsys.readouterr().out


def test_the_explorer_draws_only_a_sweep_of_the_fronts_problem(finished, tmp_path):
    """A sweep of another problem beside a run (same study name, another range limit) is left
    out of the page, which says so; a sweep of the run's own problem is drawn."""
    from evpowertrain.explorer.page import page_data

    out = _copy(finished, tmp_path)
    changed = _study(tmp_path, "changed.toml", km=150.0)
    args = ["sweep", changed, "--topology", "IWM-SA", "--points", "3", "--out", out]
    assert run([str(a) for a in args]) == 0
    assert run(["explore", str(out), "--designs-per-front", "0"]) == 0
    data = page_data(out / "explorer.html")
    assert data["sweeps"] == {}
    assert any("unladen IWM-SA" in n and "left out" in n for n in data["notes"])
    args[1] = finished / "tiny.toml"
    assert run([str(a) for a in args]) == 0
    assert run(["explore", str(out), "--designs-per-front", "0"]) == 0
    data = page_data(out / "explorer.html")
    assert list(data["sweeps"]["unladen"]) == ["IWM-SA"] and data["notes"] == []


def test_a_sweep_never_keeps_rows_of_another_problem(finished, tmp_path, capsys):
    """Two cases swept under one study, then one of them again under another range
    constraint: the other case's rows were of the old problem, so the sweep is refused."""
    two = _study(
        tmp_path,
        "two.toml",
        **{
            "[algorithm]": '[[cases]]\nname = "a"\n[[cases]]\nname = "b"\npayload_kg = 100\n'
            "[algorithm]"
        },
    )
    out = tmp_path / "sweeps"
    for case in ("a", "b"):
        args = ["sweep", two, "--topology", "IWM-SA", "--points", "3", "--case", case]
        assert run([str(a) for a in [*args, "--out", out]]) == 0
    before = _tree(out)
    two.write_text(two.read_text().replace("min = 175.0", "min = 150.0"))
    _refused(
        ["sweep", two, "--topology", "IWM-SA", "--points", "3", "--case", "a", "--out", out],
        capsys,
        "holds a sweep of b IWM-SA under other settings than this study's",
    )
    assert _tree(out) == before


def test_overwrite_leaves_no_sweep_of_the_earlier_study(finished, tmp_path):
    out = _copy(finished, tmp_path)
    sweep = ["sweep", finished / "tiny.toml", "--topology", "IWM-SA", "--points", "3"]
    assert run([str(a) for a in [*sweep, "--out", out]]) == 0
    assert (out / "sweep_front.csv").is_file()
    assert run(["optimise", str(finished / "other.toml"), "--out", str(out), "--overwrite"]) == 0
    assert not (out / "sweep_front.csv").exists() and not (out / "sweep_study.json").exists()
    assert json.loads((out / "study.json").read_text())["name"] == "other-study"


# ---- resume ----


def test_resume_with_nothing_to_resume_says_so(finished, tmp_path, capsys):
    out = tmp_path / "new"
    capsys.readouterr()
    assert run(["optimise", str(finished / "tiny.toml"), "--out", str(out), "--resume"]) == 0
    assert "holds no run to resume: starting a fresh run" in " ".join(
        capsys.readouterr().out.split()
    )


def test_a_run_refused_before_it_writes_leaves_no_trace(finished, tmp_path, capsys):
    """A fresh folder and a run that fails before writing (a bad --compare base): no
    manifest is left behind, so the folder still counts as empty."""
    out = tmp_path / "empty"
    out.mkdir()
    with claim(out, "study"):
        pass  # claimed, nothing written
    assert not (out / MANIFEST_FILE).exists()
    assert run(["optimise", str(finished / "tiny.toml"), "--out", str(out)]) == 0
    # a new folder a refused command made is gone again
    new = tmp_path / "new" / "deeper"
    victim = finished / "old" / "report.md"
    assert (
        run(["optimise", str(finished / "tiny.toml"), "--out", str(new), "--compare", str(victim)])
        == 2
    )
    assert not new.exists()
    with pytest.raises(EvptError, match="refused"), claim(new, "study"):
        raise EvptError("refused")
    assert not (tmp_path / "new").exists()


# ---- forged manifests ----


@pytest.mark.parametrize(
    "forge",
    [
        lambda m: m | {"files": [*m["files"], "../victim/thesis.txt"]},
        lambda m: m | {"files": [*m["files"], "/etc/passwd"]},
        lambda m: m | {"folders": ["checkpoints/../.."]},
        lambda m: m | {"kind": "rm -rf"},
        lambda m: {k: v for k, v in m.items() if k != "state"},
        lambda m: "not json",
    ],
)
def test_a_forged_manifest_is_refused_and_nothing_removed(finished, tmp_path, capsys, forge):
    out = _copy(finished, tmp_path)
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "thesis.txt").write_text("x")
    path = out / MANIFEST_FILE
    forged = forge(json.loads(path.read_text()))
    path.write_text(forged if isinstance(forged, str) else json.dumps(forged))
    before = _tree(out)
    _refused(
        ["optimise", finished / "tiny.toml", "--out", out, "--overwrite"],
        capsys,
        "is not a manifest evpowertrain writes",
    )
    assert _tree(out) == before and (victim / "thesis.txt").read_text() == "x"


def test_a_manifest_with_a_repeated_key_is_refused(tmp_path):
    (tmp_path / MANIFEST_FILE).write_text('{"format": "a", "format": "evpowertrain.manifest/1"}')
    with pytest.raises(EvptError, match="a key is repeated"):
        read_manifest(tmp_path)
