"""How long a study's explorer page takes to write and, in headless Chromium, to draw and to
redraw when a limit moves or the case changes; and how big it is.

    python benchmarks/explorer_page.py results/paper            # after evpt study paper
    python benchmarks/explorer_page.py results/paper --repeats 5 --json

Writes RESULTS/explorer.html again (`write_explorer`, timed in-process, the first call apart
from the rest: it loads the engine's compiled kernels). In the browser each measure is
repeated on a fresh page load: the time from navigation to `window.evptReady`, from typing a
0-100 km/h limit to `window.evpt.settled()`, and from choosing the second case to settled.
Needs the test extras (playwright) and Debian's `chromium` (or $EVPT_CHROMIUM).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import sys
import time
from pathlib import Path

ARGS = ["--enable-unsafe-swiftshader", "--use-angle=swiftshader"]  # WebGL without a GPU


def write_times(folder: Path, repeats: int) -> list[float]:
    from evpowertrain.explorer import write_explorer

    times = []
    for _ in range(repeats + 1):
        start = time.perf_counter()
        write_explorer(folder)
        times.append(time.perf_counter() - start)
    return times


def page_contents(page_file: Path) -> dict:
    """What the page holds: front designs, traced designs, and plotly.js's share of it."""
    import plotly
    from plotly.offline import get_plotlyjs

    from evpowertrain.explorer.page import page_data

    data = page_data(page_file)
    fronts = [f for case in data.get("fronts", {}).values() for f in case.values()]
    return {
        "plotly": plotly.__version__,
        "plotly_js_bytes": len(get_plotlyjs().encode("utf-8")),
        "front_designs": sum(len(f["ids"]) for f in fronts),
        "traced_designs": len(data.get("details", {})),
    }


def browser_times(page_file: Path, chromium: str, repeats: int, limit_s: float) -> dict:
    from playwright.sync_api import sync_playwright

    out: dict[str, list[float]] = {"draw_s": [], "limit_s": [], "case_s": []}
    errors: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=ARGS)
        for _ in range(repeats):
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            start = time.perf_counter()
            page.goto(page_file.resolve().as_uri(), timeout=180_000)
            page.wait_for_function("window.evptReady === true", timeout=180_000)
            out["draw_s"].append(time.perf_counter() - start)
            start = time.perf_counter()
            page.fill("#limit-accel", f"{limit_s:g}")
            page.wait_for_function("window.evpt.settled()")
            out["limit_s"].append(time.perf_counter() - start)
            cases = page.eval_on_selector_all("#case option", "os => os.map(o => o.value)")
            if len(cases) > 1:
                start = time.perf_counter()
                page.select_option("#case", cases[1])
                page.wait_for_function(
                    f"window.evpt.state.case === '{cases[1]}' && window.evpt.settled()"
                )
                out["case_s"].append(time.perf_counter() - start)
            page.close()
        version = browser.version
        browser.close()
    return {"chromium": version, "console_errors": errors, **out}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, help="results folder of evpt study paper / optimise")
    parser.add_argument("--repeats", type=int, default=3, help="repeats of each measure")
    parser.add_argument("--accel-max", type=float, default=9.9, help="the limit typed (s)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    chromium = os.environ.get("EVPT_CHROMIUM") or shutil.which("chromium")
    if chromium is None:
        print("error: no chromium (apt-get install chromium, or EVPT_CHROMIUM)", file=sys.stderr)
        return 2
    writes = write_times(args.results, args.repeats)
    page_file = args.results / "explorer.html"
    report = {
        "machine": f"{os.cpu_count()} cores, Python {platform.python_version()}",
        "page_bytes": page_file.stat().st_size,
        **page_contents(page_file),
        "write_first_s": writes[0],
        "write_s": writes[1:],
        **browser_times(page_file, chromium, args.repeats, args.accel_max),
    }
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"{page_file}: {report['page_bytes']:,} bytes; {report['machine']}")
        print(
            f"plotly {report['plotly']} (plotly.js {report['plotly_js_bytes']:,} bytes); "
            f"{report['front_designs']:,} front designs, {report['traced_designs']} traced"
        )
        print(f"write_explorer: first {writes[0]:.2f} s, then {_span(writes[1:])}")
        for key, label in (("draw_s", "drawn"), ("limit_s", "limit"), ("case_s", "case")):
            print(f"Chromium {report['chromium']} {label}: {_span(report[key])}")
    return 1 if report["console_errors"] else 0


def _span(values: list[float]) -> str:
    if not values:
        return "-"
    median = statistics.median(values)
    return f"median {median:.2f} s (min {min(values):.2f}, max {max(values):.2f})"


if __name__ == "__main__":
    sys.exit(main())
