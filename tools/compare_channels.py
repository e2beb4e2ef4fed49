#!/usr/bin/env python3
"""Channel-by-channel comparison of two versions of mbsrail (a refactor's "same numbers" check).

    # with the old code first on the path, save its channels
    PYTHONPATH=<old checkout> python tools/compare_channels.py save <folder outside the repo>
    # with the new code, run the same cases and compare
    PYTHONPATH=. python tools/compare_channels.py diff <that folder> [--tol 1e-9]

Each case is a scene, an engine and overrides (CASES). ``save`` writes ``<case>.npz`` (t and every
channel). ``diff`` runs the case again and reports, per channel group (the channel name without
its wheelset/wheel number: ``wheelset*/wheel*/Q``), the largest |new - old| / rms(old) over the
group's channels, where rms is the channel's own r.m.s. (a channel that is zero throughout is
compared absolutely). Exits 1 if a group exceeds --tol on a case marked strict.
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

SCENES = Path(__file__).resolve().parent.parent / "scenes"

# name: (scene file, overrides, strict): strict cases must agree to --tol
CASES: dict[str, tuple[str, list[str], bool]] = {
    "ref_reference": ("ref.yaml", ["simulation.engine=reference"], True),
    "ref_exudyn": ("ref.yaml", ["simulation.engine=exudyn"], True),
    "profiles_reference": ("ref_profiles.yaml", ["simulation.engine=reference", "simulation.duration=8",
                                                 "simulation.transient=2"], False),
    "profiles_exudyn": ("ref_profiles.yaml", ["simulation.engine=exudyn", "simulation.duration=8",
                                              "simulation.transient=2"], False),
    "speedlaw_reference": ("ref.yaml", ["simulation.engine=reference", "simulation.duration=8",
                                        "simulation.transient=2",
                                        "track.speed_law=[[0,120],[8,220]]"], False),
    "speedlaw_exudyn": ("ref.yaml", ["simulation.engine=exudyn", "simulation.duration=8",
                                     "simulation.transient=2",
                                     "track.speed_law=[[0,120],[8,220]]"], False),
    "profiles_speedlaw_reference": ("ref_profiles.yaml", ["simulation.engine=reference", "simulation.duration=8",
                                                          "simulation.transient=2",
                                                          "track.speed_law=[[0,120],[8,220]]"], False),
    "profiles_speedlaw_exudyn": ("ref_profiles.yaml", ["simulation.engine=exudyn", "simulation.duration=8",
                                                       "simulation.transient=2",
                                                       "track.speed_law=[[0,120],[8,220]]"], False),
    # curved track (issue 19) on the reference engine: every curve term, to round-off when only
    # their order of evaluation changed
    "curve_reference": ("curve.yaml", [], False),
    "tight_curve_reference": ("tight_curve.yaml", [], False),
    "route_reference": ("route.yaml", [], False),
    "curve_profiles_reference": ("curve_profiles.yaml", [], False),
    "curve_speedlaw_reference": ("curve.yaml", ["track.speed_law=[[0,120],[26,170]]"], False),
    # each Exudyn formulation on each vehicle, and the route tree on a curve
    "ref_exudyn_tree": ("ref.yaml", ["simulation.engine=exudyn", "simulation.exudyn_formulation=tree",
                                     "simulation.duration=4", "simulation.transient=1"], False),
    "two_axle_exudyn_rigid": ("two_axle.yaml", ["simulation.engine=exudyn", "simulation.exudyn_formulation=rigid",
                                                "simulation.duration=8", "simulation.transient=2"], False),
    "two_axle_exudyn_tree": ("two_axle.yaml", ["simulation.engine=exudyn", "simulation.exudyn_formulation=tree",
                                               "simulation.duration=8", "simulation.transient=2"], False),
    "curve_exudyn": ("curve.yaml", ["simulation.engine=exudyn", "simulation.duration=4", "simulation.transient=1"],
                     False),
}


def run_case(name: str) -> tuple[np.ndarray, dict[str, np.ndarray], str]:
    import mbsrail

    file, overrides, _ = CASES[name]
    scene = mbsrail.load_scene(SCENES / file, overrides)
    run = mbsrail.simulate(scene)
    return run.t, {k: np.asarray(v, dtype=float) for k, v in run.channels.items()}, str(run.status)


def group_of(channel: str) -> str:
    return re.sub(r"(wheelset|wheel|bogie)\d", r"\1*", channel)


def save(folder: Path, names: list[str]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name in names:
        t, ch, status = run_case(name)
        np.savez_compressed(folder / f"{name}.npz", t=t, status=status, **{f"ch:{k}": v for k, v in ch.items()})
        print(f"{name}: {status}, {len(t)} samples, {len(ch)} channels")


def diff(folder: Path, names: list[str], tol: float) -> int:
    worst_fail = 0
    for name in names:
        old = np.load(folder / f"{name}.npz")
        t, ch, status = run_case(name)
        old_ch = {k[3:]: old[k] for k in old.files if k.startswith("ch:")}
        print(f"== {name}: status {status} (was {old['status']}), samples {len(t)} (was {len(old['t'])})")
        missing = sorted(set(old_ch) ^ set(ch))
        if missing:
            print(f"   channels only on one side: {missing[:8]}{' ...' if len(missing) > 8 else ''}")
        groups: dict[str, tuple[float, str]] = {}
        for k in sorted(set(old_ch) & set(ch)):
            a, b = old_ch[k], ch[k]
            n = min(len(a), len(b))
            a, b = a[:n], b[:n]
            fin = np.isfinite(a) & np.isfinite(b)
            if np.any(np.isfinite(a) != np.isfinite(b)):
                rel = np.inf
            else:
                rms = float(np.sqrt(np.mean(a[fin] ** 2))) if fin.any() else 0.0
                d = float(np.max(np.abs(b[fin] - a[fin]))) if fin.any() else 0.0
                rel = d / rms if rms > 0 else d
            g = group_of(k)
            if g not in groups or rel > groups[g][0]:
                groups[g] = (rel, k)
        strict = CASES[name][2]
        for g, (rel, k) in sorted(groups.items(), key=lambda kv: -kv[1][0]):
            flag = " FAIL" if strict and rel > tol else ""
            print(f"   {g:32s} {rel:10.3e}  ({k}){flag}")
            if flag:
                worst_fail = 1
    return worst_fail


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=("save", "diff"))
    ap.add_argument("folder", type=Path)
    ap.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    ap.add_argument("--tol", type=float, default=1e-9)
    a = ap.parse_args()
    if a.action == "save":
        save(a.folder, a.cases)
        return 0
    return diff(a.folder, a.cases, a.tol)


if __name__ == "__main__":
    sys.exit(main())
