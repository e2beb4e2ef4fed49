"""The study's outputs once its runs are in: the results and points tables, the summary with the
optima and the critical point, the figures."""
from __future__ import annotations

import json
import os
import sys

import pandas as pd

from mbsrail.outputs.run_folder import (
    REPORT,
    atomic_write,
    atomic_write_text,
    json_safe,
    release_run_dir,
    temporary_name,
    write_report,
)
from mbsrail.studies import stats
from mbsrail.studies.figures import figure_data, study_figure
from mbsrail.studies.journal import META, POINTS_CSV, POINTS_PQ, SUMMARY, TABLE_CSV, TABLE_PQ, StudyRun
from mbsrail.studies.schema import LoadedStudy


def _typed(df: pd.DataFrame) -> pd.DataFrame:
    """Object columns that mix types (Arrow cannot type them) as text, so the table is always
    written; the schema's sweep check keeps swept columns homogeneous, this is the backstop."""
    out = df.copy()
    for c in out.columns:
        if out[c].dtype == object:
            kinds = {type(v) for v in out[c] if v is not None and not (isinstance(v, float) and v != v)}
            if len(kinds) > 1:
                out[c] = out[c].map(lambda v: None if v is None else str(v))
    return out


def _fallback_summary(rows: pd.DataFrame, loaded: LoadedStudy, error: str) -> dict:
    counts = rows["status"].value_counts().to_dict() if len(rows) else {}
    return {"study": loaded.name, "swept_keys": loaded.keys, "runs_total": len(loaded.tasks),
            "runs_done": int(len(rows)), "runs_by_status": {str(k): int(v) for k, v in counts.items()},
            "critical_point": {"most_often": None, "by_point": [], "migrations": []}, "minima": [],
            "statistics_error": error}


def _attempt(errors: list[str], what: str, fn) -> None:
    """Write one output; a failure is recorded in ``errors``, and the other outputs are still written."""
    try:
        fn()
    except Exception as exc:  # noqa: BLE001 - reported in the summary and on stderr
        errors.append(f"{what}: {type(exc).__name__}: {str(exc)[:300]}")


def finalise(run: StudyRun, status: str, figures: bool = True, worker=None) -> dict:
    """Write the sorted tables, the per-point table, the summary and the figure. Each file is
    written atomically and on its own: a file that cannot be written (a bad value, a full disk)
    is reported in the summary and on stderr, and never stops the others, nor study.json's status.

    ``worker``: a :class:`mbsrail.outputs.plots.FigureWorker`. The figure is then drawn there, into a
    temporary file, while this process goes on; summary.json and study.json wait for it in
    :func:`complete` (a folder with a summary.json holds complete files only, issue 9). Without a
    worker the figure is drawn here and the study is complete on return."""

    run.journal.close()
    loaded = run.loaded
    d = run.out_dir
    errors: list[str] = []

    def attempt(what: str, fn) -> None:
        _attempt(errors, what, fn)

    rows = run.journal.frame()
    typed = _typed(rows)
    attempt(TABLE_PQ, lambda: atomic_write(d / TABLE_PQ, lambda tmp: typed.to_parquet(tmp, index=False)))
    if loaded.study.report.csv:
        attempt(TABLE_CSV, lambda: atomic_write(d / TABLE_CSV, lambda tmp: rows.to_csv(tmp, index=False)))
    try:
        pts = stats.point_table(rows, loaded)
        summary = stats.summarise(rows, pts, loaded)
    except Exception as exc:  # noqa: BLE001
        pts = pd.DataFrame({"point": range(len(loaded.points)), "status": "failed",
                            "message": f"statistics failed: {exc}", "critical_point": None})
        summary = _fallback_summary(rows, loaded, f"{type(exc).__name__}: {exc}")
        errors.append(f"statistics: {type(exc).__name__}: {str(exc)[:300]}")
    pts_out = _typed(pts)
    attempt(POINTS_PQ, lambda: atomic_write(d / POINTS_PQ, lambda tmp: pts_out.to_parquet(tmp, index=False)))
    if loaded.study.report.csv:
        attempt(POINTS_CSV, lambda: atomic_write(d / POINTS_CSV, lambda tmp: pts.to_csv(tmp, index=False)))
    summary["status"] = status
    summary["folder"] = str(d)
    run.outputs = {"rows": rows, "points": pts, "summary": summary}
    fig_path = d / f"{loaded.name}.png"
    summary["figure"] = None
    if figures and loaded.study.report.figure and len(rows) and "statistics_error" not in summary:
        if worker is not None and stats.has_figure(loaded):

            tmp = temporary_name(fig_path)
            worker.submit_job(tmp, "mbsrail.studies.figures:render_study_figure", figure_data(loaded, pts, summary))
            run.pending = (tmp, fig_path, errors)
            return summary

        try:
            summary["figure"] = str(study_figure(fig_path, loaded, pts, summary) or "") or None
        except Exception as exc:  # noqa: BLE001 - the tables are what matters
            summary["figure_error"] = f"{type(exc).__name__}: {exc}"
    _write_summary_and_meta(run, status, errors)
    return summary


def complete(run: StudyRun, status: str) -> None:
    """The end of a study whose figure a worker drew (:func:`finalise`): its PNG put in place
    (the worker is waited for already), then summary.json and study.json, then the lock released."""
    pending, run.pending = run.pending, None
    if pending is None:
        return
    tmp, fig_path, errors = pending
    summary = run.outputs["summary"]
    if tmp.is_file():
        try:
            os.replace(tmp, fig_path)
            summary["figure"] = str(fig_path)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            summary["figure_error"] = f"{type(exc).__name__}: {exc}"
    else:
        summary["figure_error"] = "the figure could not be drawn (see the messages above)"
    _write_summary_and_meta(run, status, errors)


def _write_summary_and_meta(run: StudyRun, status: str, errors: list[str]) -> None:
    loaded, d = run.loaded, run.out_dir
    summary = run.outputs["summary"]

    def attempt(what: str, fn) -> None:
        _attempt(errors, what, fn)

    report: dict[str, str] = {}
    attempt(REPORT, lambda: write_report(d, summary, report, "study"))
    if report:
        summary["report"] = report["report"]
    if errors:
        summary["write_errors"] = list(errors)
    attempt(SUMMARY, lambda: atomic_write_text(d / SUMMARY, json.dumps(json_safe(summary), indent=2)))

    def write_meta() -> None:
        try:
            meta = json.loads((d / META).read_text())
        except (OSError, ValueError):
            meta = {"study": loaded.name}
        meta["status"] = status
        meta["runs_done"] = int(len(run.outputs["rows"]))
        if errors:
            meta["write_errors"] = errors
        atomic_write_text(d / META, json.dumps(meta, indent=2, default=str))

    attempt(META, write_meta)
    release_run_dir(d, remove_lock=not errors)
    for e in errors:
        print(f"warning: study {loaded.name}: {e}", file=sys.stderr)
