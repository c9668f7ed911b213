"""Screenshot of a study's explorer page in headless Chromium, as a user leaves it: the
0-100 km/h limit at 9.9 s (the paper's Table 6 setting) and one topology's constrained optimum
clicked, so that its detail view shows.

    python scripts/explorer_screenshot.py results/paper docs/figures/explorer-paper.png

Needs the test extras (playwright) and Debian's `chromium` (or $EVPT_CHROMIUM). Prints the
page's size, how long it took to draw, and the design shown; exits 1 on a console error.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

ARGS = ["--enable-unsafe-swiftshader", "--use-angle=swiftshader"]  # WebGL without a GPU


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, help="results folder holding explorer.html")
    parser.add_argument("png", type=Path, help="screenshot to write (PNG)")
    parser.add_argument("--accel-max", type=float, default=9.9, help="0-100 km/h limit (s)")
    parser.add_argument("--topology", default="DM-DA", help="whose optimum to click")
    parser.add_argument("--width", type=int, default=1400, help="viewport width (px)")
    args = parser.parse_args()
    page_file = args.results / "explorer.html"
    chromium = os.environ.get("EVPT_CHROMIUM") or shutil.which("chromium")
    if not page_file.is_file() or chromium is None:
        print(f"error: need {page_file} and chromium (or $EVPT_CHROMIUM)", file=sys.stderr)
        return 2
    errors: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=ARGS)
        page = browser.new_page(viewport={"width": args.width, "height": 1000})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        start = time.perf_counter()
        page.goto(page_file.resolve().as_uri(), timeout=120_000)
        page.wait_for_function("window.evptReady === true", timeout=120_000)
        drawn = time.perf_counter() - start
        page.type("#limit-accel", f"{args.accel_max:g}")
        page.wait_for_function("window.evpt.settled()")
        row = page.query_selector(f'#optima-table tbody tr[data-topology="{args.topology}"]')
        design = row.get_attribute("data-design-id") if row else ""
        if design:
            page.click(f'#optima-table tbody tr[data-topology="{args.topology}"] a.design')
            page.wait_for_function(
                "(id) => document.getElementById('detail-trace').dataset.design === id",
                arg=design,
            )
        page.evaluate("window.scrollTo(0, 0)")
        args.png.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(args.png), full_page=True)
        browser.close()
    size = page_file.stat().st_size / 1e6
    print(f"{page_file}: {size:.1f} MB, drawn in {drawn:.1f} s; detail of {design or 'none'}")
    print(f"screenshot: {args.png}")
    for e in errors:
        print(f"console error: {e}", file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
