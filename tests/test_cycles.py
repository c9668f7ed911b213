"""Drive cycles: packaged traces, user CSV files, validation."""

import numpy as np
import pytest

from evpowertrain import EvptError, cycle_names, load_cycle, make_cycle
from evpowertrain.model.cycles import read_cycle_csv

# Distances from data/cycles/PROVENANCE.md (sum of 1 Hz samples).
PROVENANCE_KM = {
    "cadc_urban": 4.870,
    "cadc_rural": 17.272,
    "cadc_motorway130": 28.736,
    "cadc_motorway150": 29.545,
    "nedc": 10.931,
    "wltc3b": 23.262,
    "udds": 11.990,
    "hwfet": 16.507,
    "cadc": 51.687,
    "cadc130": 50.878,
}


@pytest.mark.parametrize("name", sorted(PROVENANCE_KM))
def test_packaged_cycle_distances_match_provenance(name):
    assert load_cycle(name).distance_km == pytest.approx(PROVENANCE_KM[name], abs=0.001)


def test_every_packaged_name_loads_and_is_listed():
    assert set(cycle_names()) == set(PROVENANCE_KM)


def test_cadc_is_urban_rural_motorway150_in_order():
    cadc = load_cycle("cadc")
    parts = [load_cycle(n) for n in ("cadc_urban", "cadc_rural", "cadc_motorway150")]
    assert cadc.time_s.size == sum(p.time_s.size for p in parts) == 3144
    np.testing.assert_array_equal(cadc.speed_mps, np.concatenate([p.speed_mps for p in parts]))
    assert np.all(np.diff(cadc.time_s) == 1.0)
    assert "motorway150" in cadc.source


def test_steps_conserve_kinetic_energy():
    c = make_cycle("t", [0, 2, 3, 7], [0, 4, 10, 0])
    v, a, dt, _ = c.steps()
    # sum of a*v*dt per step = (v1^2 - v0^2)/2 per step: 8, 42, -50.
    np.testing.assert_allclose(a * v * dt, [8.0, 42.0, -50.0])


def test_user_csv_with_kmh_and_uneven_steps(tmp_path):
    path = tmp_path / "mine.csv"
    path.write_text("time_s,speed_kmh\n0,0\n0.5,3.6\n2,36\n5,0\n")
    c = read_cycle_csv(path)
    np.testing.assert_allclose(c.speed_mps, [0, 1, 10, 0])
    # Trapezoid: 0.25 + 8.25 + 15 = 23.5 m.
    assert c.distance_km == pytest.approx(0.0235)


def test_user_csv_with_mps_and_grade(tmp_path):
    path = tmp_path / "hill.csv"
    path.write_text("time_s,speed_mps,grade_percent\n0,0,5\n1,1,5\n")
    c = load_cycle(str(path))
    np.testing.assert_allclose(c.grade, [0.05, 0.05])


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ("time_s,speed_kmh\n0,0\n2,1\n1,2\n", "time_s at line 4"),
        ("time_s,speed_kmh\n0,0\n1,-1\n2,0\n", "speed at line 3"),
        ("time_s,speed_kmh,grade\n0,0,0\n1,1,0\n2,0,0\n", "column = 'grade'"),
        ("time_s,speed_kmh,speed_mps\n0,0,0\n1,1,1\n2,0,0\n", "not both"),
        ("time_s,speed_kmh\n0,0\n1,0\n2,0\n", "a cycle that moves"),
        ("time_s,speed_kmh\n0,0\n", "samples = 1"),
        ("", "samples = 0"),
        ("time_s,speed_kmh\n0,0\n1,nan\n2,0\n", "finite"),
        ("time_s,velocity\n0,0\n1,1\n2,0\n", "column = 'velocity'"),
        ("time_s,speed_kmh\n0,0\n1,abc\n2,0\n", "'abc'"),
        ("time_s,speed_kmh\n0,0,9\n1,1\n2,0\n", "bad.csv line 2 = '3 values' is not allowed"),
    ],
)
def test_bad_cycle_csv_names_the_field(tmp_path, body, needle):
    path = tmp_path / "bad.csv"
    path.write_text(body)
    with pytest.raises(EvptError, match=needle.replace("(", r"\(")) as info:
        load_cycle(str(path))
    assert "\n" not in str(info.value)


def test_unknown_cycle_name_lists_closest_match():
    with pytest.raises(EvptError) as info:
        load_cycle("nedcc")
    message = str(info.value)
    assert "Did you mean 'nedc'" in message and "wltc3b" in message


def test_csv_saved_by_excel_with_a_byte_order_mark(tmp_path):
    path = tmp_path / "excel.csv"
    path.write_bytes("time_s,speed_kmh\r\n0,0\r\n1,3.6\r\n2,0\r\n".encode("utf-8-sig"))
    assert load_cycle(str(path)).max_speed_kmh == pytest.approx(3.6)


def test_make_cycle_counts_samples_from_1():
    with pytest.raises(EvptError, match="speed at sample 2"):
        make_cycle("x", [0.0, 1.0, 2.0], [0.0, -1.0, 0.0])


@pytest.mark.parametrize("kind", ["a link to /dev/zero", "a FIFO", "a folder"])
def test_a_cycle_file_that_is_no_regular_file_is_refused_unread(tmp_path, kind):
    """Before: read_cycle_csv read /dev/zero without end and waited on a FIFO for a writer."""
    import os

    path = tmp_path / "trace.csv"
    if kind == "a link to /dev/zero":
        path.symlink_to("/dev/zero")
    elif kind == "a FIFO":
        os.mkfifo(path)
    else:
        path.mkdir()
    allowed = {
        "a link to /dev/zero": "a character device",
        "a FIFO": "a FIFO",
        "a folder": "a folder",
    }
    with pytest.raises(EvptError, match=f"is not allowed: a regular file, not {allowed[kind]}"):
        read_cycle_csv(path)
    with pytest.raises(EvptError, match="is not allowed"):
        load_cycle(str(path))


def test_a_cycle_file_beyond_the_size_limit_is_refused(tmp_path, monkeypatch):
    from evpowertrain import errors

    path = tmp_path / "long.csv"
    path.write_text("time_s,speed_kmh\n" + "".join(f"{t},1\n" for t in range(2000)))
    assert load_cycle(str(path)).duration_s == 1999
    monkeypatch.setattr(errors, "MAX_INPUT_BYTES", 1000)
    with pytest.raises(EvptError, match=r"is not allowed: a file of at most 1000 bytes \(\d+\)"):
        load_cycle(str(path))
