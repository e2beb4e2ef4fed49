#!/usr/bin/env python3
"""Cost per step of the Exudyn engine's rigid formulation (scenes/ref.yaml, 5 ms RK44), by parts:

- ``full``: the engine's system as it runs (wall time per step of ``SolveDynamic``, 5 RHS per
  step: RK44's 4 stages and the end-of-step accelerations that the floor sensors need);
- ``loads``: the wheel/rail user function, timed inside the run (the numba kernel, and the
  callback around it: Exudyn calls Python, which turns q, q' into arrays and returns f);
- ``no_kernel``: the same system with the kernel replaced by a no-op (the callback stays);
- ``no_connectors``: the same without the 16 spring-damper connectors and the roll bars;
- the solver's own work = full - loads (inertia, constraints, connectors, sensors, RK44);
- settings: ``safe``, Exudyn's regular module instead of exudynFast (``sys.exudynFast``, the
  module without range checks, with AVX2, which the engine selects), the sparse linear solver,
  no Lie-group integration.
Wall and CPU time per step are both reported: on a shared, oversubscribed machine the process's
CPU time is the steadier measure. Each variant runs in its own process (exudynFast must be chosen before Exudyn is imported),
medians of ``--repeat`` runs of ``--duration`` s, variants interleaved (the machine is shared).

    python tools/profile_exudyn.py [--repeat 5] [--duration 10] [--json]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VARIANTS = ("full", "safe", "no_kernel", "no_connectors", "sparse", "no_lie")


def _one(variant: str, duration: float) -> dict:
    """Run in this process: {"wall_per_step_s", "loads_per_step_s", "steps"}."""
    flags = set(variant.split("+"))
    # Exudyn's regular module is the engine's default; every variant but "safe" measures exudynFast
    os.environ["MBSRAIL_EXUDYN_FAST"] = "0" if "safe" in flags else "1"
    sys.path.insert(0, str(ROOT))
    from mbsrail.engines import _exudyn_rigid as XR  # first: it selects Exudyn's compiled module

    # isort: split
    import exudyn as exu

    from mbsrail.model import build_model
    from mbsrail.scene.schema import load_scene

    scene = load_scene(ROOT / "scenes" / "ref.yaml", [f"simulation.duration={duration}", "simulation.transient=0.5"])
    model = build_model(scene)
    if "no_connectors" in flags:
        real_layout = XR.layout

        def bare(m):
            lay = real_layout(m)
            return dataclasses.replace(lay, elements=(), roll_bars=())

        XR.layout = bare
    veh = XR.RigidVehicle(model)
    settings = veh.settings

    def tuned(t0, n):
        s = settings(t0, n)
        if "sparse" in flags:
            s.linearSolver.solverType = exu.LinearSolverType.EigenSparse
        if "no_lie" in flags:
            s.timeIntegration.explicit.useLieGroupIntegration = False
        return s

    veh.settings = tuned
    kernel = veh._kernel
    spent = [0.0, 0]

    if "no_kernel" in flags:
        def timed_kernel(*args):
            spent[1] += 1
    else:
        def timed_kernel(*args):
            t0 = time.perf_counter()
            kernel(*args)
            spent[0] += time.perf_counter() - t0
            spent[1] += 1
    veh._kernel = timed_kernel
    n = int(round(duration / scene.simulation.step))
    t0, c0 = time.perf_counter(), time.process_time()
    veh.run(0.0, n)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"wall_per_step_s": wall / n, "cpu_per_step_s": cpu / n, "kernel_per_step_s": spent[0] / n,
            "calls_per_step": spent[1] / n,
            "module": exu.__dict__.get("_compiledModuleName", "")}


def measure(repeat: int = 5, duration: float = 10.0, variants=VARIANTS) -> dict:
    runs: dict = {v: [] for v in variants}
    for _ in range(repeat):
        for v in variants:
            r = subprocess.run([sys.executable, __file__, "--one", v, "--duration", str(duration)], cwd=ROOT,
                               capture_output=True, text=True)
            if r.returncode != 0:
                raise RuntimeError(f"{v}: {r.stderr[-2000:]}")
            runs[v].append(json.loads(r.stdout.strip().splitlines()[-1]))
    out = {}
    for v, rs in runs.items():
        out[v] = {k: statistics.median(r[k] for r in rs) for k in ("wall_per_step_s", "cpu_per_step_s",
                                                                    "kernel_per_step_s", "calls_per_step")}
        out[v]["module"] = rs[0]["module"]
    step = 0.005
    out["summary"] = {
        "rtf_full": step / out["full"]["wall_per_step_s"],
        "kernel_share": out["full"]["kernel_per_step_s"] / out["full"]["wall_per_step_s"],
    }
    if "no_kernel" in out:
        out["summary"]["callback_and_solver_per_step_s"] = out["no_kernel"]["wall_per_step_s"]
    if "no_connectors" in out:
        out["summary"]["connectors_per_step_s"] = (out["full"]["wall_per_step_s"]
                                                   - out["no_connectors"]["wall_per_step_s"])
    return out


def report(p: dict) -> str:
    full = p["full"]["wall_per_step_s"]
    lines = ["Exudyn rigid formulation, ref.yaml at 5 ms "
             "(per RK44 step: 4 stages + the end-of-step accelerations = 5 RHS; medians):"]
    for v in p:
        if v != "summary":
            r = p[v]
            lines.append(f"  {v:<14} {r['wall_per_step_s'] * 1e6:7.1f} us/step  ({0.005 / r['wall_per_step_s']:5.1f}x "
                         f"real time, {r['wall_per_step_s'] / full:4.2f} of full)  kernel {r['kernel_per_step_s'] * 1e6:5.1f}"
                         f" us/step  cpu {r['cpu_per_step_s'] * 1e6:6.1f} us/step"
                         f" ({r['cpu_per_step_s'] / p['full']['cpu_per_step_s']:4.2f})"
                         f"  [{r['module']}]")
    s = p["summary"]
    lines.append(f"  wheel/rail kernel (numba, 5 calls/step): {100 * s['kernel_share']:.0f} % of a step")
    if "connectors_per_step_s" in s:
        lines.append(f"  16 connectors + 2 roll bars: {s['connectors_per_step_s'] * 1e6:.1f} us/step")
    if "callback_and_solver_per_step_s" in s:
        lines.append(f"  Exudyn without the kernel (solver, bodies, connectors, constraints, sensors, callback): "
                     f"{s['callback_and_solver_per_step_s'] * 1e6:.1f} us/step")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated; flags joined by +")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        print(json.dumps(_one(a.one, a.duration)))
        return
    p = measure(a.repeat, a.duration, tuple(a.variants.split(",")))
    print(json.dumps(p, indent=2) if a.json else report(p))


if __name__ == "__main__":
    main()
