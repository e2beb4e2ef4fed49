"""mbsrail: lateral dynamics and ride quality of railway vehicles (Dumitriu's 21-DOF model).

The public API (see the README's "Python API"): :func:`load_scene`, :func:`simulate` -> :class:`Run`,
:func:`linearize` -> :class:`LinearModel`, :func:`steady_curving` (quasi-static curving). Imported lazily,
so ``import mbsrail`` stays cheap.
"""
from __future__ import annotations

import hashlib
import importlib
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mbsrail.core.version import __version__


def _key_numba_cache() -> None:
    """Point numba's on-disk cache at a folder keyed by a hash of every source file of the package.

    numba checks a cached function only against its own source file, so a kernel that inlines a
    physics function changed since (another module) would load stale machine code: wrong numbers
    after a ``git pull``, silently. A user's own ``NUMBA_CACHE_DIR`` is respected."""
    if "NUMBA_CACHE_DIR" in os.environ and os.environ.get("MBSRAIL_NUMBA_CACHE_KEYED") != "1":
        return
    here = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for p in sorted(here.rglob("*.py")):
        h.update(str(p.relative_to(here)).encode())
        h.update(p.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    path = str(base / "mbsrail" / "numba" / h.hexdigest()[:16])
    os.environ["NUMBA_CACHE_DIR"] = path
    os.environ["MBSRAIL_NUMBA_CACHE_KEYED"] = "1"  # child processes of another checkout recompute it
    if "numba.core.config" in sys.modules:  # numba already imported: it read the variable then
        sys.modules["numba.core.config"].CACHE_DIR = path  # type: ignore[attr-defined]  # numba fills its config in at run time


_key_numba_cache()
__all__ = ["load_scene", "simulate", "linearize", "steady_curving", "Run", "Summary", "LinearModel", "Modes", "Scene",
           "SceneError", "Status", "__version__"]

_WHERE = {"load_scene": "api", "simulate": "api", "linearize": "api", "steady_curving": "api", "Run": "api",
          "Summary": "outputs.summary", "LinearModel": "model.linear", "Modes": "model.linear",
          "Scene": "scene.schema", "SceneError": "scene.schema", "Status": "core.results"}

if TYPE_CHECKING:
    from mbsrail.api import Run, linearize, load_scene, simulate, steady_curving
    from mbsrail.core.results import Status
    from mbsrail.model.linear import LinearModel, Modes
    from mbsrail.outputs.summary import Summary
    from mbsrail.scene.schema import Scene, SceneError


def __getattr__(name: str) -> Any:
    if name in _WHERE:

        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module 'mbsrail' has no attribute '{name}'")
