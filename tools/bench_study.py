#!/usr/bin/env python3
"""Benchmark of the Dask studies (issue 5): ``bench_study()`` returns the measured numbers.

1. ``five_studies_wall_s``: the five seed studies (one realisation, 25 s runs = 5 s transient +
   20 s statistics) in one ``python -m mbsrail.commands.study`` process on the default LocalCluster,
   wall time of the whole command (interpreter start, cluster start, warm-up, runs, tables,
   figures). The numba cache is warmed first (untimed) so a compile after a code edit is not
   counted; the target is < 20 s on the 2-core machine.
2. ``throughput``: the same runs (the k_yc study, ``seeds`` realisations) on 1 and 2 local
   workers, runs per second of the execution phase (cluster start and warm-up excluded), and
   the speed-up.
3. ``overhead``: Dask's own cost per task (round trip of no-op tasks, per task), the in-task
   cost outside the engine (model build, checks, statistics: task_time - run_time), and the
   parallel efficiency of the studies (sum of task times / (workers x execution wall)).

``python tools/bench_study.py [--seeds N] [--json]``
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
STUDIES = ["speed", "k_yc", "c_yc", "k_yb", "c_yb"]


def _noop(i):
    return i


def _warm_cache() -> None:
    subprocess.run([sys.executable, "-c", "from mbsrail.studies.worker import warmup; warmup()"], cwd=ROOT,
                   check=True, capture_output=True)


def five_studies(out: Path) -> dict:
    files = [str(ROOT / "scenes" / "studies" / f"{s}.yaml") for s in STUDIES]
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "mbsrail.commands.study", *files, "--out", str(out), "--quiet"], cwd=ROOT,
                       capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"study command failed ({r.returncode}): {r.stderr[-2000:]}")
    import pandas as pd

    rows = pd.concat([pd.read_parquet(out / s / "results.parquet") for s in STUDIES])
    n_workers = rows["worker"].nunique()
    minima = {}
    for s in STUDIES:
        summ = json.loads((out / s / "summary.json").read_text())
        minima[s] = [{k: m.get(k) for k in ("point", "value", "ci_low", "ci_high", "at_boundary", "rms_min")}
                     for m in summ.get("minima", [])]
    return {
        "five_studies_wall_s": wall,
        "runs": int(len(rows)),
        "runs_ok": int((rows["status"] == "ok").sum()),
        "sum_run_time_s": float(rows["run_time_s"].sum()),
        "sum_task_time_s": float(rows["task_time_s"].sum()),
        "in_task_overhead_ms_per_run": float((rows["task_time_s"] - rows["run_time_s"]).mean() * 1e3),
        "mean_run_time_s": float(rows["run_time_s"].mean()),
        "workers_seen": int(n_workers),
        "minima": minima,
    }


def throughput(seeds: int, workers: tuple[int, ...] = (1, 2), repeats: int = 2) -> dict:
    """Best of ``repeats`` (the machine is shared: the best run is the least disturbed one)."""
    best: dict = {}
    for _ in range(repeats):
        for n, r in _throughput_once(seeds, workers).items():
            if n not in best or r["runs_per_s"] > best[n]["runs_per_s"]:
                best[n] = r
    out = {f"{n}_workers": best[n] for n in workers}
    if len(workers) == 2:
        a, b = (best[n]["runs_per_s"] for n in workers)
        out["speedup"] = b / a
    out["repeats"] = repeats
    return out


def _throughput_once(seeds: int, workers: tuple[int, ...]) -> dict:
    from mbsrail.studies import execute as X
    from mbsrail.studies.schema import load_study

    out: dict = {}
    for n in workers:
        loaded = load_study(ROOT / "scenes" / "studies" / "k_yc.yaml", seeds=seeds)
        with tempfile.TemporaryDirectory() as d:
            run = X.prepare(loaded, Path(d) / "k_yc", resume=False)
            client, cluster = X.start_client(None, n)
            try:
                t = time.perf_counter()
                fs = client.map(_noop, range(300), pure=False)
                client.gather(fs)
                noop_ms = (time.perf_counter() - t) / 300 * 1e3
                ex = X.execute_runs([run], client, progress=False)
            finally:
                X.stop_client(client, cluster)
            X.finalise(run, "complete", figures=False)
            rows = run.outputs["rows"]
        exec_s = ex.wall_s - ex.start_s
        out[n] = {
            "runs": int(len(rows)), "tasks": ex.n_tasks, "batch_sizes": ex.batch_sizes,
            "execution_s": exec_s, "runs_per_s": len(rows) / exec_s,
            "parallel_efficiency": float(rows["task_time_s"].sum() / (n * exec_s)),
            "mean_task_time_s": float(rows["task_time_s"].mean()),
            "dask_noop_ms_per_task": noop_ms,
        }
    return out


def bench_study(seeds: int = 2) -> dict:
    _warm_cache()
    res: dict = {"cpus": len(os.sched_getaffinity(0)), "load_average_before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as d:
        res.update(five_studies(Path(d) / "five"))
    res[f"throughput_k_yc_x{seeds:d}_seeds"] = throughput(seeds)
    res["load_average_after"] = os.getloadavg()
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2, help="realisations for the 1-vs-2-worker throughput run")
    args = ap.parse_args()
    print(json.dumps(bench_study(args.seeds), indent=2, default=float))
