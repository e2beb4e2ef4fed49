"""The run command: ``python -m mbsrail.run SCENE [--set key.path=value ...] [--out DIR] [--live [--pace X]]``
(entry point :mod:`mbsrail.run`, and ``mbsrail run``).

Runs one scene and writes its run folder under ``logs/`` (:mod:`mbsrail.outputs.run_folder`: locked, each
file atomic, ``summary.json`` last). Exit codes: 0 done, 2 invalid input, 3 the simulation failed
(diverged or derailed; everything computed up to then is written), 130 interrupted (Ctrl-C /
SIGTERM; likewise written).
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from rich.table import Table

from mbsrail.commands import kit
from mbsrail.outputs.plots import FigureWorker
from mbsrail.outputs.run_folder import finish_run, open_run_dir, release_run_dir, write_run
from mbsrail.recording.pace import pace_value
from mbsrail.scene.examples import resolve_scene
from mbsrail.scene.schema import load_scene, parse_override


def build_parser(prog: str = "python -m mbsrail.run") -> argparse.ArgumentParser:
    p = kit.parser(prog, "Run one mbsrail scene.", "scenes/ref.yaml --set track.speed_kmh=160 --out logs/ref-160",
                   scene="scene file (YAML), e.g. scenes/ref.yaml, or the name of an example (mbsrail examples), "
                         "e.g. ref", out="run folder (default logs/<name>-<UTC time>)")
    p.add_argument("--live", action="store_true", help="stream to the rerun viewer while simulating, paced to "
                   "real time (see --pace), and keep serving after the run until Ctrl-C")
    p.add_argument("--pace", type=pace_value, default=None, metavar="X",
                   help="with --live (implies it): simulated seconds per wall second, 1 if not given; 0.25 slow motion")
    return p


def _compiled_cache_present() -> bool:
    """numba's on-disk cache of the reference engine (written by the first run; keyed by the
    package's sources, see :func:`mbsrail._key_numba_cache`)."""
    root = os.environ.get("NUMBA_CACHE_DIR")
    return root is not None and any(Path(root).rglob("reference._rk4_kernel*.nbi"))


def print_table(summary: dict, run_dir: Path) -> None:
    con = kit.console()
    rms = summary.get("rms_lateral_acceleration") or {}
    peak = summary.get("max_abs_lateral_acceleration") or {}
    tab = Table(title=f"{summary['scene_name']} at {summary['speed_kmh']:g} km/h "
                      f"({summary['engine']} engine, seed {summary['seed']})")
    tab.add_column("floor point")
    tab.add_column("RMS a_y \\[m/s²]", justify="right")
    tab.add_column("max |a_y| \\[m/s²]", justify="right")
    for p in ("centre", "front", "rear"):
        r = rms.get(p)
        mark = "  ← critical" if summary.get("critical_point") == p else ""
        tab.add_row(p, "-" if r is None else f"{r:.4f}{mark}", "-" if p not in peak else f"{peak[p]:.3f}")
    con.print(tab)
    extra = []
    if summary.get("max_abs_Y_Q") is not None:
        extra.append(f"max |Y/Q| {summary['max_abs_Y_Q']:.3f}")
    if summary.get("max_flange_force_N") is not None:
        extra.append(f"max flange force {summary['max_flange_force_N'] / 1e3:.2f} kN")
    if summary.get("real_time_factor"):
        extra.append(f"{summary['simulated_s']:.1f} s simulated in {summary['wall_time_s']:.2f} s "
                     f"({summary['real_time_factor']:.0f}x real time)")
    con.print("  ".join(extra))
    curving = summary.get("curving")  # mbsrail/analyses/curving_outputs.py, printed where the route curves
    if curving and (summary.get("derived") or {}).get("route", "straight") != "straight":
        per = list(curving["wheelsets"].values())

        def each(key: str, scale: float, fmt: str) -> str:
            return "/".join(format(w[key] * scale, fmt) for w in per)

        con.print(f"curving (wheelsets in order): |aoa| {each('max_abs_aoa_rad', 1e3, '.1f')} mrad, "
                  f"Tγ {each('max_tgamma_N', 1.0, '.0f')} N, flange {each('max_flange_force_N', 1e-3, '.1f')} kN; "
                  f"max |a_nc| {curving['max_abs_a_nc_ms2']:.2f} m/s²")
    for w in summary.get("warnings", []):
        con.print(f"[yellow]warning:[/yellow] {w}")
    inst = summary.get("instability") or {}  # EN 14363 criteria (mbsrail/analyses/criteria.py)
    if inst.get("message") and inst.get("unstable_from_m") is None:
        con.print(inst["message"])
    print_safety(con, summary.get("safety"))
    con.print(f"status: {summary['status']}" + (f" — {summary['message']}" if summary["message"] else ""))
    con.print(f"run folder: {run_dir}")


def print_safety(con, safety: dict | None) -> None:
    """The EN 14363 checks of each section (mbsrail/analyses/safety.py): processed value, the instantaneous
    peak beside it, the limit and the result; then the verdict."""
    from mbsrail.analyses.safety import (  # lazy: numba's compiled model, after the input checks
        fmt,
    )


    if not safety:
        return
    for name, sec in (safety.get("sections") or {}).items():
        if not sec.get("evaluated"):
            continue
        a, b = sec["s_m"]
        tab = Table(title=f"safety, section {name} ({a:.0f}-{b:.0f} m; EN 14363 processing)", title_justify="left")
        for col in ("check", "processed", "instantaneous peak", "limit", "at", "result"):
            tab.add_column(col, justify="left" if col in ("check", "at", "result") else "right")
        for c in sec["checks"].values():
            tab.add_row(c["label"], fmt(c["value"], c["unit"]), f"{c['peak_of']} {fmt(c['peak'], c['unit'])}",
                        fmt(c["limit"], c["unit"]), c["where"], "ok" if c["pass"] else "[red]EXCEEDED[/red]")
        con.print(tab)
    verdict = safety.get("verdict", "not evaluated")
    if verdict == "within limits":
        con.print("safety verdict (EN 14363 processed values): [green]within limits[/green]")
    elif verdict == "limits exceeded":
        con.print("safety verdict (EN 14363 processed values): [red]LIMITS EXCEEDED[/red] (see the warnings)")
    else:
        con.print(f"safety verdict: [yellow]not evaluated[/yellow] — {safety.get('message', '')}")


def main(argv: list[str] | None = None, prog: str = "python -m mbsrail.run") -> int:
    args = build_parser(prog).parse_args(argv)
    args.live = args.live or args.pace is not None  # --pace implies --live
    return kit.execute("run", lambda work: _main(args, work.stop))


def _main(args, stop: kit.StopFlag) -> int:
    # the figure's process first, before the scene is even read: it imports matplotlib and warms
    # its renderer up while this one imports numba and runs; ended at once if no figure is wanted
    figure = FigureWorker()
    try:
        return _run(args, stop, figure)
    finally:
        if not figure.submitted:
            figure.stop()


def _run(args, stop: kit.StopFlag, figure) -> int:
    from mbsrail.outputs.sinks import (  # lazy: numba's compiled model, after the input checks
        make_sinks,
        serve_after_run,
    )
    from mbsrail.runs.driver import (  # lazy: numba's compiled model, after the input checks
        prepare,
        run_model,
    )
    scene = load_scene(resolve_scene(args.scene), args.overrides)
    if not scene.output.figure:
        figure.stop()
        figure = None
    if scene.simulation.engine == "frequency":  # no time stepping: mbsrail/runs/frequency_run.py
        return _run_frequency(args, scene, figure)

    if not args.quiet and not _compiled_cache_present():
        print("first run in this checkout: compiling the model (about 10-20 s, cached afterwards) ...",
              file=sys.stderr, flush=True)
    try:
        model, checks = prepare(scene)
    except (ArithmeticError, ValueError) as exc:  # the schema's ranges should prevent this: last guard
        raise kit.InputError(f"{args.scene}: the scene's values give an unusable model "
                             f"({type(exc).__name__}: {str(exc)[:200]}); check the values near the ends of "
                             f"their ranges") from None
    # created, locked against a second writer, refused if it holds another run (issue 9)
    run_dir = open_run_dir(args.out, scene.name, overwrite=args.overwrite)
    try:
        sinks = make_sinks(scene, run_dir, live=args.live, pace=args.pace or 1.0, should_stop=stop)
    except BaseException:
        release_run_dir(run_dir)
        raise
    bar = None
    if not args.quiet:
        from tqdm import tqdm  # lazy: tqdm 140 ms at import (tools/import_costs.py)

        bar = tqdm(total=scene.simulation.duration, unit="s sim", bar_format=(
            "{desc}{percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}<{remaining}]"),
            desc=f"{scene.name} ({scene.simulation.engine}) ", file=sys.stderr, leave=False, mininterval=0.5)

    def progress(t: float) -> None:
        if bar is not None:
            bar.update(t - bar.n)

    try:
        result, summary = run_model(scene, model, checks, progress=progress, sinks=sinks, should_stop=stop)
    except Exception as exc:  # an engine error we did not foresee: say it, keep the exit code
        release_run_dir(run_dir)
        raise kit.RunFailed(f"the {scene.simulation.engine} engine failed: {type(exc).__name__}: {exc}") from None
    finally:
        if bar is not None:
            bar.close()
    try:  # each file atomically, summary.json last (issue 9); the lock is held until finish_run
        write_run(run_dir, scene, result, summary, figure, release=False)
    except OSError as exc:
        finish_run(run_dir, figure, discard=True)
        raise kit.RunFailed(f"could not write the run folder {run_dir}: {exc}") from None
    closed = None
    if not args.quiet:
        try:
            print_table(summary.to_dict(), run_dir)
        except BrokenPipeError as exc:  # the reader of stdout left (| head -1): the folder is finished first
            closed = exc

    def finalize(sd: dict) -> dict:  # right before summary.json: an interruption while writing
        if stop() and result.status == "ok":
            return dict(sd, status="interrupted",
                        message="interrupted while the results were written (the results are complete)")
        return sd

    try:  # the figure in place, summary.json last, the lock released
        finish_run(run_dir, figure, finalize)
    except OSError as exc:
        raise kit.RunFailed(f"could not write the run folder {run_dir}: {exc}") from None
    if closed is not None:
        raise closed  # the kit ends the command quietly (kit.EXIT_BROKEN_PIPE)
    interrupted = result.status == "interrupted" or stop()
    serve_after_run(sinks, stop)  # --live: until Ctrl-C, which then leaves the exit code as it is
    if interrupted:
        why = result.message if result.status == "interrupted" else "interrupted while the results were written"
        print(f"interrupted: {why}; the results are in {run_dir}", file=sys.stderr)
        return kit.EXIT_INTERRUPTED
    if not result.ok:
        raise kit.RunFailed(f"{result.message}; results up to then are in {run_dir}")
    return kit.EXIT_OK


def refuse_time_outputs(scene, live: bool = False, overrides: list[str] | tuple[str, ...] = ()) -> None:
    """An input error for what asks for a time history the frequency engine does not have: ``--live``,
    and ``--set output.mcap=true`` (not the scene's own ``output.mcap``: its default, on, is for the
    time-domain engines, and every resolved scene.yaml of a run spells it out)."""

    if live:
        raise kit.InputError("--live: the frequency engine has no time history to stream; drop --live, or use "
                             "--set simulation.engine=reference to watch the run")
    if scene.output.mcap and any(parse_override(o)[0] == ["output", "mcap"] for o in overrides):
        raise kit.InputError("--set output.mcap=true: the frequency engine has no time history, so it writes no MCAP "
                             "log (the spectra are in spectra.parquet); drop it, or use --set simulation.engine=reference")


def _run_frequency(args, scene, figure) -> int:
    """The run on the frequency engine (:mod:`mbsrail.runs.frequency_run`): 0, or invalid input, or
    failed (unstable: there is no stationary response). ``figure``: the command's
    :class:`~mbsrail.outputs.plots.FigureWorker`, or None (drawn here)."""
    from mbsrail.engines.frequency import (  # lazy: numba's compiled model, after the input checks
        UnstableError,
    )
    from mbsrail.runs.frequency_run import (  # lazy: numba's compiled model, after the input checks
        simulate_frequency,
        write_frequency_run,
    )

    refuse_time_outputs(scene, args.live, args.overrides)
    try:
        run = simulate_frequency(scene, raise_unstable=True)
    except UnstableError as exc:
        raise kit.RunFailed(str(exc)) from None
    run_dir = open_run_dir(args.out, scene.name, overwrite=args.overwrite)  # created and locked (issue 9)
    try:
        write_frequency_run(run_dir, run, figure)
    except OSError as exc:
        raise kit.RunFailed(f"could not write the run folder {run_dir}: {exc}") from None
    if not args.quiet:
        resp = run.response
        assert resp is not None  # simulate_frequency sets it
        print_table({k: v for k, v in run.summary.to_dict().items() if k != "max_flange_force_N"}, run_dir)  # null here
        print(f"frequency engine, {resp.method} linearisation: {resp.info['frequencies']} frequencies "
              f"in {resp.wall_time_s * 1e3:.1f} ms" + (
                  f", {resp.gains['iterations']} iterations" if resp.method == "statistical" else ""))
        info = resp.info
        if info.get("spectrum") == "file":
            print(f"alignment PSD: Welch estimate of {info['file']} ({info['welch_segments']} Hann segments of "
                  f"{info['welch_segment_m']:.0f} m, resolution {info['welch_resolution_rad_per_m']:.4f} rad/m)")
    return kit.EXIT_OK


if __name__ == "__main__":
    from mbsrail.core.process import exit_command

    exit_command(main())
