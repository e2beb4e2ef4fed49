#!/usr/bin/env python3
"""Does the package work outside the repository? ``python tools/check_wheel.py [--keep]``

1. builds the sdist and, from it, the wheel (``python -m build``: a file missing from the sdist
   fails here), refusing any setuptools deprecation warning (e.g. the old licence table);
2. ``twine check --strict`` on both;
3. installs the wheel into a fresh virtual environment (its dependencies at the versions of
   ``requirements.lock`` when the repository has one, as ``-c`` constraints);
4. from an empty temporary folder, with nothing of the repository on the path: ``mbsrail
   examples`` lists the shipped examples from the installed package, ``mbsrail examples --copy``
   copies them and every copied scene, study and design loads (their relative references
   resolve), and ``mbsrail run ref`` runs 2 s of the reference scene; its run folder and
   summary are checked.

Run it with the project's interpreter (it needs ``build`` and ``twine``: the ``test`` extra).
Exit code 0 when every check passes, 1 otherwise (the failing step is printed).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LOCK = ROOT / "requirements.lock"
RUN_ARGS = ["--set", "simulation.duration=2", "--set", "simulation.transient=0.5", "--quiet"]
# every copied example must load with the installed package's own loader for its kind
LOAD_ALL = """
import sys
from pathlib import Path
from mbsrail.scene.schema import load_scene
from mbsrail.studies.schema import load_study
from mbsrail.design.schema import load_design
loaders = {"studies": load_study, "designs": load_design}
root = Path(sys.argv[1])
files = sorted(root.rglob("*.yaml"))
for f in files:
    loaders.get(f.parent.name if f.parent != root else "", load_scene)(f)
print(len(files))
"""


class CheckFailed(Exception):
    pass


def step(title: str, cmd: list[str], cwd: Path, env: dict[str, str] | None = None) -> str:
    """Run ``cmd``; its stdout+stderr, or :class:`CheckFailed` naming the step."""
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    out = proc.stdout + proc.stderr
    print(f"[check_wheel] {title}: exit {proc.returncode} in {time.perf_counter() - t0:.1f} s", flush=True)
    if proc.returncode != 0:
        raise CheckFailed(f"{title} failed (exit {proc.returncode}):\n{out[-4000:]}")
    return out


def expect(condition: bool, what: str) -> None:
    if not condition:
        raise CheckFailed(what)


def clean_env(bin_dir: Path, home: Path) -> dict[str, str]:
    """The environment of a user who installed the wheel: its venv first on PATH, no PYTHONPATH,
    no checkout-specific cache (numba's cache goes to a fresh folder)."""
    env = {k: v for k, v in os.environ.items()
           if k not in {"PYTHONPATH", "VIRTUAL_ENV", "NUMBA_CACHE_DIR", "MBSRAIL_NUMBA_CACHE_KEYED", "PYTHONHOME"}}
    env["PATH"] = f"{bin_dir}{os.pathsep}{env.get('PATH', '')}"
    env["XDG_CACHE_HOME"] = str(home / "cache")
    env["MPLBACKEND"] = "Agg"
    return env


def build(tmp: Path) -> Path:
    dist = tmp / "dist"
    # --no-isolation: the build backend is this environment's (locked) setuptools, not the newest one
    out = step("python -m build", [sys.executable, "-m", "build", "--no-isolation", "--outdir", str(dist), str(ROOT)], ROOT)
    bad = [line for line in out.splitlines() if "Deprecat" in line or "deprecated" in line.lower()]
    expect(not bad, "the build printed deprecation warnings:\n" + "\n".join(bad))
    wheels, sdists = sorted(dist.glob("*.whl")), sorted(dist.glob("*.tar.gz"))
    expect(len(wheels) == 1 and len(sdists) == 1, f"expected one wheel and one sdist in {dist}, found {os.listdir(dist)}")
    step("twine check --strict", [sys.executable, "-m", "twine", "check", "--strict", *map(str, wheels + sdists)], ROOT)
    return wheels[0]


def install(wheel: Path, tmp: Path) -> Path:
    env_dir = tmp / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / ("Scripts" if os.name == "nt" else "bin") / "python"
    cmd = [str(py), "-m", "pip", "install", "--disable-pip-version-check", "-q", "--no-compile", str(wheel)]
    if LOCK.exists():
        cmd += ["-c", str(LOCK)]
    step(f"pip install the wheel into a fresh venv{' (-c requirements.lock)' if LOCK.exists() else ''}", cmd, tmp)
    return py


def use(py: Path, tmp: Path) -> dict:
    bin_dir = py.parent
    work = tmp / "work"
    work.mkdir()
    env = clean_env(bin_dir, tmp)
    mbsrail = str(bin_dir / "mbsrail")
    where = step("import mbsrail", [str(py), "-c", "import mbsrail; print(mbsrail.__file__)"], work, env).strip()
    site = Path(where).resolve().parent
    expect(ROOT not in Path(where).resolve().parents, f"mbsrail was imported from the repository ({where}), not the wheel")

    listing = step("mbsrail examples", [mbsrail, "examples"], work, env)
    for name in ("ref", "hunting", "studies/tiny", "designs/pareto"):
        expect(f"  {name} " in listing, f"'mbsrail examples' does not list {name}:\n{listing}")
    ref = Path(step("mbsrail examples ref", [mbsrail, "examples", "ref"], work, env).strip())
    expect(ref.is_file() and site in ref.parents, f"the example 'ref' is not the installed package's file: {ref}")

    copy = work / "my-examples"
    step("mbsrail examples --copy", [mbsrail, "examples", "--copy", str(copy)], work, env)
    # every file of scenes/ (a profile or CSV a scene refers to as well as the YAML) is in the wheel
    shipped = sorted(p.relative_to(ROOT / "scenes") for p in (ROOT / "scenes").rglob("*") if p.is_file())
    copied = sorted(p.relative_to(copy) for p in copy.rglob("*") if p.is_file())
    expect(copied == shipped, f"the installed examples differ from scenes/: {copied} vs {shipped}")
    n = step("every copied example loads", [str(py), "-c", LOAD_ALL, str(copy)], work, env).strip().splitlines()[-1]
    n_yaml = sum(p.suffix == ".yaml" for p in shipped)
    expect(int(n) == n_yaml, f"{n} of {n_yaml} examples loaded")

    t0 = time.perf_counter()
    step("mbsrail run ref (2 s)", [mbsrail, "run", "ref", *RUN_ARGS, "--out", "run"], work, env)
    wall = time.perf_counter() - t0
    run = work / "run"
    summary = json.loads((run / "summary.json").read_text())
    expect(summary.get("status") == "ok", f"run status {summary.get('status')!r}, not 'ok'")
    expect(summary.get("scene_name") == "ref", f"scene_name {summary.get('scene_name')!r}")
    rms = summary.get("rms_lateral_acceleration") or {}
    expect(set(rms) == {"centre", "front", "rear"} and all(math.isfinite(v) and v > 0 for v in rms.values()),
           f"rms_lateral_acceleration is not three positive numbers: {rms}")
    for name in ("scene.yaml", "timeseries.parquet", "floor_acceleration.png"):
        expect((run / name).is_file(), f"the run folder lacks {name}: {sorted(os.listdir(run))}")
    step("python -m mbsrail.run ref (frequency engine)",
         [str(py), "-m", "mbsrail.run", "ref", "--set", "simulation.engine=frequency", "--quiet", "--out", "freq"], work, env)
    expect(json.loads((work / "freq" / "summary.json").read_text()).get("status") == "ok", "frequency run not ok")
    return {"examples": n_yaml, "run_wall_s": round(wall, 1), "rms": rms}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder (printed) for inspection")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="mbsrail-wheel-"))
    t0 = time.perf_counter()
    try:
        wheel = build(tmp)
        py = install(wheel, tmp)
        result = use(py, tmp)
    except CheckFailed as exc:
        print(f"[check_wheel] FAILED: {exc}", file=sys.stderr)
        return 1
    finally:
        if args.keep:
            print(f"[check_wheel] kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    print(f"[check_wheel] ok in {time.perf_counter() - t0:.0f} s: {wheel.name}, {result}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
