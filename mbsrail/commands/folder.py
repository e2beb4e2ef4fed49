"""A command's output folder: created, locked, owned, written atomically, ``summary.json`` last.

- locked: the ``.mbsrail.lock`` flock of :func:`mbsrail.outputs.run_folder.lock_run_dir`, held until the
  folder is finished (the lock file then removed) or abandoned (a second writer is refused with exit 2);
- owned: a folder that already holds a ``summary.json`` or one of the files this command writes
  (its own earlier output, a run's, another command's) is refused unless ``overwrite``, which
  deletes exactly those files and the ones its old ``summary.json`` lists, nothing else;
- atomic: every file goes to ``.tmp-<pid>-<name>`` and is renamed into place
  (:func:`mbsrail.outputs.run_folder.atomic_write`); ``summary.json``, naming the command and its files,
  comes last, so a folder with a ``summary.json`` holds only complete files.
A folder this command created and wrote nothing into is removed when it is abandoned.
"""
from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from mbsrail.errors import InputError
from mbsrail.outputs.run_folder import (
    LOCK_NAME,
    RUN_FILES,
    SUMMARY,
    atomic_write,
    json_safe,
    lock_run_dir,
    new_run_dir,
    release_run_dir,
    sync_dir,
    write_report,
)


class OutputFolder:
    """The output folder of one command (``command`` is recorded in its summary)."""

    def __init__(self, out: Path | None, default_name: str, command: str, writes: Iterable[str] = (),
                 overwrite: bool = False, root: Path | str = "logs", resuming: bool = False) -> None:
        """``resuming``: the folder is this command's own earlier output, to be continued (the
        caller checked it): locked, not claimed."""
        self.command = command
        self.files: dict[str, str] = {}
        self.created = False
        self.finished = False
        if out is None:
            try:
                self.path = new_run_dir(default_name, root)
            except OSError as exc:
                raise InputError(f"cannot create an output folder under '{root}': {exc.strerror or exc}") from None
            self.created = True
        else:
            self.path = Path(out)
            if self.path.exists() and not self.path.is_dir():
                raise InputError(f"--out {self.path}: exists and is not a folder; give a folder (it is created if missing)")
            self.created = not self.path.exists()
            try:
                self.path.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise InputError(f"--out {self.path}: cannot create the folder: {exc.strerror or exc}") from None
        lock_run_dir(self.path)
        try:
            if not resuming:
                self._claim(set(writes), overwrite)
        except BaseException:
            self.abandon()
            raise

    def _claim(self, writes: set[str], overwrite: bool) -> None:
        d = self.path
        old = d / SUMMARY
        listed: set[str] = set()
        if old.is_file():
            try:
                files = json.loads(old.read_text()).get("files", {})
                listed = {v for v in files.values() if isinstance(v, str) and "/" not in v} if isinstance(files, dict) else set()
            except (OSError, ValueError, AttributeError):
                listed = set()
        theirs = sorted(e.name for e in d.iterdir()
                        if e.name in writes | listed | set(RUN_FILES) | {SUMMARY} and e.name != LOCK_NAME)
        if not theirs:
            return
        blocked = [n for n in theirs if (d / n).is_dir() and not (d / n).is_symlink()]
        if blocked:
            raise InputError(f"--out {d}: '{blocked[0]}' there is a directory, where the command writes a file; "
                             f"remove it or choose another folder")
        if not overwrite:
            owner = _owner(old)
            raise InputError(f"--out {d}: holds {owner} ({', '.join(theirs[:6])}{' ...' if len(theirs) > 6 else ''}); "
                             f"pass --overwrite to replace it, or choose another folder")
        for name in theirs:
            try:
                (d / name).unlink()
            except OSError as exc:
                raise InputError(f"--out {d}: --overwrite could not delete {name}: {exc.strerror or exc}") from None

    def file(self, name: str) -> Path:
        return self.path / name

    def write(self, name: str, write: Callable[[Path], Any], key: str | None = None) -> Path:
        """``write(tmp_path)`` then rename to ``name``; recorded under ``key`` in summary.json."""
        path = atomic_write(self.path / name, write)
        self.files[key or name] = name
        return path

    def write_text(self, name: str, text: str, key: str | None = None) -> Path:
        return self.write(name, lambda tmp: tmp.write_text(text), key)

    def write_json(self, name: str, data: Any, key: str | None = None) -> Path:
        return self.write_text(name, json.dumps(json_safe(data), indent=2, default=str), key)

    def finish(self, summary: dict) -> Path:
        """report.html, summary.json last (with the command and the files), then the lock released
        and its file removed."""
        try:
            write_report(self.path, {**summary, "command": self.command}, self.files, self.command)
            path = atomic_write(self.path / SUMMARY, lambda tmp: tmp.write_text(json.dumps(
                json_safe({**summary, "command": self.command, "files": dict(self.files)}), indent=2, default=str)))
            sync_dir(self.path)
            self.finished = True
            return path
        finally:
            release_run_dir(self.path, remove_lock=self.finished)

    def close(self) -> None:
        """The command wrote its summary.json itself (last): release the lock, remove its file."""
        self.finished = True
        release_run_dir(self.path, remove_lock=True)

    def abandon(self) -> None:
        """Release the lock; remove this process's temporary files, and the folder itself if this
        command created it and nothing is in it but the lock."""
        prefix = f".tmp-{os.getpid()}-"
        try:
            for e in self.path.iterdir():
                if e.name.startswith(prefix):
                    e.unlink(missing_ok=True)
        except OSError:
            pass
        empty = self.created and not self.files
        release_run_dir(self.path, remove_lock=empty)  # removed while locked (lock_run_dir's check)
        if empty:
            try:
                self.path.rmdir()
            except OSError:
                pass


def _owner(summary: Path) -> str:
    try:
        cmd = json.loads(summary.read_text()).get("command")
    except (OSError, ValueError, AttributeError):
        cmd = None
    if summary.is_file():
        return f"the output of 'mbsrail {cmd}'" if isinstance(cmd, str) else "the output of an earlier run"
    return "another command's files"
