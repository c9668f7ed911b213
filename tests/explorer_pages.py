"""Reading an explorer page back in the tests (tests/ is on sys.path): its embedded data, the
checks that it is self-contained, and a results folder copied to damage or write again."""

from __future__ import annotations

import shutil
from pathlib import Path

from evpowertrain.explorer.page import DATA_TAG
from evpowertrain.explorer.page import page_data as read_page_data


def page_data(path: Path) -> dict:
    """The JSON data embedded in an explorer page (`<script id="evpt-data">`)."""
    assert DATA_TAG in path.read_text(encoding="utf-8"), "no data in the page"
    return read_page_data(path)


def assert_self_contained(page: str) -> None:
    """Nothing loaded from outside the page, and the page draws and says when it has."""
    assert "<script src=" not in page and "<link " not in page
    assert "Plotly.newPlot" in page and "window.evptReady = true" in page


def copy_results(folder: Path, dest: Path) -> Path:
    """A copy of the results folder `folder` at `dest`, without its figures and its page."""
    shutil.copytree(folder, dest, ignore=shutil.ignore_patterns("*.png", "*.svg", "*.html"))
    return dest
