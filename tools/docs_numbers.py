"""The numbers the documentation quotes that a cheap script can re-measure (issue 20 item 7).

    python tools/docs_numbers.py [--repeat 2]

Prints the machine, the date and each number, to be quoted with them in the docs:

- wall time of ``python -m mbsrail.run scenes/ref.yaml`` from the command line (process start to
  exit: imports, numba cache load, figure, files) on the Exudyn and on the reference engine, the
  best of ``--repeat`` runs each, and the ratio; and each run's own ``wall_time_s`` (the
  simulation alone, from its summary.json);
- the evaluations of ``scenes/designs/sensitivity.yaml``: the Sobol' and Morris sample sizes of its
  plan and how many distinct designs each holds (a repeated design is served from the journal's
  cache, not evaluated again). No design is evaluated.

It does not run the 1201-evaluation design, the Pareto run or a bifurcation: those numbers are
quoted in the docs from the measurement that states its date.
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"{cpu}, {os.cpu_count()} cores, load {load:.1f}, Python {platform.python_version()}, {platform.system()}"


def cli_wall_time(engine: str, repeat: int) -> tuple[float, float]:
    """Best wall time of the command, and the run's own wall_time_s of that best run."""
    best, inner = float("inf"), float("nan")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "run"
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "mbsrail.run", "scenes/ref.yaml", "--quiet", "--out", str(out),
                            "--set", f"simulation.engine={engine}"], cwd=ROOT, env=env, check=True)
            wall = time.perf_counter() - t0
            if wall < best:
                best, inner = wall, json.loads((out / "summary.json").read_text())["wall_time_s"]
    return best, inner


def sensitivity_plan() -> dict[str, tuple[int, int]]:
    """(points, distinct points) of each sampling plan of scenes/designs/sensitivity.yaml, drawn
    as mbsrail.design.execute.run_sensitivity draws them."""
    from SALib.sample import morris, sobol

    from mbsrail.design.schema import load_design

    loaded = load_design(ROOT / "scenes" / "designs" / "sensitivity.yaml")
    s, keys = loaded.design.sensitivity, loaded.keys
    problem = {"num_vars": len(keys), "names": keys, "bounds": [[0.0, 1.0]] * len(keys)}
    plans = {"sobol": sobol.sample(problem, s.n, calc_second_order=False, scramble=True, seed=s.seed),
             "morris": morris.sample(problem, s.trajectories, num_levels=s.levels, seed=s.seed)}
    return {k: (len(X), len(np.unique(X, axis=0))) for k, X in plans.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    print(f"date: {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC")
    for name, (n, distinct) in sensitivity_plan().items():
        print(f"sensitivity.yaml {name}: {n} points, {distinct} distinct designs evaluated")
    times = {e: cli_wall_time(e, args.repeat) for e in ("exudyn", "reference")}
    for e, (wall, inner) in times.items():
        print(f"python -m mbsrail.run scenes/ref.yaml, engine {e}: {wall:.2f} s wall (simulation {inner:.2f} s)")
    (we, ie), (wr, ir) = times["exudyn"], times["reference"]
    print(f"reference vs exudyn: {we / wr:.1f}x wall time of the command, {ie / ir:.1f}x simulation time")


if __name__ == "__main__":
    main()
