#!/usr/bin/env python3
"""Speed of mbsrail, measured against baselines run in this same process.

    python tools/dev.py exec python tools/benchmark.py [--repeat 5] [--skip-exudyn] [--no-cold] [--skip-study]

Prints each figure next to its goal (issue 14): the commands' wall times, warm and cold
(tools/bench_commands.py; the frequency-engine run against the reference run, issue 18), the
engines' real-time factors, the right-hand side's cost by part (tools/profile_rhs.py), the Exudyn
step by part (tools/profile_exudyn.py) and the studies' per-task overhead (tools/bench_study.py).
Against an older checkout: tools/bench_engine_against.py (the engine), tools/bench_commands.py
--against (the commands). Reports medians (the machine has 2 shared cores) of:
- the reference engine (numba RK4) on scenes/ref.yaml: the full model (Polach with spin, the
  normal-force iteration, the flange force), real-time factor = simulated / wall time;
- the baseline a user would otherwise write: the very same model imported as plain Python and
  numpy (numba disabled at import) under ``scipy.integrate.solve_ivp`` (LSODA), and the ratio;
- the Exudyn engine on the same scene (issue 3), if installed;
- the frequency engine: one ``mbsrail.simulate`` of the same scene, least CPU time of 60
  (tools/bench_frequency.py; issue 18's goal <= 3.7 ms);
- the MCAP/rerun log writer per logged sample (issue 4), if present;
- optionally the five seed studies on Dask (issue 5).
No timing is asserted anywhere in the tests: this script is where speed is measured.
"""
from __future__ import annotations

import argparse
import importlib
import statistics
import sys
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

from mbsrail.model import build_model  # noqa: E402
from mbsrail.scene.schema import load_scene  # noqa: E402

REF = ROOT / "scenes" / "ref.yaml"


def import_plain_python():
    """Import mbsrail's model and reference engine again with numba disabled (same source)."""
    saved = {k: v for k, v in sys.modules.items() if k == "mbsrail" or k.startswith("mbsrail.")}
    for k in saved:
        del sys.modules[k]
    numba.config.DISABLE_JIT = True
    try:
        model_mod = importlib.import_module("mbsrail.model")
        ref_mod = importlib.import_module("mbsrail.engines.reference")
        scene_mod = importlib.import_module("mbsrail.scene.schema")
    finally:
        numba.config.DISABLE_JIT = False
        for k in [k for k in sys.modules if k == "mbsrail" or k.startswith("mbsrail.")]:
            del sys.modules[k]
        sys.modules.update(saved)
    return scene_mod, model_mod, ref_mod


def median_rtf(fn, repeat: int) -> tuple[float, float]:
    """(median RTF, median wall) of ``fn() -> (simulated s, wall s)``."""
    runs = [fn() for _ in range(repeat)]
    walls = [w for _, w in runs]
    sim = runs[0][0]
    return sim / statistics.median(walls), statistics.median(walls)


def bench_reference(repeat: int, step: float | None = None) -> dict:
    from mbsrail.engines import reference

    scene = load_scene(REF, ["simulation.engine=reference"] + ([f"simulation.step={step}"] if step else []))
    model = build_model(scene)
    reference.simulate(model)  # compile / load the cache

    def once():
        r = reference.simulate(model)
        assert r.ok, r.message
        return float(r.t[-1]), r.wall_time_s

    rtf, wall = median_rtf(once, repeat)
    return {"rtf": rtf, "wall_s": wall, "step_s": scene.simulation.step, "duration_s": scene.simulation.duration}


def bench_baseline(repeat: int, duration: float) -> dict:
    """The same right-hand side, plain Python/numpy, under solve_ivp LSODA (what a user writes)."""
    from scipy.integrate import solve_ivp

    scene_mod, model_mod, ref_mod = import_plain_python()
    scene = scene_mod.load_scene(REF, [f"simulation.duration={duration}", "simulation.transient=0.5"])
    model = model_mod.build_model(scene)
    lay = model.layout
    sy = ref_mod.system(model)
    w = ref_mod.work(sy)
    xd, loads, zeta = np.empty(lay.n_state), np.empty((lay.n_wheelsets, ref_mod.N_LOAD)), np.empty(lay.n_wheelsets)

    def f(t, x):
        ref_mod.rhs(t, x, sy, xd, loads, zeta, w)
        return xd.copy()

    def once():
        t0 = time.perf_counter()
        sol = solve_ivp(f, (0.0, duration), model.x0.copy(), method="LSODA", rtol=1e-6, atol=1e-9,
                        max_step=scene.simulation.step)
        assert sol.success, sol.message
        return duration, time.perf_counter() - t0

    rtf, wall = median_rtf(once, repeat)
    return {"rtf": rtf, "wall_s": wall, "duration_s": duration, "method": "LSODA rtol 1e-6"}


def bench_exudyn(repeat: int) -> dict | None:
    try:
        from mbsrail.engines import exudyn_engine
    except ImportError as exc:
        return {"skipped": f"Exudyn engine not available: {exc}"}
    scene = load_scene(REF, ["simulation.engine=exudyn"])  # ref.yaml's step: the cross-checked one
    model = build_model(scene)
    exudyn_engine.simulate(model)

    def once():
        r = exudyn_engine.simulate(model)
        assert r.ok, r.message
        return float(r.t[-1]), r.wall_time_s

    rtf, wall = median_rtf(once, repeat)
    return {"rtf": rtf, "wall_s": wall, "step_s": scene.simulation.step,
            "formulation": scene.simulation.exudyn_formulation}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--baseline-duration", type=float, default=2.0)
    ap.add_argument("--skip-exudyn", action="store_true")
    ap.add_argument("--with-study", action="store_true", help=argparse.SUPPRESS)  # the default now
    ap.add_argument("--skip-study", action="store_true", help="leave out the Dask studies (about 2 min)")
    ap.add_argument("--no-cold", action="store_true", help="leave out the cold-cache command runs (they recompile)")
    args = ap.parse_args(argv)
    args.with_study = not args.skip_study
    rows = []
    goals = []  # (what, measured, goal, met)
    from bench_commands import GOALS_S
    from bench_commands import bench as bench_commands

    cmds = bench_commands(ROOT, args.repeat, cold=not args.no_cold,
                          names=("help", "reference", "frequency") + (() if args.skip_exudyn else ("exudyn",)))
    for name, r in cmds.items():
        goals.append((f"command {name}, warm", f"{r['warm_s']:.2f} s", f"< {GOALS_S[name]} s", r["warm_s"] < GOALS_S[name]))
        if "cold_s" in r:
            goals.append((f"command {name}, cold (compiles)", f"{r['cold_s']:.1f} s", "(reported)", None))
    ratio = cmds["frequency"]["warm_s"] / cmds["reference"]["warm_s"]  # issue 18: no longer than a reference run
    goals.append(("command frequency / command reference (issue 18)", f"{ratio:.2f}", "<= 1", ratio <= 1.0))
    ref = bench_reference(args.repeat)
    rows.append(("reference engine (numba RK4)", f"{ref['rtf']:.0f}x real time",
                 f"{ref['duration_s']:g} s in {ref['wall_s'] * 1e3:.0f} ms, step {ref['step_s'] * 1e3:g} ms (ref.yaml)"))
    half = bench_reference(args.repeat, step=ref["step_s"] / 2)
    rows.append(("  at half the step", f"{half['rtf']:.0f}x real time",
                 f"step {half['step_s'] * 1e3:g} ms"))
    base = bench_baseline(max(1, min(args.repeat, 3)), args.baseline_duration)
    rows.append(("baseline: same RHS, plain numpy, solve_ivp", f"{base['rtf']:.2f}x real time",
                 f"{base['duration_s']:g} s in {base['wall_s']:.1f} s ({base['method']})"))
    rows.append(("  ratio reference / baseline", f"{ref['rtf'] / base['rtf']:.0f}x", ""))
    from bench_frequency import simulate_time

    fr_wall, fr_cpu = simulate_time(REF, n=60)
    rows.append(("frequency engine, one mbsrail.simulate", f"{fr_cpu * 1e3:.2f} ms CPU",
                 f"least of 60 calls ({fr_wall * 1e3:.2f} ms wall), tangent"))
    goals.append(("frequency engine, one mbsrail.simulate (issue 18)", f"{fr_cpu * 1e3:.2f} ms", "<= 3.7 ms",
                  fr_cpu <= 3.7e-3))
    if not args.skip_exudyn:
        ex = bench_exudyn(max(1, min(args.repeat, 3)))
        if ex and "rtf" in ex:
            rows.append((f"Exudyn engine ({ex['formulation']})", f"{ex['rtf']:.1f}x real time",
                         f"step {ex['step_s'] * 1e3:g} ms; reference / Exudyn = {ref['rtf'] / ex['rtf']:.1f}"))
        elif ex:
            rows.append(("Exudyn engine", "-", ex["skipped"]))
    try:
        from bench_logging import bench_logging

        lg = bench_logging(repeats=max(1, min(args.repeat, 3)))
        rows.append(("MCAP log writer", f"{lg['mcap_us_per_logged_sample']:.1f} us/sample",
                     f"{lg['logged_samples']} samples at {lg['log_rate_hz']:g} Hz, {lg['channels']} channels, "
                     f"{lg['mcap_bytes_per_logged_sample']:.0f} B/sample; live rerun sink "
                     f"{lg['live_us_per_logged_sample']:.0f} us/sample"))
    except ImportError:
        rows.append(("MCAP log writer", "-", "tools/bench_logging.py not present"))
    if args.with_study:
        import json

        from bench_study import bench_study

        st = bench_study()
        rows.append(("studies on Dask (details below)", "", ""))
        study_text = json.dumps(st, indent=2, default=float)
    else:
        study_text = ""
    goals.append(("reference engine, ref.yaml at 5 ms", f"{ref['rtf']:.0f}x", ">= 1000x", ref["rtf"] >= 1000))
    # issue 18: "the speed unchanged or better", as these figures of the day it was filed; measured
    # side by side with an older checkout by tools/bench_engine_against.py (the machine is shared)
    goals.append(("reference engine unchanged (issue 18)", f"{ref['rtf']:.0f}x", ">= 535x", ref["rtf"] >= 535))
    ex_rtf = next((r for r in rows if r[0].startswith("Exudyn engine")), None)
    if ex_rtf is not None and ex_rtf[1] != "-":
        v = float(ex_rtf[1].split("x")[0])
        goals.append(("Exudyn engine, ref.yaml at 5 ms", f"{v:.1f}x", ">= 60x", v >= 60))
        goals.append(("Exudyn engine unchanged (issue 18)", f"{v:.1f}x", ">= 44x", v >= 44))
    from profile_rhs import profile, report

    prof = profile(args.repeat)
    rhs_ns = prof["per_call_s"]["rhs"] * 1e9
    goals.append(("one RHS call (1000x at 5 ms needs <= 1250 ns)", f"{rhs_ns:.0f} ns", "<= 1250 ns", rhs_ns <= 1250))
    if not args.skip_exudyn:
        from profile_exudyn import measure
        from profile_exudyn import report as exu_report

        exu_prof = measure(max(1, min(args.repeat, 3)), 5.0)
    if args.with_study:
        st_over = st  # noqa: F821 (set above when the studies ran)
        goals.append(("five seed studies, one command", f"{st_over['five_studies_wall_s']:.1f} s", "< 20 s",
                      st_over["five_studies_wall_s"] < 20))
        goals.append(("studies: in-task overhead per run (model, checks, statistics)",
                      f"{st_over['in_task_overhead_ms_per_run']:.0f} ms", "(reported)", None))
        thr = st_over[next(k for k in st_over if k.startswith("throughput"))]
        goals.append(("studies: Dask round trip per no-op task", f"{thr['1_workers']['dask_noop_ms_per_task']:.2f} ms",
                      "(reported)", None))
    width = max(len(r[0]) for r in rows)
    print(f"mbsrail benchmark: medians of {args.repeat} runs on {REF.name}")
    for name, value, note in rows:
        print(f"  {name:<{width}}  {value:>18}  {note}")
    print("\nRight-hand side by part (tools/profile_rhs.py):")
    print(report(prof))
    if not args.skip_exudyn:
        print("\n" + exu_report(exu_prof))
    if study_text:
        print(study_text)
    gw = max(len(g[0]) for g in goals)
    print("\nGoals (issue 14, and issue 18 where named):")
    for what, got, goal, met in goals:
        mark = "" if met is None else ("  met" if met else "  NOT met")
        print(f"  {what:<{gw}}  {got:>10}  goal {goal:<10}{mark}")
    print(f"  (load average now: {' '.join(f'{x:.1f}' for x in __import__('os').getloadavg())}; the machine is shared)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
