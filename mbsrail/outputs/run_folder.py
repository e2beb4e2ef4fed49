"""The run folder: summary.json, timeseries.parquet, scene.yaml (fully resolved), figure PNG.

Crash and concurrency safety (issue 9):
- :func:`open_run_dir` takes an exclusive ``flock`` on ``<run>/.mbsrail.lock`` for the whole
  run: a second writer of the same folder is refused (exit 2) instead of interleaving its files
  with the first. A folder holding another run's files is refused too, unless ``overwrite``,
  which deletes exactly those files (never anything else). A folder finished cleanly keeps no
  lock file (:func:`release_run_dir`).
- every file is written to ``.tmp-<pid>-<name>`` in the folder, fsynced and renamed into place,
  and ``summary.json`` comes last: a folder with a ``summary.json`` holds only complete files.
  The MCAP log is written as ``run.mcap.partial`` and renamed at close (:mod:`.sinks`), so a
  killed run leaves ``run.mcap.partial`` for ``mbsrail replay`` to salvage, never a ``run.mcap``
  that looks finished.
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import math
import os
import re
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mbsrail.core.channels import unit_of
from mbsrail.core.results import RunResult
from mbsrail.errors import InputError
from mbsrail.outputs.plots import floor_figure
from mbsrail.recording.html_report import page_for_folder
from mbsrail.scene.schema import Scene, dump_scene, provenance

TIMESERIES = "timeseries.parquet"
SUMMARY, SCENE_FILE, FIGURE = "summary.json", "scene.yaml", "floor_acceleration.png"
REPORT = "report.html"
MCAP_FINAL, MCAP_PARTIAL = "run.mcap", "run.mcap.partial"
LOCK_NAME = ".mbsrail.lock"
RUN_FILES = (SUMMARY, TIMESERIES, SCENE_FILE, FIGURE, MCAP_FINAL, MCAP_PARTIAL, REPORT)
_TMP = re.compile(r"^\.tmp-\d+-(?P<name>.+)$")


class RunFolderError(InputError):
    """The run folder cannot be used (locked, holds another run, not a folder): exit code 2."""


def new_run_dir(name: str, root: Path | str = "logs") -> Path:
    """A new folder ``<root>/<name>-<UTC timestamp>`` (suffixed -2, -3 ... if it exists)."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name) or "run"
    base = Path(root) / f"{safe}-{stamp}"
    path, n = base, 1
    while True:
        try:
            path.mkdir(parents=True)
            return path
        except FileExistsError:
            n += 1
            path = base.with_name(f"{base.name}-{n}")


# --------------------------------------------------------------------------------------------
# the folder lock


_LOCKS: dict[str, int] = {}  # resolved folder -> fd holding its flock (released by release_run_dir / exit)


def _is_run_file(name: str) -> bool:
    m = _TMP.match(name)
    return name in RUN_FILES or (m is not None and m["name"] in RUN_FILES)


def lock_run_dir(d: Path, option: str = "--out") -> None:
    """Exclusive, non-blocking flock on ``d/.mbsrail.lock``, held until :func:`release_run_dir`
    or the process ends (the kernel drops it even after SIGKILL: no stale locks). ``option``:
    how the messages name the folder (the command's ``--out``, the API's ``run_dir``).

    A writer that finishes removes the lock file while it still holds it; one that opened the
    file before and locks it after that finds it no longer at the path (another inode, or none)
    and locks the path's file instead, so two writers never hold two different files' locks."""

    key = str(d.resolve())
    release_run_dir(d)  # this process re-using a folder it wrote before (in-process callers)
    path = d / LOCK_NAME
    for _attempt in range(100):  # another attempt only when a writer finished in between
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise RunFolderError(f"{option} {d}: cannot create the lock file {LOCK_NAME} there: "
                                 f"{exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            try:
                holder = os.read(fd, 32).decode(errors="replace").strip()
            except OSError:
                holder = ""
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                who = f" (pid {holder})" if holder.isdigit() else ""
                raise RunFolderError(f"{option} {d}: another mbsrail run{who} is writing to this folder; "
                                     f"wait for it to finish or choose another folder") from None
            raise RunFolderError(f"{option} {d}: cannot lock the folder: {exc.strerror or exc}") from None
        if _is_at(fd, path):
            break
        os.close(fd)  # the lock of a file its writer removed when it finished
    else:
        raise RunFolderError(f"{option} {d}: cannot lock the folder: its lock file keeps being replaced")
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    _LOCKS[key] = fd


def _is_at(fd: int, path: Path) -> bool:
    """Whether the open file ``fd`` is the file at ``path``."""
    try:
        st = os.stat(path)
    except OSError:
        return False
    own = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (own.st_dev, own.st_ino)


def release_run_dir(d: Path, remove_lock: bool = False) -> None:
    """Release this process's lock on ``d``. ``remove_lock``: the folder is finished, so its lock
    file goes too, removed before the lock is released (safe with :func:`lock_run_dir`'s check)."""
    fd = _LOCKS.pop(str(Path(d).resolve()), None)
    if fd is not None:
        if remove_lock and _is_at(fd, Path(d) / LOCK_NAME):
            with contextlib.suppress(OSError):
                os.unlink(Path(d) / LOCK_NAME)
        try:
            os.close(fd)
        except OSError:
            pass


def open_run_dir(out: Path | None, name: str, overwrite: bool = False, root: Path | str = "logs",
                 option: str = "--out", overwrite_option: str = "--overwrite") -> Path:
    """The run folder, created and locked: ``out`` or a new ``<root>/<name>-<time>``. Raises
    :class:`RunFolderError` if another process writes to it, if it holds another run's files
    (unless ``overwrite``: those files are deleted), or if one of the run's file names is taken
    by a directory."""
    if out is None:
        try:
            d = new_run_dir(name, root)
        except OSError as exc:
            raise RunFolderError(f"cannot create a run folder under '{root}': {exc.strerror or exc}") from None
    else:
        d = Path(out)
        if d.exists() and not d.is_dir():
            raise RunFolderError(f"{option} {d}: exists and is not a folder; give a folder (it is created if missing)")
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunFolderError(f"{option} {d}: cannot create the run folder: {exc.strerror or exc}") from None
    lock_run_dir(d, option)
    try:
        ours = sorted(e for e in d.iterdir() if _is_run_file(e.name))
        dirs = [e.name for e in ours if e.is_dir() and not e.is_symlink()]
        if dirs:
            raise RunFolderError(f"{option} {d}: '{dirs[0]}' there is a directory, where the run writes a file; "
                                 f"remove it or choose another folder")
        if ours and not overwrite:
            raise RunFolderError(f"{option} {d}: holds another run ({', '.join(e.name for e in ours)}); "
                                 f"pass {overwrite_option} to replace it, or choose another folder")
        for e in ours:  # --overwrite: only the files a run writes, nothing else of the folder
            try:
                e.unlink()
            except OSError as exc:
                raise RunFolderError(f"{option} {d}: {overwrite_option} could not delete {e.name}: "
                                     f"{exc.strerror or exc}") from None
    except BaseException:
        release_run_dir(d)
        raise
    return d


# --------------------------------------------------------------------------------------------
# atomic files


def atomic_write(path: Path, write: Callable[[Path], object]) -> Path:
    """``write(tmp)`` to ``.tmp-<pid>-<name>`` beside ``path``, fsync, rename over ``path``. On
    any error the temporary file is removed and ``path`` is untouched."""
    path = Path(path)
    tmp = path.with_name(f".tmp-{os.getpid()}-{path.name}")
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    return path


def atomic_write_text(path: Path, text: str) -> Path:
    return atomic_write(path, lambda tmp: tmp.write_text(text))


def sync_dir(d: Path) -> None:
    """Make the renames durable (best effort: not every file system supports it)."""
    try:
        fd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass


def json_safe(obj):
    """JSON-safe copy: numpy scalars to Python, NaN/inf to null, keys to strings."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.generic):  # numpy ints, bools, strings
        return obj.item()
    return obj


def _float_column(v) -> pa.Array:
    """A float64 column from the array's buffer: the same column as ``pa.array(v)``, without the
    pandas import (0.14 s) that ``pa.array`` and ``pa.table`` trigger to check for pandas types."""
    a = np.ascontiguousarray(v, dtype=np.float64)
    return pa.Array.from_buffers(pa.float64(), a.size, [None, pa.py_buffer(a)])


def write_timeseries(path: Path, scene: Scene, result: RunResult) -> None:
    cols = {"t": result.t}
    cols.update(result.channels)
    schema_meta = {"mbsrail": json.dumps({**provenance(scene), "units": {k: unit_of(k) for k in result.channels}})}
    table = pa.Table.from_arrays([_float_column(v) for v in cols.values()], names=list(cols))
    table = table.replace_schema_metadata(schema_meta)
    pq.write_table(table, path, compression="zstd")


def read_timeseries(path: Path | str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    table = pq.read_table(path)
    data = {name: table.column(name).to_numpy() for name in table.column_names}
    return data.pop("t"), data


def _summary_dict(summary) -> dict:
    return summary.to_dict() if hasattr(summary, "to_dict") else dict(summary)


def write_report(folder: Path, summary: dict, files: dict[str, str], kind: str) -> None:
    """report.html (issue 20): the folder's summary, figures, warnings, scene and provenance as one
    self-contained page, written atomically like every other file and recorded in ``files`` under
    ``report``; the caller writes summary.json next, so the page never stands without it."""
    folder = Path(folder)
    files["report"] = REPORT
    log = files.get("log")
    replay = f"mbsrail replay {folder / log}" if isinstance(log, str) else None
    page = page_for_folder(folder, json_safe({**summary, "files": files}), kind=kind, replay=replay)
    atomic_write_text(folder / REPORT, page)


def write_summary(run_dir: Path, summary, files: dict[str, str] | None = None, kind: str = "run") -> Path:
    """report.html, then summary.json, atomically, with the list of files this run wrote (default:
    those of the summary.json already there)."""
    path = Path(run_dir) / SUMMARY
    d = _summary_dict(summary)
    if files is None:
        old = json.loads(path.read_text()) if path.is_file() else {}
        files = old.get("files", {})
    files = dict(files)
    write_report(Path(run_dir), d, files, kind)
    d["files"] = files
    atomic_write_text(path, json.dumps(json_safe(d), indent=2))
    return path


def temporary_name(path: Path) -> Path:
    """The name a file is drawn under before it is put in place (beside it, this process's)."""
    return path.with_name(f".tmp-{os.getpid()}-{path.name}")


class PendingRun:
    """What :func:`write_run` leaves for :func:`finish_run`: the summary and file list still to
    write, and the figure still being drawn in the background."""

    def __init__(self, run_dir: Path, summary: dict, files: dict[str, str], figure) -> None:
        self.run_dir, self.summary, self.files, self.figure = run_dir, summary, files, figure


def write_run(run_dir: Path, scene: Scene, result: RunResult, summary, figure=None, on_file=None,
              release: bool = True) -> dict[str, Path]:
    """Write everything about a finished (or failed, or interrupted) run, each file atomically,
    ``summary.json`` last, then (``release``) release the folder's lock. Returns the paths.

    ``figure``: a :class:`~mbsrail.outputs.plots.FigureWorker`; it gets the figure first and draws it into a
    temporary file while the rest is written. Then ``release`` must be False: :func:`finish_run`
    waits for the figure, puts it in place and writes ``summary.json``, so a folder with a
    ``summary.json`` holds only complete files, never a temporary one. Without a worker the figure
    is drawn here. ``on_file(name)`` is called before each file (the interruption stress test).
    An OSError (disk full ...) propagates after the temporary file is removed: no summary.json."""
    note = on_file or (lambda name: None)
    finished = False  # summary.json written: the lock file goes with the lock
    run_dir.mkdir(parents=True, exist_ok=True)
    sd = _summary_dict(summary)
    _PENDING.pop(str(run_dir.resolve()), None)
    try:
        paths = {"scene": run_dir / SCENE_FILE, "timeseries": run_dir / TIMESERIES, "summary": run_dir / SUMMARY}
        warnings = list(sd.get("warnings", []))
        drawing = None
        if scene.output.figure and result.t.size > 1:
            note(FIGURE)
            if figure is not None:
                figure.submit(temporary_name(run_dir / FIGURE), scene, result, sd)
                drawing = figure
            else:

                try:
                    atomic_write(run_dir / FIGURE, lambda tmp: floor_figure(tmp, scene, result, sd))
                    paths["figure"] = run_dir / FIGURE
                except OSError:
                    raise
                except Exception as exc:  # noqa: BLE001 - the figure must not cost the run its summary
                    warnings.append(f"figure not written: {type(exc).__name__}: {exc}")
        note(SCENE_FILE)
        atomic_write_text(paths["scene"], dump_scene(scene))
        note(TIMESERIES)
        atomic_write(paths["timeseries"], lambda tmp: write_timeseries(tmp, scene, result))
        files = {k: p.name for k, p in paths.items()}
        # open_run_dir cleared the folder's run files: a log present now is this run's
        if (run_dir / MCAP_FINAL).is_file():
            files["log"] = MCAP_FINAL
        elif (run_dir / MCAP_PARTIAL).is_file():
            files["log_partial"] = MCAP_PARTIAL  # the log writer failed: salvageable by replay
        sd = dict(sd, warnings=warnings)
        if drawing is not None:  # summary.json once the figure is in place (finish_run)
            _PENDING[str(run_dir.resolve())] = PendingRun(run_dir, sd, files, drawing)
        else:
            note(SUMMARY)
            write_summary(run_dir, sd, files)
            sync_dir(run_dir)
        finished = drawing is None
    finally:
        if release:
            release_run_dir(run_dir, remove_lock=finished)
    return paths


_PENDING: dict[str, PendingRun] = {}


def finish_run(run_dir: Path, figure=None, finalize=None, discard: bool = False, on_file=None) -> None:
    """The end of a run folder: wait for the figure worker and put its PNG in place, write
    summary.json last, release the lock. ``finalize(summary_dict) -> summary_dict`` is applied
    right before summary.json is written (the run command records there an interruption that
    came while writing). ``discard``: the folder could not be written; end the worker and remove
    its temporary file."""
    pending = _PENDING.pop(str(Path(run_dir).resolve()), None)
    finished = False  # summary.json written: the lock file goes with the lock
    try:
        if discard:
            if figure is not None:
                figure.stop()
                temporary_name(run_dir / FIGURE).unlink(missing_ok=True)
            return
        if figure is not None and not figure.submitted:
            figure.stop()
        if pending is None:  # summary.json is written already: only a new status to record
            if finalize is not None and (run_dir / SUMMARY).is_file():
                old = json.loads((run_dir / SUMMARY).read_text())
                new = finalize(dict(old))
                if new != old:
                    write_summary(run_dir, new)
                    sync_dir(run_dir)
            finished = (run_dir / SUMMARY).is_file()
            return
        files = dict(pending.files)
        sd = pending.summary
        tmp = pending.figure.wait()
        if tmp is not None and Path(tmp).is_file():
            try:
                fd = os.open(tmp, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
                os.replace(tmp, run_dir / FIGURE)
            except OSError:
                Path(tmp).unlink(missing_ok=True)
                raise
            files["figure"] = FIGURE
        else:
            sd = dict(sd, warnings=[*sd.get("warnings", []), "figure not written: the drawing process failed"])
        (on_file or (lambda name: None))(SUMMARY)
        write_summary(run_dir, finalize(sd) if finalize is not None else sd, files)
        sync_dir(run_dir)
        finished = True
    finally:
        release_run_dir(run_dir, remove_lock=finished)
