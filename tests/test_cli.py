"""The `evpt` command line: JSON output, traces, and one-line errors with exit status 2."""

import json
import subprocess
import sys

import pytest


def evpt(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "evpowertrain", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


def test_simulate_json_has_the_documented_keys(tmp_path):
    trace = tmp_path / "trace.csv"
    done = evpt(
        "simulate", "--topology", "IWM-SA", "--cycle", "nedc", "--json", "--trace", str(trace)
    )
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    for key in (
        "energy_kwh_per_100km",
        "accel_0_100_s",
        "cost_usd",
        "mass_kg",
        "range_nedc_km",
        "feasible",
        "infeasible_reason",
    ):
        assert key in out
    assert out["feasible"] is True and out["topology"] == "IWM-SA"
    assert trace.read_text().splitlines()[0].startswith("time_s,dt_s,speed_kmh")


def test_infeasible_design_reports_reason_not_crash():
    done = evpt("simulate", "--total-kw", "15", "--json")
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["feasible"] is False and out["energy_kwh_per_100km"] is None
    assert "torque" in out["infeasible_reason"]


def _write(path, text):
    path.write_text(text)
    return str(path)


def _vehicle_with(tmp_path, old, new):
    from importlib import resources

    text = (resources.files("evpowertrain") / "data" / "leaf_baseline.toml").read_text()
    assert old in text
    return _write(tmp_path / "vehicle.toml", text.replace(old, new))


def _map_with(tmp_path, change):
    from importlib import resources

    raw = json.loads(
        (resources.files("evpowertrain") / "data" / "maps" / "leaf_80kw_pmsm.json").read_text()
    )
    change(raw)
    return _write(tmp_path / "map.json", json.dumps(raw))


def _nan_loss(raw):
    raw["loss_w"][3][4] = float("nan")


def _motoring_only(raw):
    keep = [j for j, t in enumerate(raw["torque_nm"]) if t >= 0]
    raw["torque_nm"] = [raw["torque_nm"][j] for j in keep]
    raw["loss_w"] = [[row[j] for j in keep] for row in raw["loss_w"]]


@pytest.mark.parametrize(
    ("case", "needle"),
    [
        ("negative mass", "body.kerb_mass_kg = -5 is not allowed"),
        ("unknown topology", "topology 'XM-SA' is not recognised"),
        ("unknown cycle", "cycle 'artemis' is not recognised"),
        ("decreasing time", "time_s at line 4"),
        ("map with NaN", "loss_w[3][4]"),
        ("map without generating half", "generating half is missing"),
        ("malformed TOML", "malformed TOML"),
        ("unknown key", "Did you mean 'body.payload_kg'"),
        ("misspelt section", "key 'bodyy' is not recognised"),
        ("infinite payload", "body.payload_kg = inf is not allowed"),
        ("zero power", "machine_kw[0][front] = 0 is not allowed"),
        ("option for an undriven axle", "rear_kw = 50 is not allowed"),
        ("not a number", "Invalid value for '--total-kw'"),
        ("unknown option", "No such option: --bogus"),
        ("trace into a missing folder", "--trace = "),
        ("cycle name in capitals", "Did you mean 'cadc'"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, case, needle):
    args = {
        "negative mass": lambda: [
            _vehicle_with(tmp_path, "kerb_mass_kg = 1521.0", "kerb_mass_kg = -5.0")
        ],
        "unknown topology": lambda: ["--topology", "XM-SA"],
        "unknown cycle": lambda: ["--cycle", "artemis"],
        "decreasing time": lambda: [
            "--cycle",
            _write(tmp_path / "c.csv", "time_s,speed_kmh\n0,0\n2,5\n1,0\n"),
        ],
        "map with NaN": lambda: [
            _vehicle_with(tmp_path, '"leaf_80kw_pmsm.json"', repr(_map_with(tmp_path, _nan_loss)))
        ],
        "map without generating half": lambda: [
            _vehicle_with(
                tmp_path, '"leaf_80kw_pmsm.json"', repr(_map_with(tmp_path, _motoring_only))
            )
        ],
        "malformed TOML": lambda: [_write(tmp_path / "v.toml", "[body\nmass = 3\n")],
        "unknown key": lambda: [_vehicle_with(tmp_path, "payload_kg = 0.0", "payload_kgs = 0.0")],
        "misspelt section": lambda: [_vehicle_with(tmp_path, "[body]", "[bodyy]")],
        "infinite payload": lambda: ["--payload-kg", "inf"],
        "zero power": lambda: ["--total-kw", "0"],
        "option for an undriven axle": lambda: ["--topology", "SM-SA", "--rear-kw", "50"],
        "not a number": lambda: ["--total-kw", "abc"],
        "unknown option": lambda: ["--bogus"],
        "trace into a missing folder": lambda: ["--trace", str(tmp_path / "no" / "t.csv")],
        "cycle name in capitals": lambda: ["--cycle", "CADC"],
    }[case]()
    done = evpt("simulate", *args)
    assert done.returncode == 2, (done.stdout, done.stderr)
    message = done.stderr.strip()
    assert needle in message
    assert "Traceback" not in done.stderr and len(message.splitlines()) == 1


def test_cycles_lists_every_cycle():
    done = evpt("cycles")
    assert done.returncode == 0
    for name in ("cadc", "cadc130", "nedc", "wltc3b", "udds", "hwfet", "cadc_motorway150"):
        assert name in done.stdout
