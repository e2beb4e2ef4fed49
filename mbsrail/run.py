"""``python -m mbsrail.run SCENE [--set key.path=value ...] [--out DIR] [--overwrite] [--live] [--quiet]``

The documented entry point of one run (also ``mbsrail run``): runs the scene and writes its run
folder under ``logs/``. Exit codes: 0 done, 2 invalid input, 3 the simulation failed (diverged or
derailed; everything computed up to then is written), 130 interrupted (Ctrl-C / SIGTERM; likewise
written). The command itself is :mod:`mbsrail.commands.run`.
"""
from __future__ import annotations

from mbsrail.commands.run import build_parser, main, print_table

__all__ = ["build_parser", "main", "print_table"]

if __name__ == "__main__":
    from mbsrail.core.process import exit_command

    exit_command(main())
