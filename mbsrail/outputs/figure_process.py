"""The figure worker's process (:class:`mbsrail.outputs.plots.FigureWorker`), started with nothing
but the standard library: the run command starts it first thing, before its own imports.

Why first thing: a frequency-engine run has its results 0.9 s after it starts, when the worker,
started after the command's 0.3-0.4 s of imports, had not yet imported matplotlib (ready at 1.0 s),
so the run waited for the worker's start and then for a render without warm-up. Started at the
entry point, the worker is ready, and warmed up, by the time the results are (tools/bench_commands.py).
"""
from __future__ import annotations

import atexit
import os
import subprocess
import sys
from pathlib import Path

_early: subprocess.Popen | None = None  # started by start_early, not yet taken by launch


def launch(preload: tuple[str, ...] = (), warm_up: bool = True) -> subprocess.Popen:
    """A figure worker process (``python -m mbsrail.outputs.plots``) reading its jobs from stdin:
    the one :func:`start_early` started, if it has these arguments (the defaults) and is alive,
    else a new one."""
    global _early
    early, _early = _early, None
    if early is not None:
        if not preload and warm_up and early.poll() is None:
            return early
        end(early)
    root = str(Path(__file__).resolve().parent.parent.parent)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")])))
    env["MBSRAIL_FIGURE_WARM_UP"] = "1" if warm_up else "0"
    # its own session: a Ctrl-C at the terminal goes to the command, which decides
    return subprocess.Popen([sys.executable, "-m", "mbsrail.outputs.plots", *preload], stdin=subprocess.PIPE,
                            env=env, start_new_session=True)


def start_early() -> None:
    """Start the run command's worker now; the command's :class:`~mbsrail.outputs.plots.FigureWorker`
    takes it over. If nothing does (``--help``, an argument error), it is killed at the interpreter's
    exit, having spent no more than the command's own short life on its imports."""
    global _early
    if _early is None:
        _early = launch()


def end(proc: subprocess.Popen) -> None:
    """Kill a worker that has no job to do, and reap it."""
    if proc.poll() is None:
        proc.kill()
        proc.wait()
    try:
        if proc.stdin is not None:
            proc.stdin.close()
    except OSError:  # what it had not read yet: nobody reads it now
        pass


@atexit.register
def _end_untaken() -> None:
    if _early is not None:
        end(_early)
