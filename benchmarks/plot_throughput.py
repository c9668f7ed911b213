"""The throughput sweep as a figure: design evaluations per second against batch size.

    python benchmarks/plot_throughput.py RESULT.json FIGURE.png

RESULT.json is the output of `throughput.py --json` (saved, so that the figure can be drawn
again from the same numbers); `throughput.py --figure PATH` calls `plot` on its own run. One
panel per topology: the optimiser's evaluations per second (`sweep`, objectives.metrics) of
the block kernel (solid) and the reference (dashed), one line per thread count, both axes
logarithmic.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

STYLE = {"block": "-", "reference": "--"}
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def plot(result: dict, path: Path) -> Path:
    """Draw `result["sweep"]` into `path` (PNG, SVG or PDF by its suffix)."""
    try:
        sweep, sizes = result["sweep"], result["batch_sizes"]
    except KeyError as exc:
        raise ValueError(
            f"no {exc} in the result: give the JSON of `throughput.py --json` (this version)"
        ) from None
    presets = list(sweep)
    cols = 2 if len(presets) > 1 else 1
    rows = (len(presets) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 3.6 * rows), squeeze=False)
    for ax, preset in zip(axes.flat, presets, strict=False):
        for kernel, by_threads in sweep[preset].items():
            for i, (threads, by_size) in enumerate(by_threads.items()):
                ns = [n for n in sizes if str(n) in by_size]
                ax.plot(
                    ns,
                    [by_size[str(n)]["evals_per_s"] for n in ns],
                    STYLE.get(kernel, ":"),
                    marker="o",
                    markersize=3,
                    color=COLOURS[i % len(COLOURS)],
                    label=f"{kernel}, {threads} thread{'s' if threads != '1' else ''}",
                )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(preset)
        ax.set_xlabel("designs per batch")
        ax.set_ylabel("design evaluations / s")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(presets) :]:
        ax.set_visible(False)
    cpu = result.get("cpu", {}).get("model", "")
    target = result.get("cpu", {}).get("target")  # (runs before issue 14 have none)
    if target:
        cpu = f"{cpu}, code for {target['cpu']} ({target['vector_registers']})"
    steal = result.get("cpu_steal_share")
    note = f"{cpu}; steal {100 * steal:.0f} %" if steal is not None else cpu
    fig.suptitle(f"CADC + NEDC + 0-100 km/h per design (objectives.metrics)\n{note}", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("result", type=Path, help="JSON saved from throughput.py --json")
    parser.add_argument("figure", type=Path, help="the figure to write (.png, .svg or .pdf)")
    args = parser.parse_args(argv)
    if args.figure.suffix.lower() not in (".png", ".svg", ".pdf"):
        parser.error(f"{args.figure}: give a .png, .svg or .pdf path")
    try:
        result = json.loads(args.result.read_text())
        plot(result, args.figure)
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
