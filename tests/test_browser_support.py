"""The headless-Chromium support of the browser tests (tests/browser.py), on tiny pages written
here: a self-contained plotly page (2-D and WebGL 3-D traces) opens with no errors, errors of a
page are caught, a page never ready fails with them, screenshots are PNG files. One browser."""

import plotly.graph_objects as go
import pytest
from browser import (
    browser_fixture,  # noqa: F401 (the fixture `browser`)
    chromium_path,
    open_file,
    page_fixture,  # noqa: F401 (the fixture `page`)
    screenshot,
)


@pytest.fixture(scope="module")
def plotly_page(tmp_path_factory):
    """A self-contained HTML file of a 2-D and a 3-D scatter that sets `window.evptReady` once
    plotly has drawn them."""
    fig = go.Figure(
        [
            go.Scatter(x=[1, 2, 3], y=[3, 1, 2], xaxis="x", yaxis="y"),
            go.Scatter3d(x=[1, 2, 3], y=[2, 3, 1], z=[3, 2, 1], mode="markers", scene="scene"),
        ],
        layout={"xaxis": {"domain": [0, 0.45]}, "scene": {"domain": {"x": [0.55, 1]}}},
    )
    path = tmp_path_factory.mktemp("pages") / "plotly.html"
    fig.write_html(path, include_plotlyjs=True, post_script="window.evptReady = true;")
    return path


def _write(tmp_path, body):
    path = tmp_path / "page.html"
    path.write_text(f"<!doctype html><html><body>{body}</body></html>")
    return path


def test_a_plotly_page_with_3d_opens_drawn_and_without_errors(page, plotly_page):
    open_file(page, plotly_page)
    assert page.console_errors == []
    assert page.locator(".js-plotly-plot").count() == 1
    assert page.locator(".gl-container canvas").count() >= 1  # the scene, drawn with WebGL
    assert page.evaluate("!!document.createElement('canvas').getContext('webgl')")


def test_the_errors_of_a_page_are_caught(page, tmp_path):
    path = _write(
        tmp_path,
        '<script>console.error("x"); console.log("not an error");</script>'
        '<script>throw new Error("boom")</script>'
        "<script>window.evptReady = true</script>",
    )
    open_file(page, path)
    assert page.console_errors == ["console.error: x", "pageerror: boom"]


def test_a_page_never_ready_fails_with_its_errors(page, tmp_path, monkeypatch):
    monkeypatch.setattr("browser.READY_TIMEOUT_MS", 500)
    path = _write(tmp_path, '<script>console.error("not drawn")</script>')
    with pytest.raises(AssertionError) as err:
        open_file(page, path)
    assert "did not set window.evptReady = true" in str(err.value)
    assert "console.error: not drawn" in str(err.value)


def test_a_screenshot_is_a_png_in_tmp_or_the_folder_asked_for(
    page,
    plotly_page,
    tmp_path,
    monkeypatch,
):
    open_file(page, plotly_page)
    monkeypatch.delenv("EVPT_SCREENSHOT_DIR", raising=False)
    path = screenshot(page, "plotly", tmp_path)
    assert path == tmp_path / "screenshots" / "plotly.png"
    assert path.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    monkeypatch.setenv("EVPT_SCREENSHOT_DIR", str(tmp_path / "kept"))
    assert screenshot(page, "plotly").read_bytes().startswith(b"\x89PNG")
    assert (tmp_path / "kept" / "plotly.png").is_file()


def test_the_browser_is_found_from_the_variable_or_the_path(monkeypatch, tmp_path):
    monkeypatch.setenv("EVPT_CHROMIUM", "/opt/some/chrome")
    assert chromium_path() == "/opt/some/chrome"
    monkeypatch.delenv("EVPT_CHROMIUM")
    monkeypatch.setenv("PATH", str(tmp_path))
    assert chromium_path() is None
    fake = tmp_path / "chromium-browser"
    fake.write_text("#!/bin/sh\n")
    fake.chmod(0o755)
    assert chromium_path() == str(fake)
