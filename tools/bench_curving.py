"""Speed of quasi-static curving next to its goals (issue 19, "Speed"), medians, with the machine
and the date printed (the machine is shared: the load average is printed too).

    python tools/bench_curving.py [--repeat 5]

- one quasi-static case (1200 m, 120 mm, 160 km/h, in flange contact) from centred running, and
  from a neighbouring case's state (as the sweep starts it), goal < 20 ms; its cost counted in
  right-hand-side evaluations, the baseline measured in the same process;
- ``mbsrail curving`` over 20 radii x 10 speeds, in-process after a warm-up (numba compiled),
  with and without the figures, and as a user runs it (a new process: imports and the numba
  cache included), goal < 10 s.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

REF = str(ROOT / "scenes" / "ref.yaml")
RADII = [f"{r:.0f}" for r in np.geomspace(5000, 300, 20)]
SPEEDS = [f"{v:g}" for v in np.linspace(60, 200, 10)]


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def sweep_cases(model) -> list:
    from mbsrail.analyses.curving_cases import sweep

    return list(sweep(model, [float(r) for r in RADII], [0.1], [float(v) for v in SPEEDS]))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

    import mbsrail
    from mbsrail.analyses import curving
    from mbsrail.analyses.curving_cases import solve_case
    from mbsrail.commands import curving as command
    from mbsrail.model import build_model

    print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}, Python {platform.python_version()}")
    scene = mbsrail.load_scene(REF)
    model = build_model(scene, alignment=False)
    solve_case(model, 1200.0, 0.12, 160.0)  # warm-up: numba compiled or read from its cache
    near = solve_case(model, 1400.0, 0.12, 160.0).state
    t_case = median_time(lambda: solve_case(model, 1200.0, 0.12, 160.0), 5 * args.repeat)
    t_near = median_time(lambda: solve_case(model, 1200.0, 0.12, 160.0, start=near), 5 * args.repeat)
    case = solve_case(model, 1200.0, 0.12, 160.0)

    # the baseline, in the same process: the set-up and one residual (max_iter 0), and one Newton
    # iteration more (a central-difference Jacobian, 2 (n + nw) residuals, and one solve)
    lay = model.layout
    m_unknowns = lay.n_dof + lay.n_wheelsets
    t0 = median_time(lambda: curving.steady_state(model, 1200.0, 0.12, 160.0 / 3.6, max_iter=0, transient=False), 5 * args.repeat)
    t1 = median_time(lambda: curving.steady_state(model, 1200.0, 0.12, 160.0 / 3.6, max_iter=1, transient=False), 5 * args.repeat)
    t_res = (t1 - t0) / (2 * m_unknowns + 1)
    iters = case.state.iterations

    def sweep(figures: bool) -> int:
        with tempfile.TemporaryDirectory() as d, contextlib.redirect_stderr(io.StringIO()):  # the failed cases' lines
            argv = [REF, "--radius", *RADII, "--speed", *SPEEDS, "--cant", "100", "--out", f"{d}/o", "--quiet"]
            return command.main(argv + ([] if figures else ["--no-figures"]))

    code = sweep(True)  # warm-up (matplotlib imported)
    failed = sum(not c.ok for c in sweep_cases(model))
    t_sweep = median_time(lambda: sweep(True), args.repeat)
    t_nofig = median_time(lambda: sweep(False), args.repeat)

    def cold() -> None:
        with tempfile.TemporaryDirectory() as d:
            subprocess.run([sys.executable, "-m", "mbsrail.commands.cli", "curving", REF, "--radius", *RADII, "--speed", *SPEEDS,
                            "--cant", "100", "--out", f"{d}/o", "--quiet"], cwd=ROOT, check=False,
                           env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True)

    t_cold = median_time(cold, max(1, args.repeat // 2))

    print(f"{'measure (median)':<86} {'time':>10} {'goal':>8}")
    rows = [
        (f"one case 1200 m / 120 mm / 160 km/h from centred running ({case.state.iterations} Newton iterations)",
         t_case, 0.020),
        ("the same case from the 1400 m case's state (as the sweep starts it)", t_near, 0.020),
        (f"{len(RADII)} radii x {len(SPEEDS)} speeds, in-process, figures included (exit {code}: {failed} cases fail)",
         t_sweep, 10.0),
        (f"{len(RADII)} radii x {len(SPEEDS)} speeds, in-process, --no-figures", t_nofig, 10.0),
        (f"{len(RADII)} radii x {len(SPEEDS)} speeds, a new process (imports, numba cache)", t_cold, 10.0),
    ]
    for name, t, goal in rows:
        print(f"{name:<86} {t * 1e3 if goal < 1 else t:9.3f}{' ms' if goal < 1 else ' s '} "
              f"{goal * 1e3 if goal < 1 else goal:6.0f}{' ms' if goal < 1 else ' s '} {'ok' if t < goal else 'SLOW'}")
    print(f"baseline (same process): set-up and one residual {t0 * 1e3:.2f} ms; one residual (one right-hand side) "
          f"{t_res * 1e6:.0f} us; one Newton iteration {(t1 - t0) * 1e3:.2f} ms; so {iters} iterations predict "
          f"{(t0 + iters * (t1 - t0)) * 1e3:.1f} ms against the {t_case * 1e3:.1f} ms measured (the rest: the verdict, "
          f"the per-wheelset quantities, and the shared machine's load)")


if __name__ == "__main__":
    main()
