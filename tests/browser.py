"""Headless-Chromium support for the tests of HTML pages (the explorer): pytest fixtures and
helpers, imported by a test module as the other helper modules are (tests/ is on sys.path):

    from browser import (
        browser_fixture,  # noqa: F401 (the fixture `browser`)
        open_file,
        page_fixture,  # noqa: F401 (the fixture `page`)
        screenshot,
    )

and asks for the fixtures by name, `def test_x(page): ...`. (The functions are named apart from
the fixtures so that a test's `page` argument does not shadow an import, which ruff reports.)

- `browser` (module scope): a Playwright `Browser`, the system Chromium found by
  `chromium_path()`, headless, WebGL through SwiftShader (plotly's 3-D traces draw without a
  GPU). Playwright never downloads a browser. No Chromium: the test fails if $CI is set (CI must
  run these tests), else it is skipped.
- `page` (function scope): a Playwright `Page` in a fresh 1400x1000 context, with one attribute
  added, `page.console_errors`: a list of str, one per console message of type "error"
  ("console.error: <text>") and per uncaught exception in the page ("pageerror: <message>"),
  in the order they came. Closed after the test.
- `new_page(browser)`: the same page for a fixture of wider scope (one page load shared by a
  module's tests); close it with `page.context.close()`.
- `open_file(page, path)`: opens a local HTML file and waits for the page's
  `window.evptReady === true` (set when everything is drawn).
- `screenshot(page, name, tmp_path)`: a full-page PNG, to $EVPT_SCREENSHOT_DIR if set (to keep
  and look at), else to `tmp_path / "screenshots"`.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from playwright.sync_api import Error as PlaywrightError
from playwright.sync_api import sync_playwright

#: Executables tried in turn when $EVPT_CHROMIUM is not set.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
#: WebGL on the CPU: headless Chromium has no GPU, and plotly's scatter3d needs WebGL.
CHROMIUM_ARGS = ["--enable-unsafe-swiftshader", "--use-angle=swiftshader"]
VIEWPORT = {"width": 1400, "height": 1000}
#: How long `open_file` waits for the page to load and set `window.evptReady` (ms).
READY_TIMEOUT_MS = 60_000
MISSING = "no chromium: apt-get install chromium (or set EVPT_CHROMIUM)"


def chromium_path() -> str | None:
    """$EVPT_CHROMIUM if set, else the first of `CHROMIUM_NAMES` on PATH, else None."""
    if os.environ.get("EVPT_CHROMIUM"):
        return os.environ["EVPT_CHROMIUM"]
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


def _on_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


@pytest.fixture(scope="module", name="browser")
def browser_fixture():
    """Headless system Chromium (a Playwright `Browser`), one per test module."""
    path = chromium_path()
    if path is None:
        if _on_ci():
            pytest.fail(f"{MISSING}; CI is set, so the browser tests must run")
        pytest.skip(MISSING)
    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(
            executable_path=path, headless=True, args=CHROMIUM_ARGS
        )
        try:
            yield launched
        finally:
            launched.close()


def new_page(browser):
    """A fresh 1400x1000 page (in its own context) whose `console_errors` list collects the
    page's errors; close it with `page.context.close()`."""
    context = browser.new_context(viewport=VIEWPORT)
    new = context.new_page()
    errors: list[str] = []
    new.console_errors = errors

    def on_console(message):
        if message.type == "error":
            errors.append(f"console.error: {message.text}")

    new.on("console", on_console)
    new.on("pageerror", lambda error: errors.append(f"pageerror: {error.message}"))
    return new


@pytest.fixture(name="page")
def page_fixture(browser):
    """A fresh 1400x1000 page whose `console_errors` list collects the page's errors."""
    new = new_page(browser)
    try:
        yield new
    finally:
        new.context.close()


def open_file(page, path: str | Path) -> None:
    """Open the local HTML file `path` in `page` and wait until it sets `window.evptReady` to
    true; AssertionError, with the page's errors so far, if it has not within 60 s."""
    url = Path(path).resolve().as_uri()
    try:
        page.goto(url, timeout=READY_TIMEOUT_MS)
        page.wait_for_function("window.evptReady === true", timeout=READY_TIMEOUT_MS)
    except PlaywrightError as err:  # TimeoutError is a subclass
        errors = getattr(page, "console_errors", [])
        raise AssertionError(
            f"{url} did not set window.evptReady = true: {err.message.splitlines()[0]}; "
            f"page errors so far: {errors}"
        ) from err


def screenshot(page, name: str, tmp_path: Path | None = None) -> Path:
    """A full-page PNG of `page` as `<name>.png` in $EVPT_SCREENSHOT_DIR if set, else in
    `tmp_path / "screenshots"`; its path."""
    if os.environ.get("EVPT_SCREENSHOT_DIR"):
        folder = Path(os.environ["EVPT_SCREENSHOT_DIR"])
    elif tmp_path is not None:
        folder = Path(tmp_path) / "screenshots"
    else:
        raise ValueError("screenshot: pass tmp_path, or set EVPT_SCREENSHOT_DIR")
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.png"
    page.screenshot(path=str(path), full_page=True)
    return path
