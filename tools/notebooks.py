"""The example notebooks of docs/notebooks/: executed (tests/project/test_notebooks.py) and rendered into the
documentation site (docs/hooks.py) from the same executed copies.

The notebooks are stored without outputs. ``execute`` runs one in a fresh python3 kernel (nbclient,
ipykernel) in a temporary working folder and raises on the first cell that fails. ``store`` keeps
the executed copy in ``build/docs-notebooks/<hash>/``, keyed by a hash of the notebook, the
package's sources, the scenes and the locked versions, so the docs build renders what the test
executed and runs a notebook itself only when no copy for the current sources exists; and the
test executes each notebook once per session, whether the docs build (tests/project/test_docs.py runs
first) or the test itself does it.
``to_markdown`` converts an executed notebook to a Markdown page and its figures (nbconvert), so
the theme, the search and ``mkdocs --strict``'s link checks apply to it like to any other page.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
import time
from pathlib import Path

import nbformat

from mbsrail.core.shared_files import replace_shared

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = ROOT / "docs" / "notebooks"
CACHE = ROOT / "build" / "docs-notebooks"
CELL_TIMEOUT_S = 300
# Which run executed a copy: set once per test session (tests/conftest.py sets it in pytest's main
# process, so that pytest-xdist's workers share it) and inherited by the docs build it starts, so a
# notebook the site build of tests/project/test_docs.py executed is not executed a second time by
# tests/project/test_notebooks.py in the same session.
SESSION = os.environ.setdefault("MBSRAIL_NOTEBOOK_SESSION", f"{os.getpid()}-{time.time_ns()}")


def notebooks() -> list[Path]:
    return sorted(NOTEBOOKS.glob("*.ipynb"))


def sources_hash(path: Path) -> str:
    """What an executed notebook depends on: itself, the package, the scenes, the locked versions."""
    h = hashlib.sha256(path.read_bytes())
    files = [*(ROOT / "mbsrail").rglob("*.py"), *(ROOT / "scenes").rglob("*"), ROOT / "pyproject.toml",
             ROOT / "requirements.lock"]
    for p in sorted(f for f in files if f.is_file()):
        h.update(str(p.relative_to(ROOT)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def kernel_env() -> dict[str, str]:
    """The environment of the kernel: this one with the repository first on the path, and matplotlib
    left to the kernel's inline backend (a ``MPLBACKEND=Agg`` set for the tests would hide the figures)."""
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    return env


def execute(path: Path) -> tuple[nbformat.NotebookNode, float]:
    """The notebook executed top to bottom in a new python3 kernel, and its wall time [s]. Raises
    nbclient's ``CellExecutionError`` (with the cell and its traceback) on the first failing cell."""
    from jupyter_client.manager import KernelManager
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    with tempfile.TemporaryDirectory(prefix="mbsrail-nb-run-") as cwd:
        # local sockets in the temporary folder rather than TCP on 127.0.0.1 (the kernel warns about
        # unencrypted TCP, and a socket file is reachable by this user only)
        km = KernelManager(kernel_name="python3", transport="ipc", ip=str(Path(cwd) / "kernel"),
                           connection_file=str(Path(cwd) / "kernel.json"))
        client = NotebookClient(nb, km=km, timeout=CELL_TIMEOUT_S, kernel_name="python3", allow_errors=False,
                                resources={"metadata": {"path": cwd}})
        t0 = time.perf_counter()
        # env: passed on to the kernel's launch; cleanup_kc: shut the kernel down at the end, which
        # nbclient leaves to the owner of a kernel manager it was given
        # TMPDIR: the notebooks' own temporary folders go inside this one and are removed with it
        client.execute(env=kernel_env() | {"TMPDIR": cwd}, cleanup_kc=True)
        seconds = time.perf_counter() - t0
    nb.metadata["mbsrail"] = {"execution_s": round(seconds, 2), "session": SESSION}
    return nb, seconds


def cached(path: Path) -> Path:
    return CACHE / sources_hash(path) / path.name


def store(path: Path, nb: nbformat.NotebookNode) -> Path:
    """Keep an executed notebook as the copy for the current sources (written atomically)."""
    target = cached(path)
    # the docs build and the notebook test may store the same notebook at once (pytest-xdist workers)
    replace_shared(target, lambda tmp: nbformat.write(nb, tmp))
    for old in CACHE.glob(f"*/{path.name}"):  # the copies for earlier sources (another writer may remove them too)
        if old != target:
            old.unlink(missing_ok=True)
            try:
                old.parent.rmdir()
            except OSError:  # not empty (another notebook's copy), or already gone
                pass
    return target


def executed(path: Path, this_session: bool = False) -> tuple[nbformat.NotebookNode, float]:
    """The executed copy for the current sources and its execution time [s], executing (and storing)
    it when there is none, or, with ``this_session``, none executed in this session."""
    target = cached(path)
    if target.exists():
        nb = nbformat.read(target, as_version=4)
        meta = nb.metadata.get("mbsrail", {})
        if not this_session or meta.get("session") == SESSION:
            return nb, float(meta.get("execution_s", "nan"))
    nb, seconds = execute(path)
    store(path, nb)
    return nb, seconds


def to_markdown(nb: nbformat.NotebookNode, stem: str) -> tuple[str, dict[str, bytes]]:
    """A Markdown page of the executed notebook, and its figures by file name relative to the page
    (``<stem>_files/...``)."""
    from nbconvert import MarkdownExporter

    exporter = MarkdownExporter()  # its ExtractOutputPreprocessor moves the figures into resources["outputs"]
    body, resources = exporter.from_notebook_node(
        nb, resources={"unique_key": stem, "output_files_dir": f"{stem}_files"})
    return body, dict(resources.get("outputs", {}))
