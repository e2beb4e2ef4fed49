"""``python -m mbsrail.study STUDY.yaml [STUDY.yaml ...] [--scheduler tcp://HOST:PORT] [--workers N]
[--out DIR] [--resume] [--seeds N] [--set KEY=VALUE] [--batch N|auto] [--quiet]``

Runs parameter studies (``scenes/studies/*.yaml``) on Dask: every (point, realisation) is a run,
on a LocalCluster with one single-threaded worker process per core by default, or on an
existing cluster. Several study files share one cluster. Each study writes
``logs/studies/<name>-<timestamp>/`` (or ``--out DIR``; ``DIR/<name>`` for several studies):
``results.jsonl`` (the journal, appended per finished task), ``results.parquet`` / ``.csv``
(one row per run), ``points.parquet`` / ``.csv`` (per point: mean, 95 % CI, critical point),
``summary.json`` (minima with intervals, critical-point migration) and ``<name>.png``.

Exit codes: 0 done (failed runs are recorded in the table and counted in the summary), 2 invalid
input (one message, no traceback), 3 the study failed (no run succeeded, or the cluster could
not be started or reached), 130 interrupted (finished runs are kept; continue with --resume).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from rich.table import Table

from mbsrail.commands import kit
from mbsrail.core.process import exit_command
from mbsrail.outputs.plots import FigureWorker
from mbsrail.studies.schema import StudyError, load_study


def build_parser(prog: str) -> argparse.ArgumentParser:
    p = kit.parser(prog, "Run mbsrail parameter studies on Dask.",
                   "scenes/studies/speed.yaml --seeds 3 --workers 2", scene=None,
                   overrides="override a study key: seeds=3, set.simulation.duration=10, report.figure=false",
                   out="output folder (default logs/studies/<name>-<timestamp>; DIR/<name> for several studies)",
                   overwrite=False, quiet="no progress bar and no result tables", scheduler=True)
    p.add_argument("studies", nargs="+", type=Path, help="study file(s), e.g. scenes/studies/speed.yaml")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for --scheduler")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted study: the --out folder, else the latest one of this study")
    p.add_argument("--seeds", type=int, default=None, help="number of track realisations (overrides the file)")
    p.add_argument("--batch", default="auto", help="runs per Dask task: a number or 'auto'")
    p.add_argument("--retries", type=int, default=2, help="Dask retries of a task that raises")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    return p


def print_report(run, execution) -> None:
    con = kit.console(stderr=False)
    loaded, pts, summary = run.loaded, run.outputs["points"], run.outputs["summary"]
    conf = int(round(loaded.study.report.confidence * 100))
    tab = Table(title=f"study {loaded.name}: mean R.M.S. lateral floor acceleration [m/s²] ± {conf} % CI "
                      f"({len(loaded.seeds)} realisation{'s' * (len(loaded.seeds) > 1)})")
    for k in loaded.keys:
        tab.add_column(k, justify="right")
    for p in loaded.study.report.points:
        tab.add_column(p, justify="right")
    tab.add_column("critical")
    tab.add_column("status")
    for _, r in pts.iterrows():
        cells = [f"{r[k]:.4g}" if isinstance(r[k], float) else str(r[k]) for k in loaded.keys]
        for p in loaded.study.report.points:
            m, lo, hi = r[f"rms_{p}_mean"], r[f"rms_{p}_ci_low"], r[f"rms_{p}_ci_high"]
            cells.append("-" if m != m else (f"{m:.4f} ± {(hi - lo) / 2:.4f}" if hi == hi else f"{m:.4f}"))
        cells.append(str(r["critical_point"] or "-"))
        cells.append(r["status"] if r["status"] == "ok" else f"{r['status']}: {str(r['message'])[:60]}")
        tab.add_row(*cells)
    con.print(tab)
    for mig in summary["critical_point"]["migrations"]:
        at = f" at ≈ {mig['at']:.4g}" if mig.get("at") is not None else ""
        con.print(f"critical point migrates {mig['from']} → {mig['to']} between {mig['key']} = "
                  f"{mig['between'][0]:g} and {mig['between'][1]:g}{at}")
    for mn in summary.get("minima", []):
        if mn.get("value") is None:
            con.print(f"minimum of {mn['point']} along {mn['key']}: {mn.get('note')}")
            continue
        ci = (f" [{mn['ci_low']:.4g}, {mn['ci_high']:.4g}]" if mn.get("ci_low") is not None else "")
        fixed = f" ({mn['fixed']})" if mn["fixed"] else ""
        note = f"  [{mn['note']}]" if mn.get("note") else ""
        con.print(f"minimum RMS {mn['point']:>6}: {mn['key']} = {mn['value']:.4g}{ci}{fixed}, "
                  f"RMS {mn['rms_min']:.4f} m/s²{note}")
    counts = summary["runs_by_status"]
    con.print(f"runs: {summary['runs_done']}/{summary['runs_total']} " + ", ".join(f"{k} {v}" for k, v in counts.items())
              + f"; folder {run.out_dir}")


def main(argv: list[str] | None = None, prog: str = "mbsrail study") -> int:
    args = build_parser(prog).parse_args(argv)
    return kit.execute("study", lambda work: _main(args, work.stop))


def _main(args, stop: kit.StopFlag) -> int:
    from mbsrail.studies import execute as X  # lazy: numba's compiled model, after the input checks
    batch: int | str = args.batch
    if batch != "auto":
        try:
            batch = int(batch)
            assert batch >= 1
        except (ValueError, AssertionError):
            raise kit.InputError(f"--batch must be a positive number or 'auto' (got {args.batch!r})") from None
    if args.seeds is not None and args.seeds < 1:
        raise kit.InputError("--seeds must be at least 1")

    # figures are drawn in a background process, started now: it imports matplotlib while the
    # studies load and run, and draws each study's figure as soon as its tables are in
    worker = None
    if not args.no_figures:

        worker = FigureWorker(preload=("mbsrail.studies.figures",), warm_up=False)  # busy from the first study on

    runs = []
    try:
        loaded = [load_study(p, args.overrides, args.seeds) for p in args.studies]
        names = [lo.name for lo in loaded]
        if len(set(names)) != len(names):
            raise StudyError(f"two study files have the same name ({', '.join(names)}); names must differ")
        for lo in loaded:
            out = args.out if (args.out is None or len(loaded) == 1) else args.out / lo.name
            runs.append(X.prepare(lo, out, args.resume))
    except BaseException:
        for r in runs:
            r.journal.close()
        if worker is not None:
            worker.stop()
        raise

    client = cluster = None
    execution = X.Execution()
    t0 = time.perf_counter()
    try:
        from mbsrail.studies import local as L  # frequency engine: milliseconds per run, no cluster

        with stop.interruptible():  # Dask's waits and the local pool block: a signal raises at once

            def done_early(run) -> None:  # a study complete while others still run: write it now
                X.finalise(run, "complete", figures=not args.no_figures, worker=worker)

            if any(r.todo for r in runs) and L.is_local(runs, args.scheduler):
                execution = L.execute_local(runs, args.workers, progress=not args.quiet, on_study_done=done_early)
            elif any(r.todo for r in runs):
                try:
                    tc = time.perf_counter()
                    client, cluster = X.start_client(args.scheduler, args.workers, args.connect_timeout)
                    t_cluster = time.perf_counter() - tc
                except KeyboardInterrupt:
                    raise
                except Exception as exc:  # noqa: BLE001
                    for r in runs:
                        X.finalise(r, "failed", figures=False)
                    if worker is not None:
                        worker.stop()
                    raise kit.RunFailed(f"could not start or reach the Dask cluster: {exc}") from None
                execution = X.execute_runs(runs, client, batch=batch, retries=args.retries, progress=not args.quiet,
                                           on_study_done=done_early)
                execution.start_s += t_cluster
    except (KeyboardInterrupt, kit.Interrupted):
        execution.interrupted = True
    finally:  # after Ctrl-C: quick (issue 9: quiet and within 2 s); from here a signal only sets the flag
        X.stop_client(client, cluster, timeout=1.0 if execution.interrupted else 5.0, interrupted=execution.interrupted)
    wall = time.perf_counter() - t0

    t_fin = time.perf_counter()
    status = "interrupted" if execution.interrupted else "complete"
    code = kit.EXIT_INTERRUPTED if execution.interrupted else kit.EXIT_OK
    for r in runs:
        # after Ctrl-C the tables only (the figure comes with the --resume that completes it)
        if not r.outputs.get("summary"):
            X.finalise(r, status, figures=not (args.no_figures or execution.interrupted), worker=worker)
    if worker is not None:  # the figures the worker drew, then each study's summary.json
        if worker.submitted:
            worker.wait_all()
        else:  # nothing to draw (interrupted, no figure): do not wait for its imports
            worker.stop()
    for r in runs:
        X.complete(r, status)
    for r in runs:
        summary = r.outputs["summary"]
        if not (args.no_figures or execution.interrupted) and L.contour_figure(r) is not None:  # two-key grids
            summary["contour_figure"] = str(r.out_dir / f"{r.loaded.name}_contour.png")
        summary_ok = summary["runs_by_status"].get("ok", 0)
        if not args.quiet:
            print_report(r, execution)
        if not execution.interrupted and summary_ok == 0:
            print(f"error: study {r.loaded.name}: no run succeeded "
                  f"(first message: {r.outputs['points']['message'].iloc[0][:200]})", file=sys.stderr)
            code = kit.EXIT_FAILED
    t_fin = time.perf_counter() - t_fin
    if not args.quiet:
        print(f"{len(runs)} stud{'ies' if len(runs) > 1 else 'y'}, {sum(len(r.todo) for r in runs)} runs in "
              f"{execution.n_tasks} Dask tasks on {execution.n_workers} workers: {wall:.1f} s wall "
              f"(cluster + warm-up {execution.start_s:.1f} s), tables and figures {t_fin:.1f} s", file=sys.stderr)
    if stop() and not execution.interrupted:  # a signal while the tables were written: all written
        print("interrupted while the results were written (every study is complete)", file=sys.stderr)
        return kit.EXIT_INTERRUPTED
    if execution.interrupted:
        print("interrupted: finished runs are kept; continue with --resume"
              + (f" --out {runs[0].out_dir}" if len(runs) == 1 else ""), file=sys.stderr)
    return code


def exit_process(code: int) -> None:
    """End the command-line process with ``code``. After Ctrl-C everything is written and
    flushed; the interpreter's own teardown (numba, Dask, Arrow state: 1-2 s on a loaded
    machine) is skipped so that the study stops within 2 s (issue 9). Otherwise the usual exit,
    without the final garbage collection (:mod:`mbsrail.core.process`)."""

    if code == kit.EXIT_INTERRUPTED:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:  # noqa: BLE001 - a closed pipe: nothing more to say
                pass
        os._exit(code)
    exit_command(code)


if __name__ == "__main__":
    exit_process(main())
