#!/usr/bin/env python3
"""Speed of curved track on the reference engine (issue 19: a curved route within 1.3x of the
same length of straight track).

    python tools/dev.py exec python tools/bench_route.py [--repeat 7]

The same scene (scenes/ref.yaml on the reference engine at 160 km/h, 20 s, the ORE B176
alignment) runs alternately on straight track and on two routes of the same length, each with
a clothoid transition, a left curve, a reverse transition and a right curve, so that every curve
term is evaluated at every right-hand side:
- "wide": 4000 m / 50 mm and 5000 m / 40 mm, no flange contact: the curve terms' own cost;
- "sharp": 1200 m / 120 mm and 1500 m / 100 mm, the leading wheelsets in flange contact: the
  cost of the curve terms plus that of the harder contact (more normal-force iterations).
Reports the medians of the RK4 kernel's wall time (the engine call, compiled beforehand) and
their ratios to straight track; prints the machine and the date. No test asserts a timing.

With --calls: the cost of one evaluation of the curve terms (model/rhs.py::curve_forces) in a
circular curve and in a transition, called directly and through the check that keeps them
(curve_terms_held), and the share of the wide route's evaluation times at which they are kept.

With --exudyn (4 s simulated, 1 ms step): the Exudyn engine on the same routes (its bodies moving
along them in inertial coordinates, mbsrail/engines/_exudyn_route.py, 52 coordinates) against its
straight-track formulations 'rigid' (the default) and 'tree' (21 coordinates).
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import mbsrail  # noqa: E402
from mbsrail.core.jit import njit  # noqa: E402
from mbsrail.engines import exudyn_engine, reference  # noqa: E402
from mbsrail.model import build_model  # noqa: E402
from mbsrail.model.rhs import curve_forces, curve_terms_held, system, work  # noqa: E402
from mbsrail.scene.schema import load_scene  # noqa: E402

REF = ROOT / "scenes" / "ref.yaml"
ROUTE = ("track.route.sections=[{{type: straight, length: 40}}, {{type: transition, length: 120}}, "
         "{{type: curve, length: 300, radius: {r1}, cant: {h1}}}, {{type: transition, length: 120}}, "
         "{{type: curve, length: 400, radius: {r2}, cant: {h2}, direction: right}}]")
ROUTES = {"wide": ROUTE.format(r1=4000, h1=0.05, r2=5000, h2=0.04),
          "sharp": ROUTE.format(r1=1200, h1=0.12, r2=1500, h2=0.1)}
SETS = ["simulation.engine=reference", "simulation.duration=20", "track.speed_kmh=160", "output.mcap=false",
        "output.figure=false"]


def timed(model, stepper=reference.RK4Stepper) -> float:
    """Wall time of the whole integration of ``model`` (one engine call; the Exudyn system is
    built, the reference kernel compiled, beforehand)."""
    run = stepper(model)
    t0 = time.perf_counter()
    _, failure = run.advance(run.n_steps)
    wall = time.perf_counter() - t0
    assert failure is None, failure
    return wall


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--exudyn", action="store_true", help="the Exudyn engine (4 s, 1 ms) instead of the reference")
    p.add_argument("--calls", action="store_true", help="the cost of one evaluation of the curve terms")
    a = p.parse_args(argv)
    if a.exudyn:
        return exudyn_main(a.repeat)
    if a.calls:
        return calls_main(max(a.repeat, 15))
    scenes = {"straight": load_scene(REF, SETS), **{k: load_scene(REF, [*SETS, r]) for k, r in ROUTES.items()}}
    straight = build_model(scenes["straight"])
    curved = {k: build_model(scenes[k]) for k in ROUTES}
    assert all(m.curved for m in curved.values()) and not straight.curved
    for m in (straight, *curved.values()):  # compile
        timed(m)
    times: dict[str, list[float]] = {"straight": [], **{k: [] for k in curved}}
    for _ in range(a.repeat):
        times["straight"].append(timed(straight))
        for k, m in curved.items():
            times[k].append(timed(m))
    report(times, straight.run.duration)
    for k, sc in scenes.items():  # what the right-hand side's main cost, the normal-force iteration, does there
        ch = mbsrail.simulate(sc).channels
        per = [ch[f"{w}/iterations"].mean() for w in straight.layout.wheelsets]
        print(f"{k:14s}: {np.mean(per):.2f} normal-force iterations per wheelset and evaluation (mean; "
              f"per wheelset {' / '.join(f'{x:.2f}' for x in per)})")
    return 0


@njit
def _direct(n, X0, dX, V, sy, w):
    for i in range(n):
        curve_forces(X0 + i * dX, V, 0.0, sy, w)


@njit
def _checked(n, X0, dX, V, sy, w):
    held = 0
    for i in range(n):
        X = X0 + i * dX
        if curve_terms_held(X, V, 0.0, sy.bodies.xs, sy.route.s, w.last):
            held += 1
        else:
            curve_forces(X, V, 0.0, sy, w)
    return held


def calls_main(repeat: int) -> int:
    """Per call of the curve terms (ns, the best of ``repeat`` loops of 20000 calls 1 mm apart)."""
    model = build_model(load_scene(REF, [*SETS, ROUTES["wide"]]))
    sy, V, n = system(model), float(model.V), 20000
    print(f"# {platform.node()} ({os.cpu_count()} cores), {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, "
          f"load {os.getloadavg()[0]:.2f}")
    for where, X0 in (("circular curve (300 m)", 300.0), ("transition (100 m)", 100.0)):
        for label, fn in (("curve_forces", _direct), ("through curve_terms_held", _checked)):
            w = work(sy)
            fn(n, X0, 1e-3, V, sy, w)  # compile
            best = min(_timed_loop(fn, n, X0, V, sy, w) for _ in range(repeat))
            print(f"{where:24s} {label:26s}: {best / n * 1e9:7.0f} ns per call")
    steps = reference.RK4Stepper(model)
    t = np.arange(steps.n_steps) * steps.h
    X = np.unique(V * np.concatenate([t, t + 0.5 * steps.h]))  # the RK4 stages' distinct times, in order
    w = work(sy)
    held = sum(_checked(1, float(x), 0.0, V, sy, w) for x in X)
    print(f"the wide route's {X.size} evaluation times at {steps.h * 1e3:g} ms steps: the curve terms kept at "
          f"{held / X.size:.0%}")
    return 0


def _timed_loop(fn, n, X0, V, sy, w) -> float:
    t0 = time.perf_counter()
    fn(n, X0, 1e-3, V, sy, w)
    return time.perf_counter() - t0


def exudyn_main(repeat: int) -> int:
    sets = [*SETS, "simulation.engine=exudyn", "simulation.duration=4", "simulation.transient=1",
            "simulation.step=0.001"]
    models = {f"straight-{f}": build_model(load_scene(REF, [*sets, f"simulation.exudyn_formulation={f}"]))
              for f in ("rigid", "tree")}
    models.update({k: build_model(load_scene(REF, [*sets, r])) for k, r in ROUTES.items()})
    for m in models.values():  # compile
        timed(m, exudyn_engine.ExudynStepper)
    times: dict[str, list[float]] = {k: [] for k in models}
    for _ in range(repeat):
        for k, m in models.items():
            times[k].append(timed(m, exudyn_engine.ExudynStepper))
    report(times, 4.0, base="straight-rigid", goal="")
    return 0


def report(times: dict[str, list[float]], sim: float, base: str = "straight", goal: str = " (goal <= 1.3)") -> None:
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"# {platform.node()} ({os.cpu_count()} cores, {platform.processor() or platform.machine()}), "
          f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, load {os.getloadavg()[0]:.2f}")
    for k, t in med.items():
        ratio = "" if k == base else f", {t / med[base]:.2f}x {base}{goal}"
        print(f"{k:14s}: median {t * 1e3:8.1f} ms for {sim:g} s simulated (RTF {sim / t:6.1f}x){ratio}")


if __name__ == "__main__":
    sys.exit(main())
