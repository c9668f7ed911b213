"""The benchmarks run and print the documented JSON (smoke tests, not timings)."""

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).parents[1] / "benchmarks" / "throughput.py"


def test_benchmark_json_keys():
    done = subprocess.run(
        [
            sys.executable,
            str(SCRIPT),
            "--designs",
            "20",
            "--seconds",
            "0.01",
            "--no-fastsim",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert set(out["designs_per_s"]) == {"SM-SA", "DM-DA", "IWM-SA", "IWM-DA"}
    assert all(rate > 0 for rate in out["designs_per_s"].values())
    assert out["steps_per_s"] > 0
    assert "fastsim_steps_per_s" in out and "ratio_to_fastsim" in out


def test_side_by_side_comparison_of_two_trees_json():
    # This tree against itself, one round: every topology gets a median of each and a ratio.
    compare = SCRIPT.parent / "compare.py"
    root = SCRIPT.parents[1]
    done = subprocess.run(
        [
            sys.executable,
            str(compare),
            str(root),
            "--old-python",
            sys.executable,
            "--rounds",
            "1",
            "--designs",
            "20",
            "--seconds",
            "0.01",
            "--threads",
            "1",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert {"SM-SA", "DM-DA", "IWM-SA", "IWM-DA"} <= set(out["rows"])
    for row in out["rows"].values():
        assert row["old"] > 0 and row["new"] > 0
        assert row["ratio"] == row["new"] / row["old"]
    assert out["rounds"] == 1 and out["threads"] == 1
    assert len(out["cpu_steal_share"]["old"]) == len(out["cpu_steal_share"]["new"]) == 1
