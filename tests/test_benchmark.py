"""The throughput benchmark runs and prints the documented JSON (a smoke test, not a timing)."""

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
