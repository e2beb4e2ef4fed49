"""The Dask cluster of a study: a LocalCluster on 127.0.0.1 (one worker per core, workers that
ignore Ctrl-C) or an existing scheduler, and a quick, quiet shutdown."""
from __future__ import annotations

import logging
import multiprocessing
import os
import warnings

QUIET_WORKER = "mbsrail.runs._quiet_worker"


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def start_client(scheduler: str | None, workers: int | None, timeout_s: float = 10.0):
    """(client, cluster or None). A LocalCluster has one single-threaded worker process per core,
    everything bound to 127.0.0.1 and no dashboard."""
    import dask  # lazy: dask 280 ms at import (tools/import_costs.py)
    from distributed import Client, LocalCluster  # lazy: distributed 1.1 s at import (tools/import_costs.py)

    dask.config.set({"distributed.worker.daemon": False, "distributed.admin.tick.limit": "30s",
                     "distributed.scheduler.allowed-failures": 3})
    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{timeout_s}s")
        except (OSError, TimeoutError) as exc:
            raise ConnectionError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        return client, None
    n = workers or default_workers()
    # Ctrl-C in a terminal signals the whole process group: each worker process ignores SIGINT
    # from its start (a preload module, so restarted workers too), only this process acts on it
    # and shuts the cluster down (issue 9: the workers printed KeyboardInterrupt tracebacks)
    preload = list(dask.config.get("distributed.worker.preload", []) or [])
    if QUIET_WORKER not in preload:
        dask.config.set({"distributed.worker.preload": [*preload, QUIET_WORKER]})

    with warnings.catch_warnings():  # "Port 8787 is already in use": no dashboard is served anyway
        warnings.filterwarnings("ignore", message=r"Port \d+ is already in use", category=UserWarning)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, scheduler_port=0, silence_logs=logging.CRITICAL)
    try:
        client = Client(cluster)
    except Exception:
        cluster.close()
        raise
    return client, cluster


def _end_workers(cluster) -> None:
    """Terminate this process's local worker processes (their nannies told not to restart them)."""

    for nanny in list(getattr(cluster, "workers", {}).values()):
        try:
            nanny.close_gracefully(reason="mbsrail-interrupted")  # no restart when its worker exits
        except Exception:  # noqa: BLE001
            pass
    procs = [p for p in multiprocessing.active_children() if p.name.startswith("Dask Worker")]
    for p in procs:
        try:
            p.terminate()
        except Exception:  # noqa: BLE001 - already gone
            pass
    for p in procs:
        try:
            p.join(1.0)
            if p.is_alive():
                p.kill()
                p.join(0.5)
        except Exception:  # noqa: BLE001
            pass


def stop_client(client, cluster, timeout: float = 5.0, interrupted: bool = False) -> None:
    """Close the client, then the local cluster. After an interrupt the local workers are
    terminated first (their runs are cancelled anyway): a worker inside a run would otherwise
    hold the close, and the interpreter's exit, until that run ends (issue 9: Ctrl-C took ~5 s
    and more for long runs). distributed's loggers are silenced meanwhile: connections closing
    under cancelled tasks are expected here, not errors to show."""
    names = ["distributed", "tornado", "asyncio"]
    saved = {n: logging.getLogger(n).level for n in names}
    for n in names:
        logging.getLogger(n).setLevel(logging.CRITICAL + 1)
    try:
        if interrupted and cluster is not None:
            _end_workers(cluster)
        for obj in (client, cluster):
            if obj is None:
                continue
            try:
                obj.close(timeout=timeout)
            except BaseException:  # noqa: BLE001 - shutting down anyway (a second Ctrl-C included)
                pass
        if cluster is not None and str(getattr(cluster, "status", "")) != "Status.closed":
            _end_workers(cluster)
            # not re-done at exit: distributed's atexit hook would wait 10 s for the cut close
            cluster.shutdown_on_close = False
    finally:
        for n, level in saved.items():
            logging.getLogger(n).setLevel(level)
