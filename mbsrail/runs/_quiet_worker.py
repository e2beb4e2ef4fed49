"""Dask worker preload of the local study cluster: the worker process ignores SIGINT.

A Ctrl-C in a terminal goes to the whole foreground process group; the study process handles
it (cancels the tasks, closes the cluster, writes what finished). Workers acting on it too
only printed KeyboardInterrupt tracebacks (issue 9). SIGTERM is left alone: the nanny uses it
to stop a worker that does not close in time.
"""
from __future__ import annotations

import signal
import threading


def dask_setup(worker) -> None:  # noqa: ARG001 - the preload hook's signature
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
