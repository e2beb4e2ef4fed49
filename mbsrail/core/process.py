"""How a command-line process ends.

The interpreter's last garbage collection walks every object still alive, numba's, llvmlite's
and pandas' graphs included: 0.1-0.2 s of every command, after its work is done (measured by
tools/bench_commands.py). :func:`gc.freeze` first moves them out of the collector's sight; the
atexit handlers and reference-count finalisation still run, so every sink and file (closed by the
commands themselves before they return) ends as before. Only a reference cycle that is still
alive at exit goes unfinalised, as the interpreter never promised otherwise.
"""
from __future__ import annotations

import gc
import sys
from typing import NoReturn


def prepare_exit() -> None:
    """Skip the final collection: call when the command has returned."""
    gc.freeze()


def exit_command(code: int) -> NoReturn:
    prepare_exit()
    sys.exit(code)
