"""Cost of running on the contact-geometry table (issue 13): the same scene with
``contact.geometry: circular`` and ``profiles`` in each engine, medians of a few runs in one
process after a warm-up (compilation and the table cache excluded; the model build is timed
apart). The three runs of an engine are interleaved round by round, so that a change of the
machine's load (it is shared) falls on all of them; the ratio printed is the median of the
rounds' ratios. Usage: python tools/bench_profiles.py [--repeat N] [--duration S]"""
from __future__ import annotations

import argparse
import statistics
import time

import mbsrail
from mbsrail.engines import get_engine
from mbsrail.engines.base import drive
from mbsrail.model import build_model


def _time_runs(scenes: dict, repeat: int) -> dict:
    """{name: (median wall, model build, walls)} of the scenes' runs, interleaved: a warm-up run
    of each, then ``repeat`` rounds of one run of each."""
    runs = {}
    for name, scene in scenes.items():
        t0 = time.perf_counter()
        model = build_model(scene)
        runs[name] = (get_engine(scene.simulation.engine), model, time.perf_counter() - t0, [])
    for k in range(repeat + 1):
        for eng, model, _, walls in runs.values():
            t0 = time.perf_counter()
            res = drive(eng, model)
            if k:
                walls.append(time.perf_counter() - t0)
            assert res.ok, res.message
    return {name: (statistics.median(walls), build, walls) for name, (_, _, build, walls) in runs.items()}


def interpolation_cost(n_cols: int = 52, n_calls: int = 200_000) -> tuple[float, float]:
    """ns per contact evaluation for n_cols table lookups (the kernel reads 52 per wheelset:
    13 per contact point) by linear and by cubic (Catmull-Rom) interpolation on the 5 um grid."""
    import numpy as np

    from mbsrail.core.jit import njit

    @njit
    def lin(tab, us, u0, du):
        acc = 0.0
        for u in us:
            x = (u - u0) / du
            i = int(x)
            w = x - i
            for k in range(tab.shape[0]):
                acc += tab[k, i] * (1.0 - w) + tab[k, i + 1] * w
        return acc

    @njit
    def cub(tab, us, u0, du):
        acc = 0.0
        for u in us:
            x = (u - u0) / du
            i = int(x)
            t = x - i
            t2 = t * t
            t3 = t2 * t
            c0 = -0.5 * t3 + t2 - 0.5 * t
            c1 = 1.5 * t3 - 2.5 * t2 + 1.0
            c2 = -1.5 * t3 + 2.0 * t2 + 0.5 * t
            c3 = 0.5 * t3 - 0.5 * t2
            for k in range(tab.shape[0]):
                acc += c0 * tab[k, i - 1] + c1 * tab[k, i] + c2 * tab[k, i + 1] + c3 * tab[k, i + 2]
        return acc

    rng = np.random.default_rng(1)
    tab = rng.random((n_cols, 4801))
    us = rng.uniform(-0.006, 0.006, n_calls)
    out = []
    for fn in (lin, cub):
        fn(tab, us[:10], -0.012, 5e-6)
        t0 = time.perf_counter()
        fn(tab, us, -0.012, 5e-6)
        out.append((time.perf_counter() - t0) / n_calls * 1e9)
    return out[0], out[1]


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--speed", type=float, default=120.0, help="km/h (below both critical speeds)")
    a = p.parse_args(argv)
    lin, cub = interpolation_cost()
    print(f"table lookups per wheelset evaluation (52 columns): linear {lin:.0f} ns, cubic {cub:.0f} ns")
    for engine in ("reference", "exudyn"):
        scenes = {}
        for geom, path in (("circular", "scenes/ref_profiles.yaml"), ("profiles", "scenes/ref_profiles.yaml"),
                           ("1:20", "scenes/ref_profiles_1in20.yaml")):
            scenes[geom] = mbsrail.load_scene(path, {
                "contact.geometry": "circular" if geom == "circular" else "profiles", "simulation.engine": engine,
                "simulation.duration": a.duration,
                "simulation.transient": min(2.0, a.duration / 2), "track.speed_kmh": a.speed})
        out = _time_runs(scenes, a.repeat)
        (tc, bc, wc), (tp, bp, wp), (t20, _, w20) = out["circular"], out["profiles"], out["1:20"]
        r40 = statistics.median(p / c for p, c in zip(wp, wc))
        r20 = statistics.median(p / c for p, c in zip(w20, wc))
        print(f"{engine:9s} {a.duration:g} s at {a.speed:g} km/h: circular {tc:.3f} s, profiles 1:40 {tp:.3f} s "
              f"(ratio {r40:.2f}), 1:20 {t20:.3f} s (ratio {r20:.2f}); model build {bc:.3f} / {bp:.3f} s")

if __name__ == "__main__":
    main()
