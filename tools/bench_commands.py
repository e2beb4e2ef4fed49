#!/usr/bin/env python3
"""Wall times of the user's commands, as a user sees them (a fresh interpreter each time).

- ``help``: ``mbsrail --help``;
- ``reference``: ``python -m mbsrail.run scenes/ref.yaml --set simulation.engine=reference``;
- ``exudyn``: ``python -m mbsrail.run scenes/ref.yaml`` (the default engine);
- ``studies``: the five seed studies on the frequency engine in one command (issue 11),
  ``python -m mbsrail.study scenes/studies/{speed,k_yc,c_yc,k_yb,c_yb}.yaml --set engine=frequency
  --no-figures`` (tables and summaries; ``studies_figures`` with the five PNG figures too).
Every output of the run is on (table, summary.json, parquet, MCAP log, figure). Warm: the numba
cache exists (median of ``repeat`` runs); cold: mbsrail's numba cache and bytecode removed first
(the first run after an install; one run, it compiles).

    python tools/bench_commands.py [--root DIR] [--repeat 5] [--cold]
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
    "help": ["-c", "import sys; from mbsrail.cli import main; sys.exit(main(['--help']))"],
    "reference": ["-m", "mbsrail.run", "scenes/ref.yaml", "--set", "simulation.engine=reference"],
    "exudyn": ["-m", "mbsrail.run", "scenes/ref.yaml"],
    "studies": ["-m", "mbsrail.study", *SEED_STUDIES, "--set", "engine=frequency", "--no-figures"],
    "studies_figures": ["-m", "mbsrail.study", *SEED_STUDIES, "--set", "engine=frequency"],
}
GOALS_S = {"help": 0.3, "reference": 1.0, "exudyn": 1.5, "studies": 2.0, "studies_figures": 2.0}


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
    res: dict = {}
    try:
        for name in names:
            r: dict = {}
            if cold and name != "help":
                fresh = clear_caches(root)
                r["cold_s"] = time_command(root, name, out_root, fresh)
                shutil.rmtree(fresh, ignore_errors=True)
            time_command(root, name, out_root)  # warm the cache (and the OS page cache)
            walls = [time_command(root, name, out_root) for _ in range(repeat)]
            r["warm_s"] = statistics.median(walls)
            r["warm_all_s"] = walls
            res[name] = r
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--root", type=Path, default=ROOT)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cold", action="store_true", help="also a cold-cache run (compiles: 30-90 s)")
    ap.add_argument("--against", type=Path, default=None, help="a baseline checkout, timed interleaved")
    ap.add_argument("names", nargs="*", default=list(COMMANDS))
    a = ap.parse_args()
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
