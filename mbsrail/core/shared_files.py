"""Files that several writers may write at once, unlocked: caches (the contact-geometry tables,
the executed notebooks of the docs). Run folders are locked and use
:func:`mbsrail.outputs.run_folder.atomic_write` instead.
"""
from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def replace_shared(path: Path, write: Callable[[Path], object]) -> Path:
    """``write(tmp)`` to a temporary file of this writer's own beside ``path`` (a unique name, not
    one per process: threads write too), then rename it over ``path``. Two writers of the same
    file at once each write theirs whole and the last rename wins; with one shared temporary name
    the second rename found no file. The temporary file never outlives the call."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
