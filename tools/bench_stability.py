"""Timings of the stability analyses next to their goals (issue 10).

    python tools/bench_stability.py [--engine reference|exudyn] [--linear-only] [--workers 2]

Each timing is measured after a warm-up call (numba compilation and imports excluded).
"""
from __future__ import annotations

import argparse
import time


def timed(fn, repeat: int = 3):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="scenes/ref.yaml")
    ap.add_argument("--engine", default="reference")
    ap.add_argument("--linear-only", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()

    import mbsrail
    from mbsrail.analyses.modes import mode_table
    from mbsrail.stability.locus import SpeedFamily, critical_speed, root_locus, speed_grid

    scene = mbsrail.load_scene(args.scene, overrides={"simulation.engine": args.engine})
    mode_table(mbsrail.linearize(scene))  # warm-up
    rows = []

    t, _ = timed(lambda: mode_table(mbsrail.linearize(scene)))
    rows.append(("modes at one speed", t, 0.2))
    t, crit = timed(lambda: critical_speed(SpeedFamily(scene)), 1 if args.engine == "exudyn" else 3)
    rows.append((f"linear critical speed ({crit['critical_speed_kmh']} km/h)", t, 1.0))
    fam = SpeedFamily(scene)
    grid = speed_grid(20, 400, 1)
    t, _ = timed(lambda: (SpeedFamily(scene), root_locus(fam, grid)), 1)
    rows.append(("root locus 20-400 km/h at 1 km/h", t, 5.0))
    if not args.linear_only:
        from mbsrail.stability.nonlinear import bifurcation, ramp_down

        ref = mbsrail.load_scene(scene, {"simulation.engine": "reference"})
        ramp_down(ref, 300, 290, 10.0)  # warm-up (compiles the profile kernel)
        t, r = timed(lambda: ramp_down(ref, 350, 150, 0.5), 1)
        rows.append((f"ramp-down 350->150 km/h at 0.5 km/h/s ({r['critical_speed_kmh']:.1f} km/h)", t, 30.0))
        t, b = timed(lambda: bifurcation(ref, crit["critical_speed_kmh"], 30, workers=args.workers), 1)
        res = b["result"]
        rows.append((f"bifurcation 2 x 30 speeds, {args.workers} workers (fold {res['fold_speed_kmh']}, "
                     f"Hopf {res['hopf_speed_kmh']} km/h)", t, 60.0))
    print(f"{'analysis':<78} {'time [s]':>9} {'goal [s]':>9}")
    for name, t, goal in rows:
        print(f"{name:<78} {t:9.3f} {goal:9.1f}  {'ok' if t < goal else 'SLOW'}")


if __name__ == "__main__":
    main()
