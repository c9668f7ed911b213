"""Foreign and failed results folders (issue 13, items 9 and 13): saved fronts are used only
when they are their own study's. `results.read_run`, which `evpt report`, `evpt explore` and
`--compare` all read through, refuses, with one line naming the file, the line and the value,
and before anything is written: fronts that hold NaN or a negative energy, rows of a case or
topology study.json does not have, designs outside its design space, a run with no designs that
no_feasible.json does not account for; and every results table or JSON read strictly (a row
with a field more than its header, a key given twice, a file that is not a regular file)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pandas as pd
import pytest

from evpowertrain.cli import run
from evpowertrain.errors import EvptError
from evpowertrain.results import read_results, read_run

STUDY = """
name = "tiny"
topologies = ["SM-SA", "IWM-SA"]
objectives = ["energy", "accel"]
seed = 3
[algorithm]
population = 10
generations = 3
"""


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two whole runs of a tiny study, `evpt optimise` A and B: (A, B). Tests copy B."""
    folder = tmp_path_factory.mktemp("runs")
    (folder / "s.toml").write_text(STUDY)
    for name in ("A", "B"):
        assert run(["optimise", str(folder / "s.toml"), "--out", str(folder / name)]) == 0
    return folder / "A", folder / "B"


def _contents(folder: Path) -> dict[Path, bytes]:
    return {p: p.read_bytes() for p in folder.rglob("*") if p.is_file() and p.name != ".evpt.lock"}


def _base(runs, tmp_path) -> Path:
    """A copy of run B, to be damaged, beside a copy of A to compare with it."""
    shutil.copytree(runs[0], tmp_path / "A")
    shutil.copytree(runs[1], tmp_path / "B")
    return tmp_path / "B"


def _edit(path: Path, change) -> None:
    """Rewrite the table in `path` by `change` (in place, or returning the new table)."""
    table = pd.read_csv(path, dtype=str, keep_default_na=False)
    changed = change(table)
    (table if changed is None else changed).to_csv(path, index=False)


def _first_row_of(topology):
    def find(table):
        return int((table["topology"] == topology).to_numpy().argmax())

    return find


DAMAGE = {
    "NaN energy": (
        lambda b: _edit(
            b / "fronts.csv", lambda t: t.loc.__setitem__((0, "energy_kwh_per_100km"), "nan")
        ),
        "fronts.csv energy_kwh_per_100km at line 2 = nan is not allowed: a finite number",
    ),
    "an empty energy": (
        lambda b: _edit(
            b / "fronts.csv", lambda t: t.loc.__setitem__((3, "energy_kwh_per_100km"), "")
        ),
        "fronts.csv energy_kwh_per_100km at line 5 = nan is not allowed: a finite number",
    ),
    "a negative energy": (
        lambda b: _edit(
            b / "fronts.csv", lambda t: t.loc.__setitem__((1, "energy_kwh_per_100km"), "-5")
        ),
        "fronts.csv energy_kwh_per_100km at line 3 = -5 is not allowed: an energy >= 0",
    ),
    "an infinite 0-100 time": (
        lambda b: _edit(b / "fronts.csv", lambda t: t.loc.__setitem__((2, "accel_0_100_s"), "inf")),
        "fronts.csv accel_0_100_s at line 4 = inf is not allowed: a finite number",
    ),
    "a NaN range": (
        lambda b: _edit(b / "fronts.csv", lambda t: t.loc.__setitem__((0, "range_nedc_km"), "NaN")),
        "fronts.csv range_nedc_km at line 2 = nan is not allowed: a finite number",
    ),
    "rows of a topology study.json does not have": (
        lambda b: _edit(
            b / "fronts.csv",
            lambda t: t.__setitem__("topology", t["topology"].replace("IWM-SA", "DM-DA")),
        ),
        "= 'DM-DA' is not allowed: one of study.json's: SM-SA, IWM-SA",
    ),
    "a row of a case study.json does not have": (
        lambda b: _edit(b / "fronts.csv", lambda t: t.loc.__setitem__((4, "case"), "laden")),
        "fronts.csv case at line 6 = 'laden' is not allowed: one of study.json's: unladen",
    ),
    "a row at another payload": (
        lambda b: _edit(b / "fronts.csv", lambda t: t.loc.__setitem__((0, "payload_kg"), "395")),
        "fronts.csv payload_kg at line 2 = 395 is not allowed: the payload of the row's case",
    ),
    "a design outside the design space": (
        lambda b: _edit(b / "fronts.csv", lambda t: t.loc.__setitem__((0, "front_kw"), "900")),
        "fronts.csv front_kw at line 2 = 900 is not allowed: 30 to 250 kW, the design space of "
        "SM-SA (study.json)",
    ),
    "a design variable of its topology missing": (
        lambda b: _edit(b / "fronts.csv", lambda t: t.loc.__setitem__((0, "battery_kwh"), "")),
        "fronts.csv battery_kwh at line 2 = nan is not allowed: 15 to 35 kWh",
    ),
    "a run with no designs that no_feasible.json does not account for": (
        lambda b: _edit(b / "fronts.csv", lambda t: t.drop(t.index[t["topology"] == "IWM-SA"])),
        "fronts.csv has no design of case unladen, topology IWM-SA, and no_feasible.json does "
        "not say that run found none",
    ),
    "a run with no generation": (
        lambda b: _edit(b / "hypervolume.csv", lambda t: t.drop(t.index[t["topology"] == "SM-SA"])),
        "hypervolume.csv has no generation of case unladen, topology SM-SA",
    ),
    "a generation of a topology study.json does not have": (
        lambda b: _edit(
            b / "hypervolume.csv", lambda t: t.loc.__setitem__((0, "topology"), "DM-DA")
        ),
        "hypervolume.csv topology at line 2 = 'DM-DA' is not allowed",
    ),
    "a NaN hypervolume": (
        lambda b: _edit(
            b / "hypervolume.csv", lambda t: t.loc.__setitem__((1, "hypervolume"), "nan")
        ),
        "hypervolume.csv hypervolume at line 3 = nan is not allowed: a finite number",
    ),
    "no_feasible.json naming a run study.json does not have": (
        lambda b: (b / "no_feasible.json").write_text('{"unladen DM-DA": "no feasible design"}'),
        "no_feasible.json key = 'unladen DM-DA' is not allowed: a run of study.json",
    ),
    "a row with a field more than the header": (
        lambda b: (b / "fronts.csv").write_text(
            (b / "fronts.csv").read_text().replace("\n", ",1\n", 2).replace(",1\n", "\n", 1)
        ),
        "fronts.csv line 2 = ",
    ),
    "a key twice in study.json": (
        lambda b: (b / "study.json").write_text(
            (b / "study.json")
            .read_text()
            .replace('"name": "tiny",', '"name": "tiny", "name": "x",')
        ),
        "study.json = \"key 'name' twice\" is not allowed: each key once in an object",
    ),
    "fronts.csv a FIFO": (
        lambda b: ((b / "fronts.csv").unlink(), os.mkfifo(b / "fronts.csv")),
        "is not allowed: a folder written by evpt optimise",
    ),
    "fronts.csv a link to /dev/zero": (
        lambda b: ((b / "fronts.csv").unlink(), (b / "fronts.csv").symlink_to("/dev/zero")),
        "is not allowed: a folder written by evpt optimise",
    ),
    "hypervolume.csv a link to a FIFO": (
        lambda b: (
            (b / "hypervolume.csv").unlink(),
            os.mkfifo(b / "pipe"),
            (b / "hypervolume.csv").symlink_to(b / "pipe"),
        ),
        "is not allowed: a folder written by evpt optimise",
    ),
}


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_a_base_run_that_is_not_its_studys_is_refused_by_compare(runs, tmp_path, capsys, damage):
    """`evpt report A --compare B`: one line, exit status 2, nothing written (before: NaN and
    negative energies were compared, a foreign topology's rows became "no feasible design in
    the base run")."""
    change, needle = DAMAGE[damage]
    base = _base(runs, tmp_path)
    change(base)
    here = tmp_path / "A"
    before = _contents(here)
    capsys.readouterr()
    assert run(["report", str(here), "--compare", str(base)]) == 2
    _, err = capsys.readouterr()
    assert err.startswith("error: ") and err.count("\n") == 1 and needle in err, err
    assert _contents(here) == before


@pytest.mark.parametrize(
    "damage",
    [
        "NaN energy",
        "rows of a topology study.json does not have",
        "a row with a field more than the header",
    ],
)
def test_every_reader_of_a_results_folder_refuses_it(runs, tmp_path, capsys, damage):
    """The checks are in the reader: `evpt report B`, `evpt explore B` and
    `evpt.read_results` refuse the folder as `--compare` does."""
    change, needle = DAMAGE[damage]
    base = _base(runs, tmp_path)
    change(base)
    for command in (["report", str(base)], ["explore", str(base)]):
        capsys.readouterr()
        assert run(command) == 2, command
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1, (command, err)
    with pytest.raises(EvptError, match="is not allowed"):
        read_results(base)


def test_the_columns_of_variables_a_topology_lacks_may_be_empty(runs):
    """fronts.csv leaves rear_kw and the ratios a topology does not have empty: that is not a
    fault, and the folders as written read whole."""
    for folder in runs:
        saved = read_run(folder)
        sm = saved.pareto[saved.pareto["topology"] == "SM-SA"]
        assert len(sm) and sm["rear_kw"].isna().all() and sm["front_ratio"].notna().all()
        iwm = saved.pareto[saved.pareto["topology"] == "IWM-SA"]
        assert len(iwm) and iwm["front_ratio"].isna().all()
    assert json.loads((runs[0] / "no_feasible.json").read_text()) == {}
