"""Reading an explorer page back in the tests (tests/ is on sys.path): its embedded data, the
checks that it is self-contained, and a results folder copied to damage or write again."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path


def page_data(path: Path) -> dict:
    """The JSON data embedded in an explorer page (`<script id="evpt-data">`)."""
    text = path.read_text(encoding="utf-8")
    found = re.search(r'<script id="evpt-data" type="application/json">(.*?)</script>', text, re.S)
    assert found, "no data in the page"
    return json.loads(found.group(1).replace("<\\/", "</"))


def assert_self_contained(page: str) -> None:
    """Nothing loaded from outside the page, and the page draws and says when it has."""
    assert "<script src=" not in page and "<link " not in page
    assert "Plotly.newPlot" in page and "window.evptReady = true" in page


def copy_results(folder: Path, dest: Path) -> Path:
    """A copy of the results folder `folder` at `dest`, without its figures and its page."""
    shutil.copytree(folder, dest, ignore=shutil.ignore_patterns("*.png", "*.svg", "*.html"))
    return dest
