#!/usr/bin/env python3
"""Wall times of the user's commands, as a user sees them (a fresh interpreter each time).

- ``help``: ``mbsrail --help``;
- ``reference``: ``python -m mbsrail.run scenes/ref.yaml --set simulation.engine=reference``;
- ``exudyn``: ``python -m mbsrail.run scenes/ref.yaml`` (the default engine);
- ``frequency``: the same on the frequency engine (issue 18: no longer than ``reference``);
- ``studies``: the five seed studies on the frequency engine in one command (issue 11),
  ``python -m mbsrail.commands.study scenes/studies/{speed,k_yc,c_yc,k_yb,c_yb}.yaml --set engine=frequency
  --no-figures`` (tables and summaries; ``studies_figures`` with the five PNG figures too).
Every output of the run is on (table, summary.json, parquet, MCAP log, figure). Warm: the numba
cache exists (median of ``repeat`` runs); cold: mbsrail's numba cache and bytecode removed first
(the first run after an install; one run, it compiles). The warm runs take the commands in turn,
round by round, so that a shared machine's load hits each alike.

    python tools/bench_commands.py [--root DIR] [--repeat 5] [--cold] [--against DIR] [--floor] [NAMES]
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SEED_STUDIES = [f"scenes/studies/{name}.yaml" for name in ("speed", "k_yc", "c_yc", "k_yb", "c_yb")]
COMMANDS = {
    "help": ["-c", "import sys; from mbsrail.commands.cli import main; sys.exit(main(['--help']))"],
    "reference": ["-m", "mbsrail.run", "scenes/ref.yaml", "--set", "simulation.engine=reference"],
    "exudyn": ["-m", "mbsrail.run", "scenes/ref.yaml"],
    "frequency": ["-m", "mbsrail.run", "scenes/ref.yaml", "--set", "simulation.engine=frequency"],
    "studies": ["-m", "mbsrail.commands.study", *SEED_STUDIES, "--set", "engine=frequency", "--no-figures"],
    "studies_figures": ["-m", "mbsrail.commands.study", *SEED_STUDIES, "--set", "engine=frequency"],
}
# frequency: issue 18, no longer than the reference run (whose goal it shares)
GOALS_S = {"help": 0.3, "reference": 1.0, "exudyn": 1.5, "frequency": 1.0, "studies": 2.0, "studies_figures": 2.0}


def clear_caches(root: Path) -> Path:
    """Remove the bytecode of the mbsrail package under ``root``; a fresh, empty numba cache
    folder (mbsrail keys its numba cache under $XDG_CACHE_HOME) for the cold run, returned."""
    for d in (root / "mbsrail").rglob("__pycache__"):
        shutil.rmtree(d, ignore_errors=True)
    return Path(tempfile.mkdtemp(prefix="mbsrail-cold-cache-"))


def time_command(root: Path, name: str, out: Path, cache_home: Path | None = None) -> float:
    args = list(COMMANDS[name])
    if name != "help":
        args += ["--out", str(Path(tempfile.mkdtemp(prefix=f"{name}-", dir=out))), "--quiet"]  # a fresh folder
    env = dict(os.environ, PYTHONPATH=str(root))
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("MBSRAIL_NUMBA_CACHE_KEYED", None)
    if cache_home is not None:
        env["XDG_CACHE_HOME"] = str(cache_home)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, *args], cwd=root, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"{name} failed ({r.returncode}): {r.stderr[-1500:]}")
    return wall


def bench(root: Path = ROOT, repeat: int = 5, cold: bool = True, names=tuple(COMMANDS)) -> dict:
    """{name: {"warm_s": median, "warm_all_s": [...], "cold_s": one run}}."""
    out_root = Path(tempfile.mkdtemp(prefix="mbsrail-bench-"))
    res: dict = {name: {"warm_all_s": []} for name in names}
    try:
        for name in names:
            if cold and name != "help":
                fresh = clear_caches(root)
                res[name]["cold_s"] = time_command(root, name, out_root, fresh)
                shutil.rmtree(fresh, ignore_errors=True)
            time_command(root, name, out_root)  # warm the cache (and the OS page cache)
        for _ in range(repeat):  # the commands in turn: a shared machine's load hits each alike
            for name in names:
                res[name]["warm_all_s"].append(time_command(root, name, out_root))
        for r in res.values():
            r["warm_s"] = statistics.median(r["warm_all_s"])
    finally:
        shutil.rmtree(out_root, ignore_errors=True)
    return res


def compare(root: Path, base: Path, repeat: int = 5, names=("reference", "exudyn")) -> dict:
    """Warm wall times of ``root`` and of a baseline checkout ``base``, runs interleaved (the load
    of a shared machine hits both alike): {name: (median root, median base)}."""
    out_root = Path(tempfile.mkdtemp(prefix="mbsrail-bench-"))
    res = {}
    try:
        for name in names:
            time_command(root, name, out_root)
            time_command(base, name, out_root)
            a, b = [], []
            for _ in range(repeat):
                a.append(time_command(root, name, out_root))
                b.append(time_command(base, name, out_root))
            res[name] = (statistics.median(a), statistics.median(b))
    finally:
        shutil.rmtree(out_root, ignore_errors=True)
    return res


# what a warm reference-engine run cannot do without, each in a fresh interpreter (the run
# command's critical path is: these imports, the simulation, then the figure's render, which can
# only start when the results exist; the figure's process imports matplotlib meanwhile)
FLOOR = {
    "interpreter": "pass",
    "numpy": "import numpy",
    "numba import + CPU target": "import mbsrail.core.jit",
    "+ the cached reference kernels": (
        "import mbsrail; from mbsrail.api import load_scene; from mbsrail.runs.driver import prepare; "
        "import mbsrail.engines.reference as R; m, _ = prepare(load_scene('scenes/ref.yaml', "
        "{'simulation.engine': 'reference'})); R.evaluate(m, 0.0, m.x0)"),
    "pandas": "import pandas",
    "pyarrow.parquet": "import pyarrow.parquet",
    "pydantic + the scene schema": "import mbsrail.scene.schema",
    "matplotlib.pyplot": "import matplotlib; matplotlib.use('Agg'); import matplotlib.pyplot",
    "exudyn": "import exudyn",
}


def _fresh(code: str, root: Path, repeat: int = 3) -> float:
    env = dict(os.environ, PYTHONPATH=str(root))
    walls = []
    for _ in range(repeat + 1):
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True, text=True)
        walls.append(time.perf_counter() - t0)
        if r.returncode != 0:
            raise RuntimeError(f"{code}: {r.stderr[-800:]}")
    return statistics.median(walls[1:])


def floor(root: Path = ROOT, repeat: int = 3) -> dict:
    """Wall times [s] of the unavoidable parts of a warm reference run (medians), the run itself
    and the figure's first render in a fresh process, and the critical path they add up to."""
    res = {name: _fresh(code, root, repeat) for name, code in FLOOR.items()}
    code = ("import time, pickle, sys; sys.path.insert(0, '.'); import mbsrail\n"
            "from mbsrail.api import load_scene, simulate\n"
            "sc = load_scene('scenes/ref.yaml', {'simulation.engine': 'reference', 'output.mcap': False})\n"
            "simulate(sc); t = time.perf_counter(); run = simulate(sc); sim = time.perf_counter() - t\n"
            "ex = load_scene(sc, {'simulation.engine': 'exudyn'}); simulate(ex)\n"
            "t = time.perf_counter(); simulate(ex); sim_ex = time.perf_counter() - t\n"
            "from mbsrail import plots\n"
            "data = plots.figure_data(sc, run.result, run.summary.to_dict())\n"
            "plots._warm_up(); t = time.perf_counter(); plots.render_floor_figure(__import__('pathlib').Path("
            "__import__('tempfile').mkdtemp()) / 'f.png', data); print(sim, time.perf_counter() - t, sim_ex)")
    env = dict(os.environ, PYTHONPATH=str(root))
    outs = []
    for _ in range(repeat):
        r = subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(r.stderr[-800:])
        outs.append([float(v) for v in r.stdout.split()])
    res["simulation (25 s simulated, in process)"] = statistics.median(o[0] for o in outs)
    res["figure render (first after warm-up)"] = statistics.median(o[1] for o in outs)
    res["exudyn simulation (25 s simulated, in process)"] = statistics.median(o[2] for o in outs)
    # each import above includes the interpreter and numpy: only the kernels' line counts them
    res["critical path"] = (res["+ the cached reference kernels"] + max(res["pyarrow.parquet"] - res["numpy"], 0.0)
                            + res["simulation (25 s simulated, in process)"] + res["figure render (first after warm-up)"])
    res["critical path, exudyn"] = (res["critical path"] - res["simulation (25 s simulated, in process)"]
                                    + max(res["exudyn"] - res["interpreter"], 0.0)
                                    + res["exudyn simulation (25 s simulated, in process)"])
    return res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--root", type=Path, default=ROOT)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cold", action="store_true", help="also a cold-cache run (compiles: 30-90 s)")
    ap.add_argument("--against", type=Path, default=None, help="a baseline checkout, timed interleaved")
    ap.add_argument("--floor", action="store_true",
                    help="the unavoidable parts of a warm reference run, each timed in a fresh interpreter")
    ap.add_argument("names", nargs="*", default=list(COMMANDS))
    a = ap.parse_args()
    if a.floor:
        for name, v in floor(a.root, a.repeat).items():
            print(f"{name:<48} {v:6.3f} s")
        print("each line is a fresh interpreter (interpreter and numpy included); critical path = the kernels' "
              "imports and load + pyarrow beyond numpy + the simulation + the figure's render (the figure's process "
              "imports matplotlib in parallel); goal < 1.0 s (reference), < 1.5 s (exudyn: its import and its run instead "
              "of the reference run)")
        return
    if a.against is not None:
        for name, (new, old) in compare(a.root, a.against, a.repeat, a.names).items():
            print(f"{name:<10} warm {new:6.3f} s, baseline {old:6.3f} s (medians of {a.repeat}, interleaved; "
                  f"ratio {new / old:.2f}; goal < {GOALS_S[name]} s)")
        return
    res = bench(a.root, a.repeat, a.cold, a.names)
    for name, r in res.items():
        cold = f"cold {r['cold_s']:6.2f} s  " if "cold_s" in r else ""
        print(f"{name:<10} {cold}warm {r['warm_s']:6.3f} s (median of {len(r['warm_all_s'])}, goal < "
              f"{GOALS_S[name]} s)  runs: {' '.join(f'{w:.2f}' for w in r['warm_all_s'])}")


if __name__ == "__main__":
    main()
