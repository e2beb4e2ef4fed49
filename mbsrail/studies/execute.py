"""Running studies on Dask: the cluster, batching, the append-only results journal and resume.

Every (point, realisation) is one run; runs are grouped into tasks (``batch``) so that Dask's
per-task cost (~3 ms here) stays small against the work of a task. Each finished task's rows are
appended at once to ``results.jsonl`` (the journal, exact floats; flushed and fsynced) and to
``results.csv``; ``results.parquet`` and a sorted CSV are rewritten at the end and on interrupt.
``--resume`` re-reads the journal (the latest row of each run counts) and submits only the runs
it lacks or that failed (an exception or a lost worker, not invalid input nor a physical outcome
such as derailment), so an interrupted study loses no finished run and recomputes none. Worker
loss is handled by the scheduler, which re-runs the lost tasks elsewhere
(``distributed.scheduler.allowed-failures``); a task that still fails is recorded with its
error, never stopping the study, and is run again by ``--resume``.
"""
from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from mbsrail.runs.cluster import QUIET_WORKER, default_workers, start_client, stop_client  # noqa: F401
from mbsrail.studies import worker as W
from mbsrail.studies.batching import TARGET_TASK_S, TASKS_PER_WORKER, _item, make_batches  # noqa: F401

# the study machinery by responsibility; re-exported here, the one entry point of the studies
from mbsrail.studies.journal import (  # noqa: F401
    JOURNAL,
    POINTS_PQ,
    STABILITY_COLUMNS,
    Journal,
    StudyRun,
    columns,
    latest_study_dir,
    needs_run,
    prepare,
    repair_tail,
)
from mbsrail.studies.report import complete, finalise  # noqa: F401


def _preload_in_background() -> None:
    """Import the figure and statistics modules (matplotlib ~1.4 s) while the workers run, so
    that writing the results right after the last run does not wait for it."""

    def load():
        try:
            from mbsrail.studies import figures, stats  # noqa: F401
        except Exception:  # noqa: BLE001 - finalise imports them again and reports
            pass

    threading.Thread(target=load, name="mbsrail-preload", daemon=True).start()


@dataclass
class Execution:
    interrupted: bool = False
    wall_s: float = 0.0
    start_s: float = 0.0
    warmup: dict = field(default_factory=dict)
    n_workers: int = 0
    n_tasks: int = 0
    batch_sizes: list = field(default_factory=list)


def execute_runs(runs: list[StudyRun], client, batch: int | str = "auto", retries: int = 2,
                 progress: bool = True, on_rows: Callable[[StudyRun, list], None] | None = None,
                 on_study_done: Callable[[StudyRun], None] | None = None) -> Execution:
    """Submit every planned run of ``runs`` on ``client`` and journal rows as tasks finish;
    ``on_study_done(run)`` is called as soon as a study's last run is in (tables and figures are
    then written while the other studies still run). Returns with ``interrupted`` set on Ctrl-C
    (remaining tasks cancelled)."""
    from distributed import as_completed  # lazy: distributed 1.1 s at import (tools/import_costs.py)

    ex = Execution()
    t0 = time.perf_counter()
    _preload_in_background()
    warm = client.run(W.warmup)  # loads the numba code once per worker, outside every task
    ex.warmup = warm
    ex.n_workers = len(warm)
    timing = None
    if warm:
        timing = {"s_per_step": max(w["s_per_step"] for w in warm.values()),
                  "fixed_s": max(w["fixed_s"] for w in warm.values())}
    ex.start_s = time.perf_counter() - t0
    batches = make_batches(runs, max(ex.n_workers, 1), batch, timing)
    ex.n_tasks = len(batches)
    ex.batch_sizes = sorted({len(c) for _, c in batches})
    total = sum(len(r.loaded.tasks) for r in runs)
    initial = sum(r.done_before for r in runs)
    planned = {(si, t.task_id) for si, r in enumerate(runs) for t in r.todo}
    failed = sum(1 for si, r in enumerate(runs) for tid, row in r.journal.rows.items()
                 if row["status"] != "ok" and (si, tid) not in planned)
    bar = None
    if progress:
        from tqdm import tqdm  # lazy: tqdm 140 ms at import (tools/import_costs.py)

        names = ", ".join(r.loaded.name for r in runs)
        bar = tqdm(total=total, initial=initial, unit="run", file=sys.stderr, mininterval=0.3, dynamic_ncols=True,
                   desc=f"study {names[:40]}", bar_format="{desc}: {percentage:3.0f}%|{bar}| {n}/{total} runs"
                   " {postfix} [{elapsed}<{remaining}]")
        bar.set_postfix_str(f"failed {failed}")
    futures = {}
    left = {si: len(r.todo) for si, r in enumerate(runs)}
    try:
        for k, (si, chunk) in enumerate(batches):
            fut = client.submit(W.run_batch, chunk, key=f"mbsrail-study-{runs[si].loaded.name}-{k}-{os.getpid()}"
                                f"-{time.time_ns()}", pure=False, retries=retries)
            futures[fut] = (si, chunk)
        for fut in as_completed(list(futures)):
            si, chunk = futures.pop(fut)
            run = runs[si]
            if fut.status == "finished":
                rows = fut.result()
            else:
                try:
                    exc = fut.exception()
                    msg = f"{type(exc).__name__}: {exc}"
                except Exception as e:  # noqa: BLE001 - cancelled etc.
                    msg = f"task {fut.status}: {e}"
                rows = []
                for it in chunk:
                    row = W.empty_row(it)
                    row.update(status="failed", message=f"task failed on the cluster after retries: {msg}")
                    rows.append(row)
            run.journal.append(rows)
            if on_rows is not None:
                on_rows(run, rows)
            fut.release()
            if bar is not None:
                failed += sum(r["status"] != "ok" for r in rows)
                bar.set_postfix_str(f"failed {failed}", refresh=False)
                bar.update(len(rows))
            left[si] -= len(chunk)
            if left[si] == 0 and on_study_done is not None and futures:
                on_study_done(run)
    except KeyboardInterrupt:
        ex.interrupted = True
        try:
            client.cancel(list(futures), force=True)
        except Exception:  # noqa: BLE001
            pass
    finally:
        if bar is not None:
            bar.close()
    ex.wall_s = time.perf_counter() - t0
    return ex
