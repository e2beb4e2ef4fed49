"""``mbsrail stability SCENE [--modes] [--speed V] [--locus --from 20 --to 400 --step 1]
[--ramp] [--bifurcation] [--set KEY=VALUE] [--out DIR]``

Linear stability of a scene's vehicle through :func:`mbsrail.linearize` on the scene's engine
(``--set simulation.engine=exudyn`` works too): the modes at a speed (table, ``modes.rrd``), the
root locus with modes tracked by eigenvector continuity, the linear critical speed; and, on
request, the non-linear critical speed by a speed ramp-down and the bifurcation diagram.
Writes ``summary.json`` and the figures to ``logs/<scene>-stability-<UTC time>/`` (or ``--out``).
With neither ``--modes`` nor ``--locus`` nor a non-linear analysis, both linear analyses run.
Exit codes: 0 done (also for a vehicle stable or unstable over the whole range), 2 invalid input.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

EXIT_OK, EXIT_INPUT = 0, 2


def build_parser(prog: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description="Linear and non-linear stability of a scene's vehicle.")
    p.add_argument("scene", help="scene file (YAML), e.g. scenes/ref.yaml")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key (repeatable), e.g. --set simulation.engine=reference")
    p.add_argument("--modes", action="store_true", help="the modes at --speed (table and modes.rrd)")
    p.add_argument("--speed", type=float, default=None, help="speed of --modes [km/h] (default: the scene's)")
    p.add_argument("--locus", action="store_true", help="root locus and the linear critical speed")
    p.add_argument("--from", dest="v_from", type=float, default=20.0, help="lowest speed of the locus [km/h]")
    p.add_argument("--to", dest="v_to", type=float, default=400.0, help="highest speed of the locus [km/h]")
    p.add_argument("--step", type=float, default=1.0, help="speed step of the locus [km/h]")
    p.add_argument("--ramp", action="store_true", help="non-linear critical speed by a speed ramp-down")
    p.add_argument("--ramp-from", type=float, default=350.0, help="ramp start speed [km/h]")
    p.add_argument("--ramp-to", type=float, default=150.0, help="ramp end speed [km/h]")
    p.add_argument("--ramp-rate", type=float, default=0.5, help="deceleration [km/h per s]")
    p.add_argument("--bifurcation", action="store_true", help="bifurcation diagram (two sweeps on Dask)")
    p.add_argument("--speeds", type=int, default=30, help="speeds per branch of the bifurcation diagram")
    p.add_argument("--bif-from", type=float, default=200.0, help="lowest speed of the bifurcation diagram [km/h]")
    p.add_argument("--bif-to", type=float, default=320.0, help="highest speed of the bifurcation diagram [km/h]")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address (default: a local cluster)")
    p.add_argument("--workers", type=int, default=None, help="local Dask workers (default: the CPU count)")
    p.add_argument("--no-rrd", action="store_true", help="do not write modes.rrd")
    p.add_argument("--out", type=Path, default=None, help="output folder (default logs/<name>-stability-<time>)")
    p.add_argument("--quiet", action="store_true", help="no tables")
    return p


def _print_modes(con, table, speed, engine) -> None:
    from rich.console import JustifyMethod
    from rich.table import Table

    tab = Table(title=f"modes at {speed:g} km/h ({engine} engine): kinetic-energy shares")
    cols: tuple[tuple[str, JustifyMethod], ...] = (("#", "right"), ("mode", "left"), ("f \\[Hz]", "right"), ("ζ", "right"),
                                                   ("dominant bodies", "left"), ("dominant DOFs", "left"))
    for col, just in cols:
        tab.add_column(col, justify=just)
    for m in table:
        bodies = ", ".join(f"{b} {m.body_share[b] * 100:.0f}%" for b in m.dominant_bodies()[:3])
        dofs = ", ".join(f"{d} {m.dof_share[d] * 100:.0f}%" for d in m.dominant_dofs(n=2))
        z = f"{m.damping_ratio:.3f}"
        if m.damping_ratio < 0:
            z = f"[red]{z}[/red]"
        freq = "real" if "(real)" in m.name or m.frequency_hz == 0 else f"{m.frequency_hz:.3f}"
        tab.add_row(str(m.index), m.name, freq, z, bodies, dofs)
    con.print(tab)


def _print_critical(con, crit: dict) -> None:
    from rich.table import Table

    tab = Table(title=f"linear stability {crit['range_kmh'][0]:g}-{crit['range_kmh'][1]:g} km/h")
    tab.add_column("quantity")
    tab.add_column("value", justify="right")
    vc = crit.get("critical_speed_kmh")
    tab.add_row("result", crit["state"])
    tab.add_row("linear critical speed", "-" if vc is None else f"{vc:.1f} km/h")
    if "unstable_mode" in crit:
        tab.add_row("mode that goes unstable", f"{crit['unstable_mode']} ({crit['unstable_frequency_hz']:.2f} Hz)")
    v5 = crit.get("speed_at_5pct_damping_kmh")
    tab.add_row("its damping ratio falls to 5 % at", "-" if v5 is None else f"{v5:.1f} km/h")
    va = crit.get("speed_least_damping_all_modes_at_5pct_kmh")
    tab.add_row("least damping of all modes falls to 5 % at", "-" if va is None else f"{va:.1f} km/h")
    tab.add_row("least damping ratio found", f"{crit['least_damping_ratio']:.4f} at {crit['least_damping_at_kmh']:g} km/h")
    con.print(tab)
    if crit.get("note"):
        con.print(f"[yellow]note:[/yellow] {crit['note']}")


def main(argv: list[str] | None = None, prog: str = "mbsrail stability") -> int:
    args = build_parser(prog).parse_args(argv)
    from ..scene import SceneError

    try:
        return _main(args)
    except SceneError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT


def _main(args) -> int:
    import numpy as np
    from rich.console import Console

    import mbsrail

    from ..output import json_safe, new_run_dir
    from ..scene import SceneError
    from .locus import SpeedFamily, critical_speed, root_locus, speed_grid, validate_range
    from .modes import mode_table

    con = Console(quiet=args.quiet, width=max(120, Console().width))
    scene = mbsrail.load_scene(args.scene, overrides=args.overrides)
    engine = scene.simulation.engine
    nonlinear = args.ramp or args.bifurcation
    do_modes = args.modes or not (args.locus or nonlinear)
    do_locus = args.locus or not (args.modes or nonlinear)
    if do_locus or nonlinear:
        validate_range(args.v_from, args.v_to, args.step)
    speed = args.speed if args.speed is not None else scene.track.speed_kmh
    if args.speed is not None and not (args.speed > 0):
        raise SceneError(f"--speed: must be a positive speed in km/h, got {args.speed:g}")
    if args.ramp:
        from .nonlinear import validate_ramp

        validate_ramp(args.ramp_from, args.ramp_to, args.ramp_rate)
    out = args.out or new_run_dir(f"{scene.name}-stability")
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {"scene_name": scene.name, "engine": engine, "files": {}, "timing_s": {}}
    from ..scene import provenance

    summary.update({k: v for k, v in provenance(scene).items() if k != "engine"})

    if do_modes:
        t0 = time.perf_counter()
        lin = mbsrail.linearize(scene, speed_kmh=speed)
        modes = lin.eigen()
        table = mode_table(lin, modes)
        summary["timing_s"]["modes"] = time.perf_counter() - t0
        summary["modes"] = {"speed_kmh": speed, "list": [m.to_dict() for m in table]}
        _print_modes(con, table, speed, engine)
        if not args.no_rrd:
            from .recording import write_modes_rrd

            path = write_modes_rrd(out / "modes.rrd", scene, modes, table, speed, engine)
            summary["files"]["modes_rrd"] = path.name
    family = None
    if do_locus or nonlinear:
        t0 = time.perf_counter()
        family = SpeedFamily(scene)
        crit = critical_speed(family, args.v_from, args.v_to, step=min(5.0, args.step * 5))
        summary["timing_s"]["critical_speed"] = time.perf_counter() - t0
        summary["linear"] = crit
    if do_locus:
        t0 = time.perf_counter()
        grid = speed_grid(args.v_from, args.v_to, args.step)
        assert family is not None  # built above: do_locus implies it
        locus = root_locus(family, grid)
        summary["timing_s"]["locus"] = time.perf_counter() - t0
        from .figures import locus_figure

        locus_figure(out / "root_locus.png", locus, crit,
                     f"{scene.name}: modes against speed ({engine} engine, tracked by eigenvector continuity; "
                     f"named at {locus.info['names_at_kmh']:g} km/h)")
        summary["files"]["root_locus_png"] = "root_locus.png"
        rows = []
        for b in locus.oscillatory():
            for v, lam in zip(grid, locus.eigenvalues[:, b]):
                rows.append((v, int(b), locus.names[b], lam.real, lam.imag))
        import csv

        with open(out / "root_locus.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["speed_kmh", "branch", "name_at_lowest_speed", "real_1_s", "imag_rad_s"])
            w.writerows(rows)
        summary["files"]["root_locus_csv"] = "root_locus.csv"
        summary["locus"] = {"speeds": len(grid), "branches": int(locus.oscillatory().size),
                            "worst_step_mac": float(np.min(locus.min_mac[locus.oscillatory()]))}
        _print_critical(con, crit)
    if nonlinear:
        from . import nonlinear as nl

        vc = summary["linear"].get("critical_speed_kmh")
        if args.ramp:
            t0 = time.perf_counter()
            summary["ramp_down"] = nl.ramp_down(scene, args.ramp_from, args.ramp_to, args.ramp_rate)
            summary["timing_s"]["ramp_down"] = time.perf_counter() - t0
            r = summary["ramp_down"]
            con.print(f"ramp-down {args.ramp_from:g} -> {args.ramp_to:g} km/h at {args.ramp_rate:g} km/h/s: "
                      + (f"the limit cycle dies at {r['critical_speed_kmh']:.1f} km/h (non-linear critical speed)"
                         if r.get("critical_speed_kmh") is not None else r["state"]))
        if args.bifurcation:
            t0 = time.perf_counter()
            bif = nl.bifurcation(scene, vc, n_speeds=args.speeds, scheduler=args.scheduler, workers=args.workers,
                                 v_low=args.bif_from, v_high=args.bif_to)
            summary["timing_s"]["bifurcation"] = time.perf_counter() - t0
            from .figures import bifurcation_figure

            bifurcation_figure(out / "bifurcation.png", bif["downward"], bif["upward"], bif["result"],
                               f"{scene.name}: limit cycles against speed ({engine} engine)")
            summary["files"]["bifurcation_png"] = "bifurcation.png"
            summary["bifurcation"] = bif
            res = bif["result"]
            con.print(f"bifurcation: fold (non-linear critical speed) {res.get('fold_speed_kmh')} km/h, Hopf point "
                      f"{res.get('hopf_speed_kmh')} km/h, hunting {res.get('hunting_frequency_hz')} Hz, amplitude at "
                      f"{scene.track.speed_kmh:g} km/h: {res.get('amplitude_at_service_speed_mm')} mm")
    (out / "summary.json").write_text(json.dumps(json_safe(summary), indent=2))
    con.print(f"output folder: {out}")
    return EXIT_OK


if __name__ == "__main__":
    from .._exit import exit_command

    exit_command(main())
