#!/usr/bin/env python3
"""Render time of the run folders' figures: psd.png (the frequency run's, which that command waits
for) and floor_acceleration.png (the time-domain run's), CPU time of ``savefig`` included, median
of ``--repeat`` renders after a warm-up, the figures taken in turn.

    python tools/dev.py exec python tools/bench_figures.py [--repeat 10]

As they are drawn, and beside that with one of two choices undone, so that what each saves is
measured in the same process, not quoted:
- ``mathtext``: matplotlib's own mathtext tick labels on the log axes (``log_y_axes`` otherwise
  writes the same labels in plain text);
- ``auto title``: matplotlib's automatic title placement (``fixed_title_subplots`` otherwise puts
  each title at its axes' top); the PNG must be the same, byte for byte, and is checked.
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

    _AS_DRAWN["log_y_axes"](*axes)
    for ax in axes:
        ax.yaxis.set_major_formatter(LogFormatterSciNotation())
        ax.yaxis.set_minor_formatter(LogFormatterSciNotation(labelOnlyBase=False))


def _auto_title_subplots(plt, *args, **kwargs):
    return plt.subplots(*args, **kwargs)


_AS_DRAWN = {"log_y_axes": plots.log_y_axes, "fixed_title_subplots": plots.fixed_title_subplots}
VARIANTS = {"as drawn": {}, "mathtext": {"log_y_axes": _mathtext_labels},
            "auto title": {"fixed_title_subplots": _auto_title_subplots}}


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
    png: dict[tuple[str, str], bytes] = {}
    for _ in range(a.repeat + 1):  # the first round warms up
        for name, draw in cases.items():
            for variant, swapped in VARIANTS.items():
                for attr, fn in {**_AS_DRAWN, **swapped}.items():
                    setattr(plots, attr, fn)
                path = out / f"{variant.replace(' ', '_')}_{name}"
                t = time.process_time()
                draw(path)
                times.setdefault((name, variant), []).append(time.process_time() - t)
                png[(name, variant)] = path.read_bytes()
    for attr, fn in _AS_DRAWN.items():
        setattr(plots, attr, fn)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"{platform.node()}, {os.cpu_count()} cores, {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC; "
          f"load {load}; CPU time per render, median of {a.repeat}")
    same = True
    for name in cases:
        drawn = statistics.median(times[(name, "as drawn")][1:])
        others = []
        for variant in VARIANTS:
            if variant != "as drawn":
                other = statistics.median(times[(name, variant)][1:])
                others.append(f"{other:.3f} s with {variant} (ratio {drawn / other:.2f})")
        identical = png[(name, "as drawn")] == png[(name, "auto title")]
        same &= identical
        print(f"  {name:<24} {drawn:.3f} s as drawn; " + "; ".join(others)
              + f"; PNG with auto title {'identical' if identical else 'DIFFERENT'}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
