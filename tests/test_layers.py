"""The architecture: each layer imports only the layers below it, and nothing imports in a cycle.

The contracts are in `.importlinter` at the repository root; `lint-imports` (import-linter)
checks them. The second test plants an upward import in a copy of the package to show that the
check can fail.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
CONFIG = ROOT / ".importlinter"
LINT = Path(sys.executable).with_name("lint-imports")

pytestmark = pytest.mark.skipif(not LINT.exists(), reason="import-linter is not installed")


def _lint(src: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(src)}
    return subprocess.run(
        [str(LINT), str(CONFIG), "--no-cache"],
        capture_output=True,
        text=True,
        env=env,
        cwd=src,
        check=False,
    )


def test_the_layers_and_no_cycles_hold():
    run = _lint(ROOT / "src")
    assert run.returncode == 0, run.stdout + run.stderr
    assert "2 kept, 0 broken" in run.stdout


def test_an_upward_import_breaks_the_layers(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(ROOT / "src" / "evpowertrain", src / "evpowertrain")
    gearbox = src / "evpowertrain" / "model" / "gearbox.py"
    upward = "\nfrom evpowertrain.reporting import report  # noqa: F401\n"
    gearbox.write_text(gearbox.read_text() + upward)
    run = _lint(src)
    assert run.returncode != 0
    assert "evpowertrain.model is not allowed to import evpowertrain.reporting" in run.stdout
    assert "evpowertrain.model.gearbox -> evpowertrain.reporting.report" in run.stdout
