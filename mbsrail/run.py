"""``python -m mbsrail.run SCENE [--set key.path=value ...] [--out DIR] [--live]``

Runs one scene and writes its run folder under ``logs/``. Exit codes: 0 done, 2 invalid input,
3 the simulation failed (diverged or derailed; everything computed up to then is written),
130 interrupted (Ctrl-C / SIGTERM; likewise written).
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

EXIT_OK, EXIT_INPUT, EXIT_FAILED, EXIT_INTERRUPTED = 0, 2, 3, 130


def build_parser(prog: str = "python -m mbsrail.run") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description="Run one mbsrail scene.")
    p.add_argument("scene", help="scene file (YAML), e.g. scenes/ref.yaml, or the name of an example "
                   "(mbsrail examples), e.g. ref")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key, e.g. --set track.speed_kmh=160 (repeatable)")
    p.add_argument("--out", type=Path, default=None, help="run folder (default logs/<name>-<timestamp>)")
    p.add_argument("--live", action="store_true", help="stream to the rerun viewer while simulating")
    p.add_argument("--overwrite", action="store_true",
                   help="--out holds an earlier run: delete its files first (else the run is refused)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    return p


def _compiled_cache_present() -> bool:
    """numba's on-disk cache of the reference engine (written by the first run; keyed by the
    package's sources, see :func:`mbsrail._key_numba_cache`)."""
    root = os.environ.get("NUMBA_CACHE_DIR")
    return root is not None and any(Path(root).rglob("reference.rk4_chunk*.nbi"))


def print_table(summary: dict, run_dir: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console()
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
    for w in summary.get("warnings", []):
        con.print(f"[yellow]warning:[/yellow] {w}")
    inst = summary.get("instability") or {}  # EN 14363 criteria (mbsrail/criteria.py)
    if inst.get("message") and inst.get("unstable_from_m") is None:
        con.print(inst["message"])
    con.print(f"status: {summary['status']}" + (f" — {summary['message']}" if summary["message"] else ""))
    con.print(f"run folder: {run_dir}")


class StopFlag:
    """Ctrl-C and SIGTERM set a flag that the driver polls between chunks, so an interruption
    never lands inside a sink or a file being written (the run stops at the next chunk boundary,
    at most about a second of simulated time later). A second Ctrl-C interrupts at once."""

    def __init__(self) -> None:
        self.caught = 0
        self.saved = {sig: signal.getsignal(sig) for sig in _SIGNALS}
        for sig in _SIGNALS:
            signal.signal(sig, self._note)

    def _note(self, signum, frame) -> None:  # noqa: ARG002
        self.caught += 1
        if self.caught > 1 and signum == signal.SIGINT:
            raise KeyboardInterrupt

    def __call__(self) -> bool:
        return self.caught > 0

    def restore(self) -> None:  # a caller in the same process (tests, notebooks) gets its handlers back
        for sig, handler in self.saved.items():
            if handler is not None:
                signal.signal(sig, handler)


_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _self_signal(phase: str) -> None:
    """Test hook for the interruption stress test: ``MBSRAIL_TEST_SIGNAL=phase[:n]`` sends this
    process SIGTERM the n-th time (default 1st) it reaches ``phase``."""
    want = os.environ.get("MBSRAIL_TEST_SIGNAL")
    if not want:
        return
    name, _, nth = want.partition(":")
    if name != phase:
        return
    _HOOK_COUNT[phase] = _HOOK_COUNT.get(phase, 0) + 1
    if _HOOK_COUNT[phase] == int(nth or 1):
        os.kill(os.getpid(), signal.SIGTERM)


_HOOK_COUNT: dict[str, int] = {}


def main(argv: list[str] | None = None, prog: str = "python -m mbsrail.run") -> int:
    stop = StopFlag()
    try:
        return _main(argv, prog, stop)
    except KeyboardInterrupt:  # a second Ctrl-C before anything was computed
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        stop.restore()


def _main(argv: list[str] | None, prog: str, stop: StopFlag) -> int:
    args = build_parser(prog).parse_args(argv)
    # the figure's process first, before the scene is even read: it imports matplotlib and warms
    # its renderer up while this one imports numba and runs; ended at once if no figure is wanted
    from .plots import FigureWorker

    figure = FigureWorker()
    try:
        return _run(args, stop, figure)
    finally:
        if not figure.submitted:
            figure.stop()


def _run(args, stop: StopFlag, figure) -> int:
    from .examples import resolve_scene
    from .output import finish_run, open_run_dir, write_run
    from .scene import SceneError, load_scene

    _self_signal("start")
    try:
        scene = load_scene(resolve_scene(args.scene), args.overrides)
        if not scene.output.figure:
            figure.stop()
            figure = None
        if scene.simulation.engine == "frequency":  # no time stepping: mbsrail/frequency_run.py
            from .frequency_run import run_command

            return run_command(scene, args.out, args.quiet, overwrite=args.overwrite, live=args.live, figure=figure,
                               overrides=args.overrides)
        from .runner import prepare, run_model
        from .sinks import make_sinks

        if not args.quiet and not _compiled_cache_present():
            print("first run in this checkout: compiling the model (about 10-20 s, cached afterwards) ...",
                  file=sys.stderr, flush=True)
        model, checks = prepare(scene)
    except SceneError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except (ArithmeticError, ValueError) as exc:  # the schema's ranges should prevent this: last guard
        print(f"error: {args.scene}: the scene's values give an unusable model "
              f"({type(exc).__name__}: {str(exc)[:200]}); check the values near the ends of their ranges",
              file=sys.stderr)
        return EXIT_INPUT
    _self_signal("prepared")
    try:  # created, locked against a second writer, refused if it holds another run (issue 9)
        run_dir = open_run_dir(args.out, scene.name, overwrite=args.overwrite)
    except SceneError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    try:
        sinks = make_sinks(scene, run_dir, live=args.live)
    except SceneError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    if os.environ.get("MBSRAIL_TEST_SIGNAL"):
        sinks = [_HookedSink(s) for s in sinks]

    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=scene.simulation.duration, unit="s sim", bar_format=(
            "{desc}{percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}<{remaining}]"),
            desc=f"{scene.name} ({scene.simulation.engine}) ", file=sys.stderr, leave=False, mininterval=0.5)

    def progress(t: float) -> None:
        _self_signal("chunk")
        if bar is not None:
            bar.update(t - bar.n)

    try:
        result, summary = run_model(model, checks, progress=progress, sinks=sinks, should_stop=stop)
    except Exception as exc:  # an engine error we did not foresee: say it, keep the exit code
        print(f"error: the {scene.simulation.engine} engine failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        if bar is not None:
            bar.close()
    _self_signal("simulated")
    try:  # each file atomically, summary.json last (issue 9); the lock is held until finish_run
        write_run(run_dir, scene, result, summary, figure, on_file=lambda name: _self_signal("writing"),
                  release=False)
    except OSError as exc:
        finish_run(run_dir, figure, discard=True)
        print(f"error: could not write the run folder {run_dir}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    if not args.quiet:
        print_table(summary.to_dict(), run_dir)

    def finalize(sd: dict) -> dict:  # right before summary.json: an interruption while writing
        if stop() and result.status == "ok":
            return dict(sd, status="interrupted",
                        message="interrupted while the results were written (the results are complete)")
        return sd

    try:  # the figure in place, summary.json last, the lock released
        finish_run(run_dir, figure, finalize, on_file=lambda name: _self_signal("writing"))
    except OSError as exc:
        print(f"error: could not write the run folder {run_dir}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    if result.status == "interrupted" or stop():
        why = result.message if result.status == "interrupted" else "interrupted while the results were written"
        print(f"interrupted: {why}; the results are in {run_dir}", file=sys.stderr)
        return EXIT_INTERRUPTED
    if not result.ok:
        print(f"error: {result.message}; results up to then are in {run_dir}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


class _HookedSink:
    """Wraps a sink so the stress test can signal in the middle of a hand-over."""

    def __init__(self, sink) -> None:
        self.sink = sink

    def write(self, t, channels) -> None:
        _self_signal("sink")
        self.sink.write(t, channels)

    def close(self, summary) -> None:
        _self_signal("close")
        self.sink.close(summary)


if __name__ == "__main__":
    from ._exit import exit_command

    exit_command(main())
