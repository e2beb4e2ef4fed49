#!/usr/bin/env python3
"""An engine on scenes/ref.yaml against a baseline checkout, alternating processes.

    python tools/dev.py exec python tools/bench_engine_against.py --against DIR [--engine exudyn|frequency]
        [--rounds 6] [--repeat 15]

Each round runs one fresh interpreter per checkout (this one and DIR, in turn, the order reversed
every other round), so that a shared machine's load hits both alike. Each interpreter builds the
model, runs it once (compile or cache load), then ``repeat`` times, and reports the least wall
time of the engine's ``simulate`` (its real-time factor is 25 s over it; for the frequency engine
``mbsrail.simulate``, scene to summary), its least CPU time (the
process's: steadier than wall time where other tenants take the cores) and, for the reference
engine, the least time spent in ``rk4_chunk`` (the compiled kernel; the rest is the Python around
it: chunking, failure checks, channels).
The least of many is the figure least disturbed by other tenants; ratios are the reliable ones.
The baseline may be any older checkout: its scene loader is found under either module path.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# run in a fresh interpreter with the checkout's own mbsrail first on the path
CHILD = r"""
import sys, time
try:
    from mbsrail.scene.schema import load_scene
except ImportError:  # checkouts before the layout of issue 18
    from mbsrail.scene import load_scene
from mbsrail.engines import exudyn_engine, reference
from mbsrail.model import build_model

import mbsrail

engine = sys.argv[2]
scene = load_scene("scenes/ref.yaml", [f"simulation.engine={engine}"])
model = None if engine == "frequency" else build_model(scene)
kernel = reference.rk4_chunk
spent = [0.0]

def timed(*args):
    t = time.perf_counter()
    out = kernel(*args)
    spent[0] += time.perf_counter() - t
    return out

reference.rk4_chunk = timed
if engine == "frequency":  # the whole call, scene to summary, as the issue's goal counts it
    def simulate(_):
        return mbsrail.simulate(scene)
else:
    simulate = reference.simulate if engine == "reference" else exudyn_engine.simulate
simulate(model)
walls, kernels, cpus = [], [], []
for _ in range(int(sys.argv[1])):
    spent[0] = 0.0
    t, c = time.perf_counter(), time.process_time()
    run = simulate(model)
    walls.append(time.perf_counter() - t)
    cpus.append(time.process_time() - c)
    kernels.append(spent[0])
    assert run.ok, run.message
print(min(walls), min(kernels), float(scene.simulation.duration), min(cpus))
"""


def measure(root: Path, repeat: int, engine: str) -> tuple[float, float, float, float]:
    env = dict(os.environ, PYTHONPATH=str(root))
    r = subprocess.run([sys.executable, "-c", CHILD, str(repeat), engine], cwd=root, env=env, capture_output=True,
                       text=True)
    if r.returncode != 0:
        raise SystemExit(f"{root}: the measurement failed ({r.returncode}): {r.stderr[-1500:]}")
    wall, kern, sim, cpu = (float(v) for v in r.stdout.split()[-4:])
    return wall, kern, sim, cpu


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", type=Path, required=True, help="the baseline checkout")
    ap.add_argument("--engine", choices=("reference", "exudyn", "frequency"), default="reference",
                    help="frequency: one mbsrail.simulate of the scene (issue 18's goal <= 3.7 ms)")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--repeat", type=int, default=15)
    a = ap.parse_args()
    if not (a.against / "mbsrail").is_dir():
        raise SystemExit(f"--against {a.against}: no mbsrail package there (give a checkout of this repository)")
    print(f"{platform.node()}, {os.cpu_count()} cores, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
          f"load {os.getloadavg()[0]:.2f}; the {a.engine} engine")
    rows: dict[str, list[tuple[float, float, float]]] = {"this": [], "baseline": []}
    for k in range(a.rounds):
        pair = [("this", ROOT), ("baseline", a.against)]
        for name, root in pair if k % 2 == 0 else pair[::-1]:  # the order alternates: a first place's cost cancels
            wall, kern, sim, cpu = measure(root, a.repeat, a.engine)
            rows[name].append((wall, kern, cpu))
            split = f"  kernel {kern * 1e3:6.1f} ms  rest {(wall - kern) * 1e3:5.1f} ms" if kern else ""
            print(f"round {k + 1} {name:<8} run {wall * 1e3:6.1f} ms ({sim / wall:4.0f}x real time, CPU "
                  f"{cpu * 1e3:6.1f} ms){split}")
    med = {n: tuple(statistics.median(v[i] for v in r) for i in range(3)) for n, r in rows.items()}
    (w1, k1, c1), (w0, k0, c0) = med["this"], med["baseline"]
    split = (f", kernel {k1 * 1e3:.1f} ms against {k0 * 1e3:.1f} ms (ratio {k1 / k0:.3f}), the rest "
             f"{(w1 - k1) * 1e3:.1f} ms against {(w0 - k0) * 1e3:.1f} ms") if k0 else ""
    print(f"medians of the rounds' least times: run {w1 * 1e3:.1f} ms against {w0 * 1e3:.1f} ms "
          f"(ratio {w1 / w0:.3f}; CPU time {c1 * 1e3:.1f} against {c0 * 1e3:.1f} ms, ratio {c1 / c0:.3f}){split}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
