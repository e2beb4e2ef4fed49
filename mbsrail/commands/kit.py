"""The kit every command is built from.

- :func:`parser`: the scene positional, ``--set``, ``--out``, ``--overwrite``, ``--quiet`` and
  (``scheduler=True``) ``--scheduler``/``--workers``, with the defaults and an example in ``--help``;
- :func:`execute`: runs a command's body and maps the error hierarchy of :mod:`mbsrail.errors`
  to the exit code, in this one place (0 done, 2 invalid input, 3 failed, 130 interrupted), with
  one message on stderr and no traceback; a reader that closes the output early
  (``mbsrail examples | head -1``) ends the command quietly with 141, as SIGPIPE ends other tools;
- :class:`StopFlag`: Ctrl-C and SIGTERM set a flag the work polls; inside
  :meth:`StopFlag.interruptible` (a blocking call that cannot poll: a Dask wait, one long
  simulation) the signal raises at once; a second Ctrl-C always does;
- :func:`refuse_work`: an estimate of the work checked up front, refused naming the option;
- :func:`progress`: the progress bar (tqdm on stderr, off with ``--quiet``);
- :func:`console`: the rich console of the tables.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import select
import signal
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from mbsrail.commands.folder import OutputFolder
from mbsrail.core.version import __version__
from mbsrail.errors import EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK, InputError, Interrupted, MbsrailError, RunFailed

__all__ = ["EXIT_OK", "EXIT_INPUT", "EXIT_FAILED", "EXIT_INTERRUPTED", "EXIT_BROKEN_PIPE", "InputError", "Interrupted",
           "RunFailed", "StopFlag", "Work", "execute", "parser", "progress", "refuse_work", "exit_code", "message_of"]

EXIT_CODES_TEXT = "exit codes: 0 done, 2 invalid input, 3 failed, 130 interrupted (what was computed is kept)"
# the reader of stdout went away (a closed pipe): 128 + SIGPIPE, what the shell reports for a tool
# that SIGPIPE ends (`yes | head -1`), so `set -o pipefail` sees mbsrail as it sees coreutils. Not
# 0: the output was not all delivered; not 3: the command did not fail, its reader stopped
EXIT_BROKEN_PIPE = 128 + 13


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults shown after each help text (unless the text states its default itself)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS) or action.default == []:
            return text
        return super()._get_help_string(action) or text


def parser(prog: str, description: str, example: str, *, scene: str | None = "scene file (YAML), e.g. scenes/ref.yaml",
           overrides: str | None = "override a scene key (repeatable), e.g. --set track.speed_kmh=160",
           out: str | None = None, overwrite: bool = True, quiet: str | None = "no progress bar and no tables",
           scheduler: bool = False) -> argparse.ArgumentParser:
    """A command's parser with the common options; ``None`` leaves an option out."""
    p = argparse.ArgumentParser(prog=prog, description=description, formatter_class=_Formatter,
                                epilog=f"example:\n  {prog} {example}\n\n{EXIT_CODES_TEXT}")
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    if scene is not None:
        p.add_argument("scene", help=scene)
    if overrides is not None:
        p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help=overrides)
    if out is not None:
        p.add_argument("--out", type=Path, default=None, help=out)
        if overwrite:
            p.add_argument("--overwrite", action="store_true",
                           help="--out holds earlier output: delete those files first (else it is refused)")
    if quiet is not None:
        p.add_argument("--quiet", action="store_true", help=quiet)
    if scheduler:
        p.add_argument("--scheduler", metavar="tcp://HOST:PORT", default=None,
                       help="use this running Dask cluster (default: a local one)")
        p.add_argument("--workers", type=_positive_int("--workers"), default=None,
                       help="local worker processes (default: one per core)")
    return p


def _version() -> str:
    return __version__


def _positive_int(option: str) -> Callable[[str], int]:
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
        return v

    conv.__name__ = option
    return conv


# --------------------------------------------------------------------------------------------
# exit codes


def exit_code(exc: BaseException) -> int:
    """The exit code of an exception: the hierarchy's own, 130 for Ctrl-C, 3 for the rest."""
    if isinstance(exc, KeyboardInterrupt):
        return EXIT_INTERRUPTED
    if isinstance(exc, MbsrailError):
        return exc.exit_code
    return EXIT_FAILED


def message_of(exc: BaseException) -> str:
    if isinstance(exc, (KeyboardInterrupt, Interrupted)):
        return f"interrupted{': ' + str(exc) if str(exc) else ''}"
    if isinstance(exc, MbsrailError):
        return f"error: {exc}"
    if isinstance(exc, OSError):
        where = f" ({exc.filename})" if exc.filename else ""
        return f"error: could not write or read a file{where}: {exc.strerror or exc}"
    if isinstance(exc, MemoryError):
        return "error: out of memory; reduce the size of the work (see --help)"
    text = str(exc)
    return f"error: unexpected {type(exc).__name__}: {text[:300]}{'...' if len(text) > 300 else ''}"


class Work:
    """What a command's body gets from :func:`execute`: the signal flag, and the output folder
    and summary it fills. After an interruption or a failure the summary written so far goes to
    ``summary.json`` with that status (what was computed is kept); after invalid input or an
    error writing, the folder is abandoned (no summary.json: incomplete; removed if it was new)."""

    def __init__(self, command: str, stop: StopFlag) -> None:
        self.command, self.stop = command, stop
        self.folder: OutputFolder | None = None
        self.summary: dict[str, Any] = {}

    def open(self, out: Path | None, default_name: str, writes: tuple[str, ...] = (), overwrite: bool = False,
             root: Path | str = "logs") -> OutputFolder:
        self.folder = OutputFolder(out, default_name, self.command, writes, overwrite, root)
        return self.folder

    def finish(self, status: str = "done", message: str = "") -> Path:
        assert self.folder is not None
        self.summary.update(status=status, message=message)
        return self.folder.finish(self.summary)

    def _end(self, exc: BaseException) -> None:
        f = self.folder
        if f is None or f.finished:
            return
        keep = isinstance(exc, (KeyboardInterrupt, Interrupted)) or (
            isinstance(exc, MbsrailError) and not isinstance(exc, InputError))
        if keep and not isinstance(exc, OSError):
            status = "interrupted" if exit_code(exc) == EXIT_INTERRUPTED else "failed"
            try:
                self.finish(status, str(exc) or status)
                print(f"what was computed is in {f.path}", file=sys.stderr)
                return
            except OSError:
                pass
        f.abandon()


def execute(command: str, body: Callable[[Work], int]) -> int:
    """Run ``body(work)`` with the signal flag installed; an exception becomes its exit code and
    one line on stderr, after the folder is finished or abandoned (:class:`Work`)."""
    stop = StopFlag()
    work = Work(command, stop)
    try:
        code = body(work)
        if work.folder is not None and not work.folder.finished:  # the body returned early
            work.folder.abandon()
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's last flush
        return code
    except BaseException as exc:  # noqa: BLE001 - the one place that maps errors to exit codes
        if isinstance(exc, SystemExit):
            raise
        if isinstance(exc, BrokenPipeError) and _widowed_std_streams():
            # the reader left: what was computed is kept, as for a signal (SIGPIPE), and nothing more is said
            with contextlib.suppress(BaseException):
                work._end(Interrupted("the reader of the output closed it (broken pipe)"))
            return EXIT_BROKEN_PIPE
        try:
            work._end(exc)
        except KeyboardInterrupt:  # a second Ctrl-C while keeping what was computed
            pass
        print(message_of(exc), file=sys.stderr)
        return exit_code(exc)
    finally:
        stop.restore()


def _widowed_std_streams() -> bool:
    """Point stdout and stderr, where they are pipes whose reader has closed them, at the null
    device (the standard way, Python's docs on SIGPIPE: the interpreter's last flush of the
    buffered text then goes nowhere instead of raising again); whether either was one (a
    BrokenPipeError from a socket is the command's own failure)."""
    widowed = False
    for stream in (sys.stdout, sys.stderr):
        try:
            fd = stream.fileno()
            if not _pipe_widowed(fd):
                continue
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, fd)
            os.close(null)
            widowed = True
        except (AttributeError, ValueError, OSError):  # no file descriptor (a test's capture): not a pipe
            continue
    return widowed


def _pipe_widowed(fd: int) -> bool:
    """The write end of a pipe (or socket) whose reader has gone: poll reports POLLERR for it."""

    if not hasattr(select, "poll"):  # no poll (Windows): a broken pipe on a std stream is taken as one
        return True
    p = select.poll()
    p.register(fd, select.POLLOUT)
    return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in p.poll(0))


# --------------------------------------------------------------------------------------------
# signals

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopFlag:
    """Ctrl-C and SIGTERM set a flag that the work polls (``stop()``) between steps, so an
    interruption never lands inside a file being written; :meth:`check` turns it into
    :class:`Interrupted`. Inside :meth:`interruptible` the signal raises KeyboardInterrupt at
    once. A second Ctrl-C always interrupts at once."""

    def __init__(self) -> None:
        self.caught = 0
        self.signum: int | None = None
        self._raise = 0
        self.saved: dict[int, Any] = {}
        for sig in _SIGNALS:
            try:
                self.saved[sig] = signal.signal(sig, self._note)
            except ValueError:  # not the main thread: the caller's handlers stay
                break

    def _note(self, signum, frame) -> None:  # noqa: ARG002
        self.caught += 1
        self.signum = signum
        if self._raise or (self.caught > 1 and signum == signal.SIGINT):
            raise KeyboardInterrupt

    def __call__(self) -> bool:
        return self.caught > 0

    @property
    def name(self) -> str:
        names = {int(signal.SIGINT): "Ctrl-C", int(signal.SIGTERM): "SIGTERM"}
        return names.get(self.signum or 0, "a signal")

    def check(self) -> None:
        if self.caught:
            raise Interrupted(f"{self.name} received")

    @contextlib.contextmanager
    def interruptible(self) -> Iterator[None]:
        self.check()
        self._raise += 1
        try:
            yield
        finally:
            self._raise -= 1

    def restore(self) -> None:
        for sig, handler in self.saved.items():
            if handler is not None:
                signal.signal(sig, handler)


# --------------------------------------------------------------------------------------------
# work and progress


def refuse_work(option: str, amount: float, limit: float, what: str, hint: str) -> None:
    """Raise :class:`InputError` naming ``option`` if ``amount`` (of ``what``) exceeds ``limit``."""
    if not amount <= limit:
        raise InputError(f"{option}: this asks for {amount:.3g} {what}; at most {limit:.3g} are accepted "
                         f"({hint})")


def console(**kwargs):
    """A rich Console (``kwargs`` as Console's) whose closed output pipe raises BrokenPipeError for
    :func:`execute` to end the command quietly, after what was computed is kept (rich's own
    handling exits at once with 1, leaving a half-written folder)."""
    from rich.console import Console  # 0.15 s to import (python -X importtime): for the tables only

    class _Console(Console):
        def on_broken_pipe(self) -> None:
            self.quiet = True
            raise BrokenPipeError("the reader of the output closed it")

    return _Console(**kwargs)


def progress(total: float, desc: str, unit: str = "it", quiet: bool = False):
    """A tqdm bar on stderr, closed by the caller; a silent one with ``quiet``."""
    from tqdm import tqdm  # lazy: tqdm 140 ms at import (tools/import_costs.py)

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False, disable=quiet, mininterval=0.5,
                dynamic_ncols=True)
