"""Input read strictly as it is written: no silent coercion, the documented limits enforced,
and every unreadable file one line that says what was expected (issue 9)."""

import json
from importlib import resources

import numpy as np
import pytest

from evpowertrain.errors import EvptError
from evpowertrain.machine_fit.spec import load_fit_spec
from evpowertrain.model.cycles import load_cycle
from evpowertrain.model.motor_map import load_motor_map
from evpowertrain.model.vehicle import load_vehicle, vehicle_from_dict
from evpowertrain.optimisation.study import load_study

LEAF = (resources.files("evpowertrain") / "data" / "leaf_baseline.toml").read_text()
MAP = json.loads((resources.files("evpowertrain") / "data" / "maps" / "leaf_em57.json").read_text())
STUDY = 'name = "t"\ntopologies = ["SM-SA"]\nobjectives = ["energy", "accel"]\n'


def _vehicle(tmp_path, old, new):
    assert old in LEAF
    path = tmp_path / "v.toml"
    path.write_text(LEAF.replace(old, new, 1).replace('"leaf_em57.json"', '"leaf_em57"'))
    return path


def _one_line(call, *words):
    with pytest.raises(EvptError) as err:
        call()
    message = str(err.value)
    assert "\n" not in message
    for word in words:
        assert word in message, message
    return message


@pytest.mark.parametrize(
    ("old", "new", "words"),
    [
        ("drag_coefficient = 0.32", "drag_coefficient = true", ["body.drag_coefficient = true"]),
        ("cells_series = 96", "cells_series = true", ["cells_series = true", "whole number"]),
        ("kerb_mass_kg = 1521.0", 'kerb_mass_kg = "1521"', ["kerb_mass_kg = '1521'", "string"]),
        ("torque_split_steps = 3", "torque_split_steps = 3.0", ["= 3.0", "whole number"]),
    ],
)
def test_vehicle_values_are_not_coerced(tmp_path, old, new, words):
    _one_line(lambda: load_vehicle(_vehicle(tmp_path, old, new)), "not allowed", *words)


def test_an_integer_still_stands_for_a_number(tmp_path):
    vehicle = load_vehicle(_vehicle(tmp_path, "kerb_mass_kg = 1521.0", "kerb_mass_kg = 1521"))
    assert vehicle.body.kerb_mass_kg == 1521


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        ("seed = true\n", ["seed = true", "whole number, not a boolean"]),
        ('[algorithm]\npopulation = "40"\n', ["algorithm.population = '40'", "string"]),
        ("[sweep]\npoints = 2.5\n", ["sweep.points = 2.5", "whole number or a table"]),
    ],
)
def test_study_values_are_not_coerced_nor_named_by_pydantic(tmp_path, extra, words):
    path = tmp_path / "s.toml"
    path.write_text(STUDY + extra)
    message = _one_line(lambda: load_study(path), *words)
    assert "constrained" not in message and "Input should" not in message


def test_an_unknown_key_in_an_array_table_lists_its_fields(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(STUDY + '[[cases]]\nname = "a"\npayload = 3\n')
    message = _one_line(lambda: load_study(path), "cases[0].payload")
    assert message.endswith("Valid: cases[0].name, cases[0].payload_kg")


def test_bounds_show_plain_numbers(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(STUDY + "[bounds.SM-SA]\nfront_kw = [250.5, 30]\n")
    message = _one_line(lambda: load_study(path), "front_kw = [250.5, 30]")
    assert "np." not in message


def _map_file(tmp_path, text):
    path = tmp_path / "m.json"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"rated_power_kw": True}, ["rated_power_kw = true"]),
        ({"speed_rpm": [True, *MAP["speed_rpm"][1:]]}, ["speed_rpm[0] = true", "boolean"]),
        ({"torque_nm": ["1", *MAP["torque_nm"][1:]]}, ["torque_nm[0] = '1'", "string"]),
    ],
)
def test_map_numbers_are_json_numbers(tmp_path, change, words):
    path = _map_file(tmp_path, json.dumps({**MAP, **change}))
    _one_line(lambda: load_motor_map(path), *words)


@pytest.mark.parametrize("constant", ["NaN", "Infinity", "-Infinity"])
def test_map_json_refuses_non_finite_constants(tmp_path, constant):
    text = json.dumps(MAP).replace(str(MAP["rated_power_kw"]), constant, 1)
    _one_line(lambda: load_motor_map(_map_file(tmp_path, text)), f"= {constant}", "finite")
    rows = {**MAP, "loss_w": [[None, *MAP["loss_w"][0][1:]], *MAP["loss_w"][1:]]}
    text = json.dumps(rows).replace("null", constant)
    _one_line(lambda: load_motor_map(_map_file(tmp_path, text)), f"loss_w[0][0] = {constant}")


def test_a_falling_open_circuit_voltage_is_refused(leaf):
    data = leaf.model_dump()
    data["battery"]["ocv_cell_v"] = list(reversed(data["battery"]["ocv_cell_v"]))
    _one_line(lambda: vehicle_from_dict(data), "battery.ocv_cell_v", "must increase")


def _load(kind):
    return {
        "vehicle": load_vehicle,
        "study": load_study,
        "map": load_motor_map,
        "cycle": load_cycle,
        "fit spec": load_fit_spec,
    }[kind]


SUFFIX = {"vehicle": "toml", "study": "toml", "map": "json", "cycle": "csv", "fit spec": "toml"}


@pytest.mark.parametrize("kind", list(SUFFIX))
@pytest.mark.parametrize("content", [bytes(range(256)), "speed = 'caf\xe9'\n".encode("latin-1")])
def test_files_that_are_not_utf8_are_one_line(tmp_path, kind, content):
    path = tmp_path / f"f.{SUFFIX[kind]}"
    path.write_bytes(content)
    _one_line(lambda: _load(kind)(path), "f." + SUFFIX[kind], "UTF-8")


@pytest.mark.parametrize("kind", ["vehicle", "study", "fit spec", "map"])
def test_deep_nesting_and_huge_numbers_are_one_line(tmp_path, kind):
    path = tmp_path / f"f.{SUFFIX[kind]}"
    deep = "[" * 100_000 + "]" * 100_000
    path.write_text(f"x = {deep}\n" if SUFFIX[kind] == "toml" else deep)
    _one_line(lambda: _load(kind)(path), "f." + SUFFIX[kind])
    huge = "9" * 5000
    path.write_text(f"x = {huge}\n" if SUFFIX[kind] == "toml" else f'{{"x": {huge}}}')
    _one_line(lambda: _load(kind)(path), "f." + SUFFIX[kind], "too long")


def test_a_huge_float_is_refused_as_not_finite(tmp_path):
    text = json.dumps(MAP).replace(str(MAP["rated_power_kw"]), "1" * 5000 + ".0", 1)
    _one_line(lambda: load_motor_map(_map_file(tmp_path, text)), "rated_power_kw = inf")


def _csv(tmp_path, text):
    path = tmp_path / "c.csv"
    path.write_text(text)
    return path


def test_a_200_kb_csv_field_is_one_line(tmp_path):
    path = _csv(tmp_path, "time_s,speed_kmh\n0,0\n1," + "5" * 200_000 + "\n2,0\n")
    _one_line(lambda: load_cycle(path), "c.csv line 3", "field limit")


def test_a_duplicated_csv_column_is_named(tmp_path):
    path = _csv(tmp_path, "time_s,speed_kmh,time_s\n0,0,0\n1,5,1\n2,0,2\n")
    _one_line(lambda: load_cycle(path), "columns = 'time_s'", "repeated")


def test_csv_errors_give_the_files_own_line_number(tmp_path):
    path = _csv(tmp_path, "time_s,speed_kmh\n\n0,0\n\n\n1,5\n3,x\n")
    _one_line(lambda: load_cycle(path), "speed_kmh at line 7 = 'x'")
    path = _csv(tmp_path, "time_s,speed_kmh\n\n0,0\n\n\n2,5\n1,0\n")
    _one_line(lambda: load_cycle(path), "time_s at line 7 = 1")


def test_an_unrelated_file_as_a_cycle_is_not_quoted(tmp_path):
    secret = "the first line of someone's notes, not a header"
    path = _csv(tmp_path, f"{secret}\nmore notes\nand more\n")
    message = _one_line(lambda: load_cycle(path), "c.csv", "header of time_s")
    assert "notes" not in message
    path = _csv(tmp_path, "time_s,speed_kmh\n0,0\n1,5,private words\n2,0\n")
    message = _one_line(lambda: load_cycle(path), "line 3 = '3 values'")
    assert "private" not in message


def test_finite_numbers_in_arrays_still_load(tmp_path):
    m = load_motor_map(_map_file(tmp_path, json.dumps(MAP)))
    assert np.isfinite(m.loss).all()


TINY_RUN = """
name = "tiny"
topologies = ["IWM-SA"]
objectives = ["energy", "accel"]
[algorithm]
population = 8
generations = 1
"""


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    import evpowertrain as evpt

    folder = tmp_path_factory.mktemp("run")
    (folder / "tiny.toml").write_text(TINY_RUN)
    evpt.run_study(evpt.load_study(folder / "tiny.toml"), folder / "out")
    return folder / "out"


def _edited(saved, tmp_path, file, edit):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(saved, out)
    (out / file).write_text(edit((out / file).read_text()))
    return out


@pytest.mark.parametrize(
    ("file", "edit", "words"),
    [
        ("study.json", lambda t: t[:-5], ["study.json", "valid JSON"]),
        ("study.json", lambda t: "[1, 2]", ["study.json", "a JSON object"]),
        ("fronts.csv", lambda t: t.replace(",feasible,", ",feasable,", 1), ["fronts.csv columns"]),
        (
            "fronts.csv",
            lambda t: t.replace(",True,", ",maybe,", 1),
            ["feasible at line 2 = 'maybe'"],
        ),
        ("hypervolume.csv", lambda t: t.replace("\n", "\nunladen,IWM-SA,word,x\n", 1), ["word"]),
    ],
)
def test_a_hand_edited_results_folder_is_one_line(saved, tmp_path, file, edit, words):
    from evpowertrain.results import read_run

    out = _edited(saved, tmp_path, file, edit)
    _one_line(lambda: read_run(out), *words)


def test_a_word_in_a_numeric_column_is_named(saved, tmp_path):
    from evpowertrain.results import read_run

    def edit(text):
        lines = text.splitlines()
        cells = lines[1].split(",")
        cells[lines[0].split(",").index("cost_usd")] = "cheap"
        return "\n".join([lines[0], ",".join(cells), *lines[2:]]) + "\n"

    out = _edited(saved, tmp_path, "fronts.csv", edit)
    _one_line(lambda: read_run(out), "cost_usd at line 2 = 'cheap'", "a number")


def test_feasible_reads_only_true_false_one_zero(saved, tmp_path):
    from evpowertrain.results import read_run

    run = read_run(saved)
    assert run.pareto["feasible"].dtype == bool
    out = _edited(saved, tmp_path, "fronts.csv", lambda t: t.replace(",True,", ",1,"))
    assert read_run(out).pareto["feasible"].tolist() == run.pareto["feasible"].tolist()


def test_a_results_table_that_is_not_utf8_is_one_line(saved, tmp_path):
    from evpowertrain.results import read_run

    out = _edited(saved, tmp_path, "hypervolume.csv", lambda t: t)
    (out / "hypervolume.csv").write_bytes("case,topologie\ncaf\xe9,x\n".encode("latin-1"))
    _one_line(lambda: read_run(out), "cannot read its results")


def _batch(**change):
    from evpowertrain.model.design import DesignBatch

    b = DesignBatch.for_topology("SM-SA", front_kw=[80.0, 90.0], front_ratio=8.0)
    fields = ("drive", "machine_kw", "gear_ratio", "cells_series", "cells_parallel", "names")
    return DesignBatch(**{**{f: getattr(b, f) for f in fields}, **change})


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"drive": np.array([[1.5, 0], [1, 0]])}, ["drive[0][front] = 1.5", "whole code"]),
        ({"names": ("IWM-SA", "SM-SA")}, ["names[0] = 'IWM-SA'", "drive[0] = [1, 0]"]),
        # names are checked once each; the error is the first row's that fails
        ({"names": ("SM-SA", "IWM-SA")}, ["names[1] = 'IWM-SA'", "drive[1] = [1, 0]"]),
        ({"names": ("SM-SA", "nope")}, ["names[1]", "nope"]),
        ({"names": ("IWM-SA", "nope")}, ["names[0] = 'IWM-SA'"]),
        ({"drive": np.array([1, 0])}, ["drive = 'shape (2,)'"]),
        ({"machine_kw": [[80.0, 0.0]]}, ["machine_kw = 'shape (1, 2)'", "shape (2, 2)"]),
        ({"cells_parallel": np.array(["2", "2"])}, ["cells_parallel", "array of text"]),
    ],
)
def test_design_batch_checks_shapes_codes_and_names(change, words):
    _one_line(lambda: _batch(**change), *words)


def test_design_batch_takes_lists_and_integer_arrays():
    batch = _batch(drive=[[1, 0], [1, 0]], machine_kw=np.array([[80, 0], [90, 0]]))
    assert batch.machine_kw.dtype == float and batch.drive.dtype == np.int64


def test_default_design_names_the_quantity_given(leaf):
    from evpowertrain.model.design import default_design

    _one_line(lambda: default_design(leaf, "DM-DA", total_kw=-80), "total_kw = -80", "0.2 to 4000")
    _one_line(lambda: default_design(leaf, "SM-SA", front_ratio=0.0), "front_ratio = 0")
