"""Study files: the packaged paper study, design spaces, and one-line errors for bad files."""

import re
import subprocess
import sys
import tomllib
from importlib import resources

import numpy as np
import pytest

from evpowertrain.errors import EvptError
from evpowertrain.model.vehicle import load_vehicle
from evpowertrain.optimisation.design_space import design_space
from evpowertrain.optimisation.study import load_study, packaged_study_text

HEAD = 'name = "t"\ntopologies = ["SM-SA"]\nobjectives = ["energy", "accel"]\n'


def test_paper_study_is_the_papers_problem():
    study = load_study("paper")
    assert study.topologies == ["SM-SA", "DM-DA", "IWM-SA", "IWM-DA"]
    assert study.objectives == ["energy", "accel", "cost"]  # eq. (32)-(34)
    assert (study.energy_cycle, study.range_cycle) == ("cadc", "nedc")
    (c,) = study.constraints  # eq. (35)
    assert (c.metric, c.min, c.max) == ("range", 175.0, None)
    assert [(k.name, k.payload_kg) for k in study.cases] == [
        ("unladen", 0.0),
        ("full_payload", 395.0),
    ]
    assert [o.name for o in study.optima] == ["table6", "table7", "table7_at_benchmark"]


def test_examples_copy_is_the_packaged_study():
    from pathlib import Path

    example = Path(__file__).parents[1] / "examples" / "paper.toml"
    assert example.read_text() == packaged_study_text("paper")


def test_design_spaces_of_the_four_topologies():
    v = load_vehicle()
    names = {t: design_space(v, t).names for t in ("SM-SA", "DM-DA", "IWM-SA", "IWM-DA")}
    assert names["SM-SA"] == ("front_kw", "front_ratio", "battery_kwh")
    assert names["DM-DA"] == ("front_kw", "front_ratio", "rear_kw", "rear_ratio", "battery_kwh")
    assert names["IWM-SA"] == ("front_kw", "battery_kwh")
    assert names["IWM-DA"] == ("front_kw", "rear_kw", "battery_kwh")
    # Any other axle combination gets its space the same way.
    assert design_space(v, "central/in-wheel").names == (
        "front_kw",
        "front_ratio",
        "rear_kw",
        "battery_kwh",
    )
    assert design_space(v, "none/central").names == ("rear_kw", "rear_ratio", "battery_kwh")


def test_battery_as_energy_or_whole_cells():
    v = load_vehicle()
    energy = design_space(v, "SM-SA")
    # 96 s x 2 p of 33.1 Ah at 3.7 V nominal = 23.51 kWh: the case-study pack.
    batch = energy.to_batch(np.array([[80.0, 7.9377, 192 * 33.1 * 3.7 / 1000]]))
    assert batch.cells_series[0] == 96
    assert batch.cells_parallel[0] == pytest.approx(2.0)
    cells = design_space(v, "SM-SA", battery="cells")
    assert cells.names[-1] == "cells" and cells.integer.tolist() == [False, False, True]
    batch = cells.to_batch(np.array([[80.0, 7.9, 201.4]]))
    assert batch.cells_parallel[0] * 96 == pytest.approx(201.0)  # rounded to whole cells


def test_on_bound_names_the_variables_at_a_bound():
    space = design_space(load_vehicle(), "IWM-SA", bounds={"front_kw": (10.0, 110.0)})
    rows = space.on_bound(np.array([[10.1, 25.0], [60.0, 35.0], [60.0, 25.0]]))
    assert rows == ["front_kw=min", "battery_kwh=max", ""]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            HEAD.replace('"energy"', '"enrgy"'),
            "metric 'enrgy' is not recognised. Did you mean 'energy'",
        ),
        (
            HEAD.replace('["SM-SA"]', "[]"),
            "topologies = [] is not allowed: List should have at least 1",
        ),
        (
            HEAD + "[bounds.SM-SA]\nfront_kw = [250, 30]\n",
            "bounds.SM-SA.front_kw = [250, 30] is not allowed: [lower, upper] with lower <",
        ),
        (
            HEAD + "[bounds.SM-SA]\ncells = [100, 300]\n",
            "bounds.SM-SA.cells is not a variable of SM-SA",
        ),
        (HEAD + "populaton = 3\n", "key 'populaton' is not recognised"),
        (
            HEAD.replace("SM-SA", "SM-XA"),
            "topology 'SM-XA' is not recognised. Did you mean 'SM-SA'",
        ),
        (HEAD + 'energy_cycle = "artemis"\n', "energy_cycle: cycle 'artemis' is not recognised"),
        (HEAD.replace('"energy", "accel"', '"energy"'), "should have at least 2 items"),
        (HEAD + "[[constraints]]\nmetric = 'range'\n", "constraint on 'range' needs min or max"),
        (HEAD + "[[constraints]]\nmetric = 'speed'\nmax = 3\n", "metric 'speed' is not recognised"),
        (HEAD + "[algorithm]\npopulation = 0\n", "algorithm.population = 0 is not allowed"),
        (
            HEAD + "[algorithm]\ncheckpoint_every = 0\n",
            "algorithm.checkpoint_every = 0 is not allowed: Input should be greater than or equal",
        ),
        (
            HEAD + "[algorithm]\ncheckpoint_every = 2.5\n",
            "algorithm.checkpoint_every = 2.5 is not allowed: a whole number",
        ),
        (
            HEAD + "[algorithm]\ncheckpoint_every = '5'\n",
            "algorithm.checkpoint_every = '5' is not allowed: a whole number",
        ),
        (
            HEAD + "[algorithm]\ncheckpoint_every = true\n",
            "algorithm.checkpoint_every = true is not allowed: a whole number",
        ),
        (HEAD + "[[cases]]\nname = 'a'\n[[cases]]\nname = 'a'\n", "repeat a name"),
        (HEAD + "[sweep]\ntopologies = ['IWM-SA']\n", "sweep.topologies: 'IWM-SA' is not in"),
        (HEAD + "[hypervolume]\nideal = { cost = 1 }\n", "'cost' is not one of the objectives"),
        (HEAD + 'vehicle = "missing.toml"\n', "vehicle file = "),
        (HEAD + 'battery = "volts"\n', "battery must be one of"),
        ("name = 'x'\ntopologies = [\n", "malformed TOML"),
        (HEAD + "seed = -3\n", "seed = -3 is not allowed"),
        (
            HEAD + "[hypervolume]\nideal = { energy = 13 }\nnadir = { energy = 20, accel = 9 }\n",
            "hypervolume.ideal must give every objective",
        ),
        (
            HEAD + "[hypervolume]\nideal = { energy = 13, accel = 3 }\n",
            "hypervolume.nadir must give every objective",
        ),
        (
            HEAD + "[hypervolume]\nideal = { energy = 13, accel = 3 }\n"
            "nadir = { energy = 13, accel = 9 }\n",
            "ideal and nadir of 'energy' are both 13",
        ),
        (
            HEAD
            + "[sweep]\ntopologies = ['SM-SA']\nresolution = { SM-SA = { battery_kwh = 0 } }\n",
            "greater than 0",
        ),
    ],
)
def test_bad_study_files_get_one_line_errors(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(EvptError) as err:
        load_study(path)
    assert message in str(err.value)
    assert "\n" not in str(err.value)
    assert str(err.value).startswith("bad.toml: ") or "study file" in str(err.value)


def test_cli_reports_a_bad_study_in_one_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(HEAD.replace('"energy"', '"enrgy"'))
    code = "from evpowertrain.cli import main; main()"
    run = subprocess.run(
        [sys.executable, "-c", code, "optimise", str(path)], capture_output=True, text=True
    )
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and run.stderr.startswith("error: bad.toml: objectives")
    assert "Traceback" not in run.stderr


def test_cli_runs_a_study_no_design_can_meet(tmp_path):
    """An infeasible constraint set is a result, not a crash: 'no feasible design' with the
    closest violations."""
    path = tmp_path / "impossible.toml"
    path.write_text(
        HEAD.replace('"SM-SA"', '"IWM-SA"')
        + "[[constraints]]\nmetric = 'range'\nmin = 900\n[algorithm]\npopulation = 8\n"
        + "generations = 2\n"
    )
    code = "from evpowertrain.cli import main; main()"
    run = subprocess.run(
        [sys.executable, "-c", code, "optimise", str(path), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        env={"COLUMNS": "200", "PATH": ""},
    )
    assert run.returncode == 0, run.stderr
    assert "no feasible design; the closest" in run.stdout
    assert "range>=900 by" in run.stdout


def test_range_columns_of_user_cycles_match_evaluate(tmp_path, leaf):
    """The optimiser names and computes the range over a user's cycle CSV as `evaluate`
    does, so `fronts.csv` picks the right column of `evaluate`'s table."""
    import evpowertrain as evpt
    from evpowertrain.optimisation.objectives import cycle_key, metric, metrics

    assert cycle_key("CADC 130") == "cadc_130"
    trace = tmp_path / "my trace.csv"
    trace.write_text("time_s,speed_kmh\n0,0\n20,50\n60,50\n80,0\n")
    designs = [evpt.default_design(leaf, t) for t in ("SM-SA", "IWM-SA")]
    table = evpt.evaluate(leaf, designs, "cadc", str(trace))
    column = metric("range").column(str(trace))
    assert column == "range_my_trace_km"  # load_cycle names a CSV by its stem
    assert metric(column).name == "range"
    batch = evpt.DesignBatch.from_designs(designs)
    ranged = metrics(leaf, batch, evpt.load_cycle("cadc"), evpt.load_cycle(str(trace)))["range"]
    assert np.isfinite(ranged).all()
    np.testing.assert_allclose(table[column].to_numpy(), ranged, rtol=1e-12)
    default = evpt.evaluate(leaf, designs)
    assert metric("range").column("nedc") in default.columns


# Every packaged study: name -> (file in data/studies/, its `name`, its topologies).
PACKAGED = {"paper": ("paper.toml", "paper", ["SM-SA", "DM-DA", "IWM-SA", "IWM-DA"])}


def test_the_packaged_studies_are_these():
    from importlib import resources

    from evpowertrain.optimisation.study import PACKAGED_STUDIES, study_names

    assert {k: v[0] for k, v in PACKAGED.items()} == PACKAGED_STUDIES
    assert study_names() == list(PACKAGED)
    folder = resources.files("evpowertrain") / "data" / "studies"
    tomls = sorted(p.name for p in folder.iterdir() if p.name.endswith(".toml"))
    assert sorted(PACKAGED_STUDIES.values()) == tomls


@pytest.mark.parametrize("name", sorted(PACKAGED))
def test_a_packaged_study_loads_by_name(name):
    file, study_name, topologies = PACKAGED[name]
    study = load_study(name)
    assert (study.name, study.topologies) == (study_name, topologies)
    assert tomllib.loads(packaged_study_text(name))["name"] == study_name


@pytest.mark.parametrize(
    ("given", "message"),
    [
        ("papr", "study 'papr' is not recognised. Did you mean 'paper'? Valid: paper"),
        ("none.toml", "study file = 'none.toml' is not allowed: an existing TOML file or one of"),
    ],
)
def test_an_unknown_study_is_one_line_with_the_valid_names(tmp_path, monkeypatch, given, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(EvptError) as info:
        load_study(given)
    assert str(info.value).startswith(message)
    with pytest.raises(EvptError, match="study 'papr' is not recognised"):
        packaged_study_text("papr")


def test_a_study_names_a_packaged_vehicle_or_a_file_beside_it(tmp_path, leaf):
    (tmp_path / "named.toml").write_text(HEAD + 'vehicle = "leaf"\n')
    assert load_study(tmp_path / "named.toml").base_vehicle == leaf
    text = (tmp_path / "named.toml").read_text().replace('"leaf"', '"leef"')
    (tmp_path / "typo.toml").write_text(text)
    with pytest.raises(EvptError) as info:
        load_study(tmp_path / "typo.toml")
    assert str(info.value) == (
        "typo.toml: vehicle 'leef' is not recognised. Did you mean 'leaf'? Valid: leaf"
    )
    # A file beside the study wins over a packaged name.
    text = (resources.files("evpowertrain") / "data" / "leaf_baseline.toml").read_text()
    heavy = text.replace("kerb_mass_kg = 1521.0", "kerb_mass_kg = 1600.0")
    assert heavy != text
    (tmp_path / "leaf").write_text(heavy)
    assert load_study(tmp_path / "named.toml").base_vehicle.body.kerb_mass_kg == 1600.0


@pytest.mark.parametrize("name", ["fronts", "hypervolume", "study", "sweep_check", "Report"])
def test_an_optimum_named_like_an_output_file_is_refused_at_load(tmp_path, name):
    path = tmp_path / "s.toml"
    path.write_text(HEAD + f'[[optima]]\nname = "{name}"\nminimise = "energy"\n')
    with pytest.raises(EvptError, match=rf"optima\[0\]\.name = '{name}' is not allowed: .*fronts"):
        load_study(path)


def test_reserved_names_come_from_the_output_files():
    from evpowertrain import outputs, results

    assert {"fronts", "study", "report", "comparison", "conclusions"} <= outputs.RESERVED_NAMES
    assert results.PARETO_FILE == outputs.PARETO_FILE  # results re-exports them


def test_two_optima_with_one_name_are_refused(tmp_path):
    path = tmp_path / "s.toml"
    optimum = '[[optima]]\nname = "best"\nminimise = "energy"\n'
    path.write_text(HEAD + optimum + optimum.replace("energy", "accel"))
    with pytest.raises(EvptError, match="optima name 'best' twice"):
        load_study(path)


@pytest.mark.parametrize(
    ("sweep", "message"),
    [
        ("resolution = { SM-SA = { bogus_kw = 5 } }", "resolution = 'bogus_kw' is not allowed"),
        ("points = 100000", "at most 50,000,000 designs"),
    ],
)
def test_a_bad_sweep_grid_is_refused_at_load(tmp_path, sweep, message):
    path = tmp_path / "s.toml"
    path.write_text(HEAD + f'[sweep]\ntopologies = ["SM-SA"]\n{sweep}\n')
    with pytest.raises(EvptError, match=re.escape(message)):
        load_study(path)


def test_a_study_file_cannot_move_where_its_paths_start(tmp_path):
    """`base_dir` is the folder the tool reads a study file from, never a key of the file: a
    file's own would make its relative paths (vehicle, cycles, maps, extends) start elsewhere,
    here reading another folder's heavier car."""
    text = (resources.files("evpowertrain") / "data" / "leaf_baseline.toml").read_text()
    (tmp_path / "car.toml").write_text(text)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "car.toml").write_text(
        text.replace("kerb_mass_kg = 1521.0", "kerb_mass_kg = 1900.0")
    )
    study = HEAD + 'vehicle = "car.toml"\n'
    (tmp_path / "s.toml").write_text(study)
    assert load_study(tmp_path / "s.toml").base_vehicle.body.kerb_mass_kg == 1521.0
    for base_dir in (str(elsewhere), "", "."):
        (tmp_path / "moved.toml").write_text(f"base_dir = {base_dir!r}\n" + study)
        with pytest.raises(EvptError) as info:
            load_study(tmp_path / "moved.toml")
        assert str(info.value).startswith("study file moved.toml: base_dir = '")
        assert str(info.value).endswith(
            " is not allowed: no such key in a study file (relative paths start from the file's "
            "own folder)"
        )
    # nor in a study another extends (its own `extends` would start from there)
    (elsewhere / "parent.toml").write_text(f"base_dir = {str(tmp_path)!r}\n" + study)
    (tmp_path / "child.toml").write_text('extends = "elsewhere/parent.toml"\nseed = 4\n')
    with pytest.raises(EvptError, match=r"parent\.toml: base_dir = .* is not allowed"):
        load_study(tmp_path / "child.toml")
    # nor in the vehicle file a study names (it would move where the vehicle's maps resolve)
    car = (tmp_path / "car.toml").read_text()
    (tmp_path / "car.toml").write_text(f"base_dir = {str(elsewhere)!r}\n" + car)
    with pytest.raises(EvptError, match=r"vehicle file car\.toml: base_dir = .* is not allowed"):
        _ = load_study(tmp_path / "s.toml").base_vehicle


def test_the_study_a_run_saved_keeps_where_its_paths_started(tmp_path):
    """study.json, which the tool writes and reads back, carries the study's `base_dir`: read
    from elsewhere, its vehicle file is still the one beside the study file."""
    import json

    from evpowertrain.optimisation.study import study_from_dict

    text = (resources.files("evpowertrain") / "data" / "leaf_baseline.toml").read_text()
    (tmp_path / "car.toml").write_text(
        text.replace("kerb_mass_kg = 1521.0", "kerb_mass_kg = 1700.0")
    )
    (tmp_path / "s.toml").write_text(HEAD + 'vehicle = "car.toml"\n')
    study = load_study(tmp_path / "s.toml")
    saved = json.loads(study.model_dump_json(indent=2))
    assert saved["base_dir"] == str(tmp_path.resolve())
    again = study_from_dict(saved, "study.json")
    assert again == study and again.base_vehicle.body.kerb_mass_kg == 1700.0


def test_a_json_input_that_gives_a_key_twice_is_refused(tmp_path):
    """JSON keeps the last of two equal keys without a word: a motor map (or study.json, or a
    parameters.json) that gives one twice is refused, naming the file and the key."""
    text = (resources.files("evpowertrain") / "data" / "leaf_baseline.toml").read_text()
    (tmp_path / "car.toml").write_text(text.replace("leaf_em57.json", "machine.json"))
    raw = (resources.files("evpowertrain") / "data" / "maps" / "leaf_em57.json").read_text()
    assert raw.count('"rated_power_kw": ') == 1
    twice = raw.replace('"rated_power_kw": ', '"rated_power_kw": 160.0, "rated_power_kw": ', 1)
    (tmp_path / "machine.json").write_text(twice)
    (tmp_path / "s.toml").write_text(HEAD + 'vehicle = "car.toml"\n')
    with pytest.raises(EvptError) as info:
        load_study(tmp_path / "s.toml").base_vehicle.central_map  # noqa: B018
    assert "machine.json = \"key 'rated_power_kw' twice\" is not allowed: each key once" in str(
        info.value
    )
