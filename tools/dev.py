#!/usr/bin/env python3
"""One-command set-up for a fresh clone: ``python3 tools/dev.py run|test|lint|docs|exec|lock ARGS``.

Creates ``.venv`` when it is missing, or when ``pyproject.toml`` or ``requirements.lock`` changed
since the last install, installing exactly the versions of ``requirements.lock`` (every package,
the build backend and pip included), then runs the command inside it:

- ``run [SCENE] [ARGS]``  -> ``python -m mbsrail.run SCENE`` (default ``scenes/ref.yaml``)
- ``test [PYTEST ARGS]``  -> ``python -m pytest`` on a worker per core (pytest-xdist, :func:`workers`)
- ``lint``               -> ``ruff check``, ``mypy`` and ``lint-imports`` (the import layers)
- ``exec CMD ...``       -> any command with the venv's ``bin/`` first on PATH
- ``docs``               -> ``mkdocs build --strict``: the documentation site into ``site/``
- ``lock``               -> re-resolve ``pyproject.toml`` in a scratch venv and rewrite ``requirements.lock``

Only the standard library is used here, so it runs on a bare Python with pip and venv.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = Path(os.environ.get("MBSRAIL_VENV", ROOT / ".venv"))
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / "python"
STAMP = VENV / ".mbsrail-installed"
LOCK = ROOT / "requirements.lock"
EXTRAS = "test,docs"  # what the lock covers besides the package's own dependencies


def _requirements_hash() -> str:
    h = hashlib.sha256((ROOT / "pyproject.toml").read_bytes())
    h.update(LOCK.read_bytes())
    return h.hexdigest()


def _pip(py: Path) -> list[str]:
    return [str(py), "-m", "pip", "install", "--disable-pip-version-check", "-q"]


def _install(py: Path, locked: bool) -> None:
    """pip, setuptools and wheel first (pinned when ``locked``), then the package in editable mode
    without build isolation, so its build backend is the locked setuptools, not the newest one."""
    pip = _pip(py)
    if locked:
        pins = {line.split("==")[0].lower(): line.strip() for line in LOCK.read_text().splitlines()
                if "==" in line and not line.startswith("#")}
        subprocess.run(pip + [pins["pip"]], check=True)
        subprocess.run(pip + [pins["setuptools"], pins["wheel"], "-c", str(LOCK)], check=True)
        subprocess.run(pip + ["--no-build-isolation", "-c", str(LOCK), "-e", f"{ROOT}[{EXTRAS}]"], check=True)
    else:
        subprocess.run(pip + ["--upgrade", "pip", "setuptools", "wheel"], check=True)
        subprocess.run(pip + ["--no-build-isolation", "-e", f"{ROOT}[{EXTRAS}]"], check=True)


def lock() -> int:
    """Resolve the newest versions pyproject.toml allows in a scratch venv and write them, every
    package pinned, to requirements.lock (review the diff, run the tests, commit both)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp) / "venv"
        venv.EnvBuilder(with_pip=True).create(scratch)
        py = scratch / ("Scripts" if os.name == "nt" else "bin") / "python"
        print("[dev] resolving pyproject.toml in a scratch environment ...", flush=True)
        _install(py, locked=False)
        frozen = subprocess.run([str(py), "-m", "pip", "freeze", "--all", "--exclude-editable"],
                                check=True, capture_output=True, text=True).stdout
    pins = sorted((line for line in frozen.splitlines() if "==" in line), key=str.lower)
    head = (f"# requirements.lock: every package of mbsrail[{EXTRAS}] pinned, with pip and the build backend.\n"
            f"# Written by `python3 tools/dev.py lock` (Python {sys.version_info.major}.{sys.version_info.minor}, "
            f"{sys.platform}); tools/dev.py and .ci/run install from it. Do not edit by hand.\n")
    LOCK.write_text(head + "\n".join(pins) + "\n")
    print(f"[dev] wrote {LOCK.name}: {len(pins)} packages", flush=True)
    return 0


def ensure_venv() -> None:
    wanted = _requirements_hash()
    if STAMP.exists() and STAMP.read_text().strip() == wanted and PY.exists():
        return
    if not PY.exists():
        print(f"[dev] creating virtual environment {VENV.name}/", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    print(f"[dev] installing mbsrail and the versions of {LOCK.name} (first time only) ...", flush=True)
    _install(PY, locked=True)
    STAMP.write_text(wanted)


def workers(args: list[str]) -> list[str]:
    """pytest-xdist's options for ``test``: a worker per core, at most 4 (each compiles the numba
    kernels its tests need, or loads them from the shared cache), whole test files per worker so
    that module fixtures are built once; none when ``args`` choose (``-n``, ``--dist``, ``-p no:xdist``)
    or the machine has one core. 14.9 min in one process, 8.8 min on two workers (this machine's 2
    cores, 1419 tests, a warm numba cache, 2026-12-21)."""
    chosen = any(a in ("-n", "--numprocesses", "--dist", "no:xdist") or a.startswith(("-n", "--numprocesses=", "--dist="))
                 for a in args)
    n = min(os.cpu_count() or 1, 4)
    return [] if chosen or n < 2 else ["-n", str(n), "--dist", "loadfile"]


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in {"run", "test", "exec", "lint", "docs", "lock"}:
        print(__doc__)
        return 2
    if argv[0] == "lock":
        return lock()
    ensure_venv()
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}")
    cmd, rest = argv[0], argv[1:]
    if cmd == "run":
        if not rest or rest[0].startswith("-"):
            rest = ["scenes/ref.yaml", *rest]
        full = [str(PY), "-m", "mbsrail.run", *rest]
    elif cmd == "test":
        full = [str(PY), "-m", "pytest", *workers(rest), *rest]
    elif cmd == "docs":
        full = [str(PY), "-m", "mkdocs", "build", "--strict", "--site-dir", str(ROOT / "site"), *rest]
    elif cmd == "lint":
        for check in (["ruff", "check", "mbsrail", "tests", "tools"], ["mypy"], ["lint-imports"]):
            print(f"[dev] {' '.join(check)}", flush=True)
            rc = subprocess.call([str(BIN / check[0]), *check[1:]], cwd=ROOT, env=env)
            if rc:
                return rc
        return 0
    else:
        full = rest
    return subprocess.call(full, cwd=ROOT, env=env)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
