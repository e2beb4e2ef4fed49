"""``mbsrail stability SCENE [--modes] [--speed V] [--locus --from 20 --to 400 --step 1]
[--ramp] [--bifurcation] [--set KEY=VALUE] [--out DIR]``

Linear stability of a scene's vehicle through :func:`mbsrail.linearize` on the scene's engine
(``--set simulation.engine=exudyn`` works too): the modes at a speed (table, ``modes.rrd``), the
root locus with modes tracked by eigenvector continuity, the linear critical speed; and, on
request, the non-linear critical speed by a speed ramp-down and the bifurcation diagram.
A mode's frequency is Im(lambda)/2pi, the damped frequency, here and in ``crosscheck``.
Writes the files and ``summary.json`` last to ``logs/<scene>-stability-<UTC time>/`` (or
``--out``; locked and atomic, :mod:`.folder`). With neither ``--modes`` nor ``--locus`` nor a
non-linear analysis, both linear analyses run. Exit codes: 0 done (also for a vehicle stable or
unstable over the whole range), 2 invalid input or too much work asked for, 3 failed,
130 interrupted (the analyses finished by then are kept).
"""
from __future__ import annotations

import argparse
import csv
import io
import time

import numpy as np
from rich.table import Table

from mbsrail.commands import kit
from mbsrail.scene.schema import provenance

MAX_LOCUS_SPEEDS = 5000  # eigenproblems of a root locus: ~5 ms each, so at most about 30 s
MAX_BIFURCATION_SPEEDS = 400  # time-domain runs per branch of the bifurcation diagram (seconds each)
MAX_RAMP_S = 7200.0  # simulated seconds of a ramp-down (about a minute of computing per 1000 s)
FILES = ("modes.rrd", "root_locus.png", "root_locus.csv", "bifurcation.png", "ramp_down.png", "ramp_down.parquet")


def build_parser(prog: str) -> argparse.ArgumentParser:
    p = kit.parser(prog, "Linear and non-linear stability of a scene's vehicle.",
                   "scenes/ref.yaml --locus --from 50 --to 350 --step 2",
                   overrides="override a scene key (repeatable), e.g. --set simulation.engine=reference",
                   out="output folder (default logs/<name>-stability-<UTC time>)", scheduler=True)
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
    p.add_argument("--no-rrd", action="store_true", help="do not write modes.rrd")
    return p


def _print_modes(con, table, speed, engine) -> None:
    from rich.console import JustifyMethod  # lazy: rich.console 55 ms at import (tools/import_costs.py)

    tab = Table(title=f"modes at {speed:g} km/h ({engine} engine): kinetic-energy shares")
    cols: tuple[tuple[str, JustifyMethod], ...] = (
        ("#", "right"), ("mode", "left"), ("f = Im λ/2π \\[Hz]", "right"), ("ζ", "right"),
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
    if "no_steady_state_from_kmh" in crit:
        tab.add_row("range ends: no steady curving state from", f"{crit['no_steady_state_from_kmh']:g} km/h")
    con.print(tab)
    if "no_steady_state_reason" in crit:
        con.print(f"[yellow]note:[/yellow] the curve is linearised about its quasi-static state; "
                  f"{crit['no_steady_state_reason']}")
    if crit.get("note"):
        con.print(f"[yellow]note:[/yellow] {crit['note']}")


def main(argv: list[str] | None = None, prog: str = "mbsrail stability") -> int:
    args = build_parser(prog).parse_args(argv)
    return kit.execute("stability", lambda work: _main(args, work))


def check_work(args, do_locus: bool, nonlinear: bool) -> None:
    """Every option checked, and the work it asks for bounded, before anything is computed."""
    from mbsrail.stability.locus import (  # lazy: numba's compiled model, after the input checks
        speed_grid_size,
        validate_range,
    )
    from mbsrail.stability.nonlinear import (  # lazy: numba's compiled model, after the input checks
        HOLD_S,
        MAX_SPEED_KMH,
        MIN_SPEED_KMH,
        validate_ramp,
    )

    if args.speed is not None and not (MIN_SPEED_KMH <= args.speed <= MAX_SPEED_KMH):
        raise kit.InputError(f"--speed: must be a speed of {MIN_SPEED_KMH:g} to {MAX_SPEED_KMH:g} km/h "
                         f"(as track.speed_kmh), got {args.speed:g}")
    if do_locus or nonlinear:
        validate_range(args.v_from, args.v_to, args.step)
        for name, v in (("--from", args.v_from), ("--to", args.v_to)):
            if not MIN_SPEED_KMH <= v <= MAX_SPEED_KMH:
                raise kit.InputError(f"{name}: {v:g} km/h is outside the speeds a scene accepts "
                                 f"({MIN_SPEED_KMH:g} to {MAX_SPEED_KMH:g} km/h, as track.speed_kmh)")
        if do_locus:
            kit.refuse_work("--step", speed_grid_size(args.v_from, args.v_to, args.step), MAX_LOCUS_SPEEDS,
                            "root-locus speeds", f"--from {args.v_from:g} --to {args.v_to:g} in steps of "
                            f"{args.step:g} km/h; enlarge --step or narrow the range")
    if args.ramp:
        validate_ramp(args.ramp_from, args.ramp_to, args.ramp_rate)
        kit.refuse_work("--ramp-rate", HOLD_S + (args.ramp_from - args.ramp_to) / args.ramp_rate, MAX_RAMP_S,
                        "s of simulated ramp-down", "(--ramp-from - --ramp-to) / --ramp-rate; raise --ramp-rate "
                        "or narrow the ramp")
    if args.bifurcation:
        if args.speeds < 2:
            raise kit.InputError(f"--speeds {args.speeds}: need at least 2 speeds per branch")
        kit.refuse_work("--speeds", args.speeds, MAX_BIFURCATION_SPEEDS, "speeds per bifurcation branch",
                        "each is a time-domain run of several seconds")
        validate_ramp(args.bif_to, args.bif_from, 1.0, ("--bif-to", "--bif-from", "rate"))


def _main(args, work: kit.Work) -> int:
    from mbsrail import api  # lazy: numba's compiled model, after the input checks
    from mbsrail.analyses.modes import (  # lazy: numba's compiled model, after the input checks
        mode_table,
    )
    from mbsrail.stability import nonlinear as nl  # lazy: numba's compiled model, after the input checks
    from mbsrail.stability.figures import (  # lazy: matplotlib (tools/import_costs.py)
        bifurcation_figure,
        locus_figure,
        ramp_figure,
        write_ramp_history,
    )
    from mbsrail.stability.locus import (  # lazy: numba's compiled model, after the input checks
        SpeedFamily,
        critical_speed,
        root_locus,
        speed_grid,
    )
    from mbsrail.stability.recording import (  # lazy: numba's compiled model, after the input checks
        write_modes_rrd,
    )


    stop = work.stop
    con = kit.console(quiet=args.quiet, width=max(120, kit.console().width))
    scene = api.load_scene(args.scene, overrides=args.overrides)
    engine = scene.simulation.engine
    nonlinear = args.ramp or args.bifurcation
    do_modes = args.modes or not (args.locus or nonlinear)
    do_locus = args.locus or not (args.modes or nonlinear)
    check_work(args, do_locus, nonlinear)
    speed = args.speed if args.speed is not None else scene.track.speed_kmh
    out = work.open(args.out, f"{scene.name}-stability", FILES, args.overwrite)
    summary = work.summary
    summary.update({"scene_name": scene.name, "engine": engine, "timing_s": {},
                    "frequency_definition": "Im(lambda)/2pi: the damped frequency of a mode [Hz]"})
    summary.update({k: v for k, v in provenance(scene).items() if k != "engine"})

    if do_modes:
        t0 = time.perf_counter()
        with stop.interruptible():
            lin = api.linearize(scene, speed_kmh=speed)
            modes = lin.eigen()
            table = mode_table(lin, modes)
        summary["timing_s"]["modes"] = time.perf_counter() - t0
        summary["modes"] = {"speed_kmh": speed, "list": [m.to_dict() for m in table]}
        _print_modes(con, table, speed, engine)
        if not args.no_rrd:

            try:
                out.write("modes.rrd", lambda tmp: write_modes_rrd(tmp, scene, modes, table, speed, engine),
                          "modes_rrd")
            except RuntimeError as exc:  # rerun's file writer: its thread ends on a full disk
                raise kit.RunFailed(f"could not write {out.file('modes.rrd')}: {exc} (rerun's writer stopped: "
                                    f"is the disk full or read-only?)") from None
        stop.check()
    family = None
    crit: dict = {}
    if do_locus or nonlinear:
        t0 = time.perf_counter()
        with stop.interruptible():
            family = SpeedFamily(scene)
            crit = critical_speed(family, args.v_from, args.v_to, step=min(5.0, args.step * 5))
        summary["timing_s"]["critical_speed"] = time.perf_counter() - t0
        summary["linear"] = crit
    if do_locus:
        t0 = time.perf_counter()
        grid = speed_grid(args.v_from, args.v_to, args.step)
        assert family is not None  # built above: do_locus implies it
        bar = kit.progress(len(grid), "root locus", "speeds", quiet=args.quiet)

        def on_speed(k: int) -> None:
            bar.update(k - bar.n)
            stop.check()

        try:
            locus = root_locus(family, grid, on_speed=on_speed)
        finally:
            bar.close()
        summary["timing_s"]["locus"] = time.perf_counter() - t0

        out.write("root_locus.png", lambda tmp: locus_figure(
            tmp, locus, crit, f"{scene.name}: modes against speed ({engine} engine, tracked by eigenvector "
                              f"continuity; named at {locus.info['names_at_kmh']:g} km/h)"), "root_locus_png")
        text = io.StringIO(newline="")
        w = csv.writer(text)
        w.writerow(["speed_kmh", "branch", "name_at_lowest_speed", "real_1_s", "imag_rad_s"])
        for b in locus.oscillatory():
            for v, lam in zip(grid, locus.eigenvalues[:, b]):
                w.writerow((v, int(b), locus.names[b], lam.real, lam.imag))
        out.write("root_locus.csv", lambda tmp: tmp.write_text(text.getvalue(), newline=""), "root_locus_csv")
        summary["locus"] = {"speeds": len(grid), "branches": int(locus.oscillatory().size),
                            "worst_step_mac": float(np.min(locus.min_mac[locus.oscillatory()]))}
        _print_critical(con, crit)
        stop.check()
    if nonlinear:

        vc = crit.get("critical_speed_kmh")
        if args.ramp:
            t0 = time.perf_counter()
            duration = nl.HOLD_S + (args.ramp_from - args.ramp_to) / args.ramp_rate
            bar = kit.progress(duration, "ramp-down", "s sim", quiet=args.quiet)
            try:
                r = nl.ramp_down(scene, args.ramp_from, args.ramp_to, args.ramp_rate,
                                 progress=lambda t: bar.update(t - bar.n), should_stop=stop, keep_history=True)
            finally:
                bar.close()
            hist = r.pop("history", None)
            summary["ramp_down"] = r
            if hist is not None:  # the ramp's time history and its figure (also when interrupted: what ran)

                out.write("ramp_down.parquet", lambda tmp: write_ramp_history(tmp, hist, r), "ramp_down_parquet")
                out.write("ramp_down.png", lambda tmp: ramp_figure(
                    tmp, hist, r, f"{scene.name}: speed ramp-down ({engine} engine, ideal track)"), "ramp_down_png")
            summary["timing_s"]["ramp_down"] = time.perf_counter() - t0
            stop.check()  # an interrupted ramp is recorded as far as it got, and the command ends with 130
            con.print(f"ramp-down {args.ramp_from:g} -> {args.ramp_to:g} km/h at {args.ramp_rate:g} km/h/s: "
                      + (f"the limit cycle dies at {r['critical_speed_kmh']:.1f} km/h (non-linear critical speed)"
                         if r.get("critical_speed_kmh") is not None else r["state"]))
        if args.bifurcation:
            t0 = time.perf_counter()
            bar = kit.progress(args.speeds + 1, "bifurcation", "runs", quiet=args.quiet)
            try:
                with stop.interruptible():  # Dask: the waits cannot poll the flag
                    bif = nl.bifurcation(scene, vc, n_speeds=args.speeds, scheduler=args.scheduler,
                                         workers=args.workers, v_low=args.bif_from, v_high=args.bif_to,
                                         progress=lambda k: bar.update(k - bar.n))
            finally:
                bar.close()
            summary["timing_s"]["bifurcation"] = time.perf_counter() - t0

            out.write("bifurcation.png", lambda tmp: bifurcation_figure(
                tmp, bif["downward"], bif["upward"], bif["result"],
                f"{scene.name}: limit cycles against speed ({engine} engine)"), "bifurcation_png")
            summary["bifurcation"] = bif
            res = bif["result"]
            con.print(f"bifurcation: fold (non-linear critical speed) {res.get('fold_speed_kmh')} km/h, Hopf point "
                      f"{res.get('hopf_speed_kmh')} km/h, hunting {res.get('hunting_frequency_hz')} Hz, amplitude at "
                      f"{scene.track.speed_kmh:g} km/h: {res.get('amplitude_at_service_speed_mm')} mm")
    stop.check()
    work.finish()
    con.print(f"output folder: {out.path}")
    return kit.EXIT_OK


if __name__ == "__main__":
    from mbsrail.core.process import exit_command

    exit_command(main())
