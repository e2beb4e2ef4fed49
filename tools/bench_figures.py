#!/usr/bin/env python3
"""Render time of the run folders' figures: psd.png (the frequency run's, which that command waits
for) and floor_acceleration.png (the time-domain run's), CPU time of ``savefig`` included, median
of ``--repeat`` renders after a warm-up, the figures taken in turn.

    python tools/dev.py exec python tools/bench_figures.py [--repeat 10]

With the log axes as they are drawn (``log_y_axes``: plain-text tick labels) and, beside them,
with matplotlib's own mathtext labels (the formatter put back), so that the cost of the labels is
measured in the same process, not quoted.
"""
from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mbsrail.outputs import plots  # noqa: E402
from mbsrail.runs.driver import prepare, run_model  # noqa: E402
from mbsrail.runs.frequency_run import psd_figure_data, simulate_frequency  # noqa: E402
from mbsrail.scene.schema import load_scene  # noqa: E402

REF = ROOT / "scenes" / "ref.yaml"


def _mathtext_labels(*axes) -> None:
    """log_y_axes with matplotlib's default (mathtext) tick formatters put back."""
    from matplotlib.ticker import LogFormatterSciNotation

    _log_y_axes(*axes)
    for ax in axes:
        ax.yaxis.set_major_formatter(LogFormatterSciNotation())
        ax.yaxis.set_minor_formatter(LogFormatterSciNotation(labelOnlyBase=False))


_log_y_axes = plots.log_y_axes


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    a = ap.parse_args(argv)
    scene = load_scene(REF, ["simulation.engine=frequency"])
    run = simulate_frequency(scene, raise_unstable=True)
    psd_args = psd_figure_data(run.scene, run.response)
    ts_scene = load_scene(REF, ["simulation.engine=reference"])
    model, checks = prepare(ts_scene)
    result, summary = run_model(ts_scene, model, checks)
    floor_data = plots.figure_data(ts_scene, result, summary.to_dict())
    plots.pyplot()
    out = Path(tempfile.mkdtemp())
    cases = {"psd.png": lambda p: plots.psd_figure(p, *psd_args),
             "floor_acceleration.png": lambda p: plots.render_floor_figure(p, floor_data)}
    times: dict[tuple[str, str], list[float]] = {}
    for _ in range(a.repeat + 1):  # the first round warms up
        for name, draw in cases.items():
            for labels in ("plain text", "mathtext"):
                plots.log_y_axes = _log_y_axes if labels == "plain text" else _mathtext_labels
                t = time.process_time()
                draw(out / name)
                times.setdefault((name, labels), []).append(time.process_time() - t)
    plots.log_y_axes = _log_y_axes
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"{platform.node()}, {os.cpu_count()} cores, {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC; "
          f"load {load}; CPU time per render, median of {a.repeat}")
    for name in cases:
        plain, math = (statistics.median(times[(name, k)][1:]) for k in ("plain text", "mathtext"))
        print(f"  {name:<24} {plain:.3f} s with plain-text log labels, {math:.3f} s with mathtext "
              f"(ratio {plain / math:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
