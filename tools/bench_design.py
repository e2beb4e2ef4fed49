#!/usr/bin/env python3
"""Benchmark of the design machinery (issue 12): evaluations per second on 1 and 2 workers.

1. ``synthetic``: a cheap analytic evaluator (``synthetic.quadratic``, microseconds) through the
   whole machinery - pymoo DE ask/tell, journal (fsynced), cache, Dask - so the rate is the
   machinery's own overhead: in-process (no Dask), and on a LocalCluster of 1 and 2 workers.
2. ``real``: the vehicle evaluator (``scenes/designs/lateral.yaml``) on the engine available
   (the frequency engine once installed, else the reference engine: one 25 s time-domain run,
   the critical-speed search and the damping at the service speed per design), on 1 and 2 workers.

Cluster start and the numba warm-up are excluded (timed from the first generation).

``python tools/bench_design.py [--real-evals N] [--json]``
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

QUAD = """name: bench
mode: optimise
evaluator: synthetic.quadratic
variables:
  x: {low: 0, high: 5}
  y: {low: 0.1, high: 5, scale: log}
objectives: [{quantity: f}]
constraints: [{quantity: g, max: 4}]
optimiser: {population: 50, generations: %d, seed: 1}
"""


def _rate(path: Path, overrides: list[str], executor) -> dict:
    from mbsrail.commands.design import run_design
    from mbsrail.design.schema import load_design

    loaded = load_design(path, overrides)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        code, s = run_design(loaded, Path(d), executor, progress=False, verify=False, figures=False)
        wall = time.perf_counter() - t0
    n = s["evaluations"]["new"]
    return {"evaluations": n, "wall_s": round(wall, 3), "evals_per_s": round(n / wall, 1), "exit": code}


def bench(real_evals: int = 60) -> dict:
    from mbsrail.design.execute import DaskExecutor, SerialExecutor
    from mbsrail.studies import worker as W
    from mbsrail.studies.execute import start_client, stop_client

    out: dict = {"synthetic": {}, "real": {}}
    with tempfile.TemporaryDirectory() as d:
        quad = Path(d) / "quad.yaml"
        quad.write_text(QUAD % 40)
        out["synthetic"]["in_process"] = _rate(quad, [], SerialExecutor())
        lateral = ROOT / "scenes" / "designs" / "lateral.yaml"
        gens = max(1, real_evals // 10)
        real_over = ["optimiser.population=10", f"optimiser.generations={gens}"]
        for n in (1, 2):
            client, cluster = start_client(None, n)
            try:
                out["synthetic"][f"dask_{n}"] = _rate(quad, [], DaskExecutor(client))
                client.run(W.warmup)
                out["real"][f"dask_{n}"] = _rate(lateral, real_over, DaskExecutor(client))
            finally:
                stop_client(client, cluster)
        from mbsrail.design.schema import load_design

        out["real"]["engine"] = load_design(lateral).engine
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--real-evals", type=int, default=60)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    res = bench(a.real_evals)
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        for kind, rows in res.items():
            for k, v in rows.items():
                print(f"{kind:10s} {k:12s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
