"""Mutation check of the Polach creep law (issue 8): do the tests catch three plausible errors?

Copies the ``mbsrail`` package to a temporary directory, applies each mutation textually to the
copy's ``physics/polach.py`` (the real code is never touched), runs the creep-law tests against
the copy and prints which tests failed. A mutation nobody catches ("survived") makes the exit
code 1, as does a failure of the unmutated copy (the control).

    python tools/mutation_check.py            # numba disabled (plain Python, ~1 min)
    python tools/mutation_check.py --jit      # numba enabled (compiles each copy, slower)
    python tools/mutation_check.py -- -x      # extra pytest arguments after --

Mutations:
  a  the sign of the square-root term of K_M (eq. 3.16) flipped
  b  C_ii (eq. 3.15) weighted with the spin-corrected nu_yc instead of the uncorrected nu_y
  c  the spin correction of eq. 3.11 always applied (also when the spin opposes nu_y)
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TESTS = ["tests/physics/test_fastsim.py", "tests/physics/test_contact.py"]
# engine runs do not exercise anything polach-specific and are slow without numba
DESELECT = "not engine_run"

MUTATIONS: dict[str, tuple[str, str, str]] = {
    "a": ("K_M: + sqrt term",
          "- root * root * root / 3.0",
          "+ root * root * root / 3.0"),
    "b": ("C_ii weighted with nu_yc",
          "C_ii = math.sqrt(((C11 * nu_x) ** 2 + (C22 * nu_y) ** 2) / nu2)",
          "C_ii = math.sqrt(((C11 * nu_x) ** 2 + (C22 * nu_yc) ** 2) / (nu_c * nu_c))"),
    "c": ("3.11 correction always applied",
          "    if abs(nu_yc) <= abs(nu_y):\n        nu_yc = nu_y\n",
          ""),
}


def make_copy(dest: Path, mutation: str | None) -> Path:
    pkg = dest / "mbsrail"
    shutil.copytree(ROOT / "mbsrail", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    target = pkg / "physics" / "polach.py"
    if mutation is not None:
        _, old, new = MUTATIONS[mutation]
        text = target.read_text()
        if text.count(old) != 1:  # polach.py changed: update the mutation, don't skip it silently
            raise SystemExit(f"mutation {mutation}: expected the text exactly once in polach.py:\n{old}")
        target.write_text(text.replace(old, new))
    return target


def run_tests(copy_dir: Path, jit: bool, extra: list[str]) -> tuple[int, list[str], str]:
    env = dict(os.environ, PYTHONPATH=str(copy_dir), NUMBA_DISABLE_JIT="0" if jit else "1")
    where = subprocess.run([sys.executable, "-c", "import mbsrail.physics.polach as p; print(p.__file__)"],
                           cwd=copy_dir, env=env, capture_output=True, text=True, check=True).stdout.strip()
    if not where.startswith(str(copy_dir)):
        raise SystemExit(f"the copy is not the imported package ({where})")
    cmd = [sys.executable, "-m", "pytest", *(str(ROOT / t) for t in TESTS), "-q", "-rf", "--no-header",
           "-p", "no:cacheprovider", "-k", DESELECT, *extra]
    proc = subprocess.run(cmd, cwd=copy_dir, env=env, capture_output=True, text=True)
    failed = sorted({m.group(1) for m in re.finditer(r"^FAILED (\S+)", proc.stdout, re.M)})
    tail = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else proc.stderr[-500:]
    return proc.returncode, failed, tail


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jit", action="store_true", help="run with numba enabled")
    ap.add_argument("--only", choices=sorted(MUTATIONS), action="append", help="run only these mutations")
    ap.add_argument("pytest_args", nargs="*", help="extra pytest arguments (after --)")
    args = ap.parse_args(argv)
    ok = True
    for name in [None, *(args.only or sorted(MUTATIONS))]:
        with tempfile.TemporaryDirectory(prefix="mbsrail-mut-") as tmp:
            make_copy(Path(tmp), name)
            rc, failed, tail = run_tests(Path(tmp), args.jit, args.pytest_args)
        label = "control (unmutated)" if name is None else f"mutation {name} ({MUTATIONS[name][0]})"
        if name is None:
            verdict = "passes" if rc == 0 else "FAILS (tests or copy broken)"
            ok &= rc == 0
        else:
            verdict = f"caught by {len(failed)} test(s)" if failed else "SURVIVED"
            ok &= bool(failed)
        print(f"{label}: {verdict}  [{tail}]")
        by_test: dict[str, int] = {}
        for f in failed:  # one line per test function, with its number of failing cases
            key = f.split("/tests/")[-1].split("[")[0]
            by_test[key] = by_test.get(key, 0) + 1
        for key, count in by_test.items():
            print(f"    {key}" + (f"  ({count} cases)" if count > 1 else ""))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
