"""The benchmarks run and print the documented JSON (smoke tests, not timings)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).parents[1] / "benchmarks" / "throughput.py"
PLOT = SCRIPT.parent / "plot_throughput.py"
PRESETS = {"SM-SA", "DM-DA", "IWM-SA", "IWM-DA"}


def _run(*args, script=SCRIPT, timeout=600):
    return subprocess.run(
        [sys.executable, str(script), *args], capture_output=True, text=True, timeout=timeout
    )


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """One tiny sweep (batches of 8 and 20, one and two threads), its JSON and its figure."""
    figure = tmp_path_factory.mktemp("bench") / "throughput.png"
    done = _run(
        "--designs", "20", "--batch-sizes", "8", "--threads", "1,2", "--seconds", "0.01",
        "--no-fastsim", "--json", "--quiet", "--figure", str(figure),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout), figure


def test_benchmark_json_keys(tiny_run):
    out, _ = tiny_run
    assert set(out["designs_per_s"]) == PRESETS
    assert all(rate > 0 for rate in out["designs_per_s"].values())
    assert out["steps_per_s"] > 0
    assert "fastsim_steps_per_s" in out and "ratio_to_fastsim" in out


def test_sweep_has_both_kernels_threads_and_sizes_with_ratios(tiny_run):
    out, _ = tiny_run
    assert out["batch_sizes"] == [8, 20] and out["thread_counts"] == [1, 2]
    assert out["kernels"] == ["block", "reference"] and out["cadc_steps"] == 3143
    assert set(out["sweep"]) == set(out["table"]) == set(out["ratios"]) == PRESETS
    for preset, by_kernel in out["sweep"].items():
        for threads in ("1", "2"):
            for n in ("8", "20"):
                new, ref = (by_kernel[k][threads][n] for k in ("block", "reference"))
                for point in (new, ref):
                    assert point["evals_per_s"] > 0 and point["calls"] >= 1
                    assert 1 < point["ns_per_step_cadc"] < 1e6
                ratio = out["ratios"][preset][threads][n]
                assert ratio == pytest.approx(new["evals_per_s"] / ref["evals_per_s"], rel=1e-2)
            assert all(out["table"][preset][k][threads] > 0 for k in ("block", "reference"))


def test_acceptance_fields_and_cpu(tiny_run):
    out, _ = tiny_run
    acc = out["acceptance"]
    assert acc["batch_designs"] == 20
    assert acc["sm_sa_ratio_2t"]["value"] == out["ratios"]["SM-SA"]["2"]["20"]
    assert acc["dm_da_evals_per_s"]["value"] == out["table"]["DM-DA"]["block"]["2"]
    ns = out["sweep"]["SM-SA"]["block"]["1"]["20"]["ns_per_step_cadc"]
    assert acc["sm_sa_ns_per_step_1t_cadc"] == {"value": ns, "target": "<= 15", "met": ns <= 15}
    for key in ("sm_sa_ratio_2t", "dm_da_ratio_2t", "sm_sa_evals_per_s", "dm_da_evals_per_s"):
        assert acc[key]["target"].startswith(">= ")
        assert acc[key]["met"] == (acc[key]["value"] >= float(acc[key]["target"][3:]))
    assert isinstance(out["cpu"]["model"], str) and out["cpu"]["model"]
    flags = set(out["cpu"]["simd_flags"]) | set(out["cpu"]["simd_flags_missing"])
    assert {"avx2", "avx512f", "fma"} <= flags
    if Path("/proc/stat").exists():
        assert 0.0 <= out["cpu_steal_share"] <= 1.0


def test_figure_drawn_and_redrawn_from_the_saved_json(tiny_run, tmp_path):
    out, figure = tiny_run
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    saved = tmp_path / "run.json"
    saved.write_text(json.dumps(out))
    again = tmp_path / "again.svg"
    done = _run(str(saved), str(again), script=PLOT)
    assert done.returncode == 0, done.stderr
    assert "<svg" in again.read_text()
    legacy = tmp_path / "legacy.json"
    legacy.write_text(json.dumps({"designs_per_s": {"SM-SA": 1}}))
    done = _run(str(legacy), str(tmp_path / "x.png"), script=PLOT)
    assert done.returncode == 2 and "throughput.py --json" in done.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--batch-sizes", "64,abc"], "comma-separated list of whole numbers"),
        (["--batch-sizes", "0"], "whole numbers >= 1"),
        (["--threads", "1,64"], "numba has"),
        (["--figure", "out.txt"], ".png, .svg or .pdf"),
        (["--no-sweep", "--figure", "out.png"], "leave out --no-sweep"),
    ],
)
def test_bad_options_are_refused_clearly(args, message):
    done = _run(*args, "--no-fastsim", timeout=120)
    assert done.returncode == 2 and message in done.stderr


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
