"""Why some imports sit inside functions: what each one would cost at import time.

The package imports its own modules at the module top. A third-party module imported inside a
function is one that the commands reach only on some paths (a figure, the live viewer, a Dask
cluster, an optimiser) and that would cost every ``mbsrail`` invocation its import time. This
tool finds those imports in the source (``ast``), imports each module in a fresh interpreter and
prints its median import time over ``--repeat`` runs, with ``import numpy`` (which every path pays
anyway) as the baseline ratio. Run: ``python3 tools/dev.py exec python tools/import_costs.py``.
"""
from __future__ import annotations

import argparse
import ast
import datetime
import platform
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "mbsrail"


def lazy_imports() -> dict[str, list[str]]:
    """Third-party (and stdlib) modules imported inside function bodies -> where."""
    found: dict[str, list[str]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        for fn in ast.walk(tree):
            if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    if name.split(".")[0] == "mbsrail":
                        continue
                    found.setdefault(name, []).append(f"{path.relative_to(ROOT)}:{node.lineno}")
    return found


def import_time(module: str, repeat: int) -> float | None:
    """Median wall time [s] of ``import module`` in a fresh interpreter (None: not importable)."""
    code = f"import time; t = time.perf_counter(); import {module}; print(time.perf_counter() - t)"
    times = []
    for _ in range(repeat):
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        if r.returncode != 0:
            return None
        times.append(float(r.stdout.strip().splitlines()[-1]))
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="fresh interpreters per module (median)")
    ap.add_argument("--min-ms", type=float, default=0.0, help="list only modules costing at least this")
    args = ap.parse_args(argv)
    print(f"# import costs, {datetime.date.today()}, {platform.node()} ({platform.machine()}, "
          f"Python {platform.python_version()}), median of {args.repeat} fresh interpreters")
    base = import_time("numpy", args.repeat) or float("nan")
    print(f"baseline: import numpy {base * 1e3:.0f} ms")
    print(f"{'module':32s} {'ms':>7s} {'x numpy':>8s}  imported inside functions at")
    rows = []
    for module, where in lazy_imports().items():
        if module in sys.stdlib_module_names or module.split(".")[0] in sys.stdlib_module_names:
            continue
        t = import_time(module, args.repeat)
        rows.append((t if t is not None else -1.0, module, where))
    for t, module, where in sorted(rows, reverse=True):
        if t >= 0 and t * 1e3 < args.min_ms:
            continue
        cost = "n/a" if t < 0 else f"{t * 1e3:7.0f}"
        ratio = "" if t < 0 else f"{t / base:8.1f}"
        print(f"{module:32s} {cost:>7s} {ratio:>8s}  {where[0]}" + (f" (+{len(where) - 1})" if len(where) > 1 else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
