"""``mbsrail curving SCENE --radius R... [--speed V...] [--cant C...] [--direction left|right]``:
quasi-static curving of the scene's vehicle (issue 19 item 5), every velocity zero, for each
case of the grid radii x speeds x cants (:mod:`mbsrail.analyses.curving_cases`; the scene's own
route and irregularity are not used). For each speed and cant the radii run from large to small,
each case starting from the previous one's state (continuation through flange contact).

Writes into ``--out`` (default ``logs/<scene>-curving-<UTC time>``; locked and atomic, see
:mod:`.folder`): ``curving.csv`` (one row per valid case and wheelset, the columns of
:data:`~mbsrail.analyses.curving_cases.COLUMNS`), the figures ``curving_radius.png`` and
``curving_deficiency.png`` (angle of attack, lateral position, Y/Q and T gamma against the
radius and against the cant deficiency), and ``summary.json`` last. Exit codes: 0 done, 2 invalid
input or too many cases, 3 a case without a valid steady state (no convergence, a wheel lifting,
flange climbing beyond Nadal; the valid cases are in the CSV and each failed case's last state
and reason in summary.json), 130 interrupted (the cases computed are kept).
"""
from __future__ import annotations

import argparse
import csv
import functools
import io
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mbsrail.commands import kit
from mbsrail.scene.schema import MAX_CANT, MIN_RADIUS, load_scene, provenance

if TYPE_CHECKING:
    from mbsrail.analyses.curving_cases import CurvingCase, WheelsetCurving

MAX_CASES = 20000  # about 5-15 ms each: at most a few minutes
MAX_LISTED_FAILURES = 50  # failed cases whose last state summary.json keeps in full
FILES = ("curving.csv", "curving_radius.png", "curving_deficiency.png")
UNITS = {"radius_m": "m", "cant_m": "m", "speed_kmh": "km/h", "cant_deficiency_mm": "mm", "a_nc_ms2": "m/s2",
         "wheelset": "-", "y_mm": "mm", "aoa_mrad": "mrad", "Y_left_kN": "kN", "Y_right_kN": "kN", "Q_left_kN": "kN",
         "Q_right_kN": "kN", "yq_left": "-", "yq_right": "-", "flange_force_kN": "kN", "tgamma_left_N": "N",
         "tgamma_right_N": "N", "sum_y_kN": "kN"}
SIGNS = ("y, the angle of attack and the lateral forces Y are positive to the left (+y, towards the centre of a left "
         "curve); wheel 1 is the left wheel; Y is the rail's whole lateral force on the wheel, the flange force "
         "included, so that sum_y = Y_left + Y_right = Y1 + Y2 - Y_sigma; Y/Q = Y / Q; cant deficiency = "
         "a_nc 2 l_r / g; a_nc = V^2 cos(phi_t) / R - g sin(phi_t), positive outwards")


def _numbers(option: str, unit: str) -> Callable[[str], float]:
    def conv(text: str) -> float:
        try:
            return float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a number [{unit}]") from None

    conv.__name__ = option
    return conv


def build_parser(prog: str = "mbsrail curving") -> argparse.ArgumentParser:
    from mbsrail.analyses.curving_cases import (  # lazy: numba's compiled model, after the input checks
        MAX_SPEED_KMH,
        MIN_SPEED_KMH,
    )
    p = kit.parser(prog, "Quasi-static curving: the steady state of the scene's vehicle in constant curves.",
                   "scenes/ref.yaml --radius 3000 1200 600 --speed 120 160 --cant 120 --out logs/curving",
                   scene="scene file (YAML): the vehicle, contact and rail spacing (track.route.rail_spacing); "
                         "its route and irregularity are not used",
                   out="output folder (default logs/<name>-curving-<UTC time>)", quiet="no progress bar")
    p.add_argument("--radius", nargs="+", required=True, type=_numbers("--radius", "m"), metavar="R",
                   help=f"curve radii [m], at least {MIN_RADIUS:g} m (swept from large to small)")
    p.add_argument("--speed", nargs="+", type=_numbers("--speed", "km/h"), metavar="V", default=None,
                   help=f"speeds [km/h], {MIN_SPEED_KMH:g} to {MAX_SPEED_KMH:g} (default: the scene's track.speed_kmh)")
    p.add_argument("--cant", nargs="+", type=_numbers("--cant", "mm"), metavar="C", default=[0.0],
                   help=f"cants [mm]: the outer rail's height above the inner, 0 to {MAX_CANT * 1e3:g} mm (default 0)")
    p.add_argument("--direction", choices=("left", "right"), default="left",
                   help="which way the curves turn (left: the centre on +y, wheel 1's side)")
    p.add_argument("--flange-angle", type=_numbers("--flange-angle", "deg"), default=None,
                   help="flange angle beta of Nadal's limit (tan beta - mu)/(1 + mu tan beta), mu = contact.mu [deg] "
                        "(default: the scene's output.safety.flange_angle_deg, else the steepest contact angle of "
                        "its profiles' contact table, else 70 deg)")
    p.add_argument("--no-figures", action="store_true", help="write the CSV and the summary only")
    return p


def main(argv: list[str] | None = None, prog: str = "mbsrail curving") -> int:
    args = build_parser(prog).parse_args(argv)
    return kit.execute("curving", lambda work: _main(args, work))


def check_args(args, speeds: list[float]) -> None:
    """Every value checked, and the number of cases bounded, before anything is computed."""
    from mbsrail.analyses.curving_cases import (  # lazy: numba's compiled model, after the input checks
        check_case,
        check_value,
    )

    for r in args.radius:
        check_case(r, 0.0, speeds[0], ("--radius", "--cant", "--speed"))
    for h in args.cant:
        check_case(args.radius[0], h / 1e3, speeds[0], ("--radius", "--cant", "--speed"), 1e3, "mm")
    tiny = [h for h in args.cant if 0.0 < abs(h) < 1.0]  # a cant in metres, as the scene keys take it
    if tiny:
        print(f"warning: --cant is in millimetres: {tiny[0]:g} mm is hardly any cant "
              f"(for {tiny[0]:g} m give {tiny[0] * 1e3:g})", file=sys.stderr)
    for v in speeds:
        check_case(args.radius[0], 0.0, v, ("--radius", "--cant", "--speed"))
    if args.flange_angle is not None:
        check_value("--flange-angle", args.flange_angle, 45.0, 89.0, "deg", "a flange angle")
    n = len(args.radius) * len(speeds) * len(args.cant)
    kit.refuse_work("--radius", n, MAX_CASES, "cases", f"{len(args.radius)} radii x {len(speeds)} speeds x "
                    f"{len(args.cant)} cants, about 10 ms each; give fewer --radius, --speed or --cant values")


def _main(args, work: kit.Work) -> int:
    from mbsrail.analyses.curving_cases import (  # lazy: numba's compiled model, after the input checks
        COLUMNS,
        sweep,
    )
    from mbsrail.analyses.safety import (  # lazy: numba's compiled model, after the input checks
        flange_angle_deg,
        nadal_limit,
    )
    from mbsrail.model import build_model  # lazy: numba's compiled model, after the input checks
    scene = load_scene(args.scene, args.overrides)
    speeds = [float(scene.track.speed_kmh)] if args.speed is None else list(args.speed)
    check_args(args, speeds)
    radii, cants = sorted(set(args.radius), reverse=True), [h / 1e3 for h in dict.fromkeys(args.cant)]
    speeds = list(dict.fromkeys(speeds))
    mu = float(scene.contact.mu)
    out = work.open(args.out, f"{scene.name}-curving", FILES, args.overwrite)
    model = build_model(scene, alignment=False)
    beta, beta_source = ((args.flange_angle, "--flange-angle") if args.flange_angle is not None
                         else flange_angle_deg(scene, model))
    nadal = nadal_limit(math.radians(beta), mu)
    summary = work.summary
    summary.update(provenance(scene))
    summary.update({
        "engine": "the shared right-hand side (mbsrail.model.rhs) at every velocity zero: Newton, pseudo-transient "
                  "continuation where it does not converge",
        "grid": {"radii_m": radii, "speeds_kmh": speeds, "cants_m": cants, "direction": args.direction},
        "nadal": {"flange_angle_deg": beta, "flange_angle_source": beta_source, "mu": mu, "limit": nadal},
        "columns": {c: UNITS[c] for c in COLUMNS}, "sign_conventions": SIGNS, "timing_s": {}})
    n = len(radii) * len(speeds) * len(cants)
    cases, seconds = [], []
    bar = kit.progress(n, "curving", "cases", quiet=args.quiet)
    t0 = time.perf_counter()
    try:
        tc = time.perf_counter()
        for case in sweep(model, radii, cants, speeds, args.direction, nadal, should_stop=work.stop):
            seconds.append(time.perf_counter() - tc)
            cases.append(case)
            bar.update(1)
            tc = time.perf_counter()
    finally:
        bar.close()
    summary["timing_s"]["cases"] = time.perf_counter() - t0
    summary["timing_s"]["median_case"] = float(np.median(seconds)) if seconds else None
    valid = [c for c in cases if c.ok]
    failed = [c for c in cases if not c.ok]
    summary["cases"] = {"asked": n, "computed": len(cases), "valid": len(valid), "failed": len(failed)}
    summary["failed"] = [c.last_state() for c in failed[:MAX_LISTED_FAILURES]]
    summary["maxima"] = maxima(valid)
    rows = [r for c in valid for r in c.rows()]
    text = io.StringIO(newline="")
    w = csv.DictWriter(text, fieldnames=list(COLUMNS), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    out.write("curving.csv", lambda tmp: tmp.write_text(text.getvalue(), newline=""), "table")
    if not args.no_figures and valid:
        t1 = time.perf_counter()
        title = (f"{scene.name}: quasi-static curving, {args.direction} curves "
                 f"(Nadal {nadal:.2f}: beta {beta:.3g} deg, mu {mu:g})")
        for name, x in (("curving_radius.png", "radius"), ("curving_deficiency.png", "deficiency")):
            work.stop.check()
            out.write(name, functools.partial(_figure, cases=valid, x=x, nadal=nadal, title=title),
                      name.replace(".", "_"))
        summary["timing_s"]["figures"] = time.perf_counter() - t1
    work.stop.check()  # interrupted: what was computed is written, and summary.json says so
    if not args.quiet:
        _print(valid, failed, summary["maxima"], out.path)
    if failed:
        for c in failed[:10]:
            print(f"case failed: {c.failure}", file=sys.stderr)
        raise kit.RunFailed(f"{len(failed)} of {len(cases)} cases have no valid steady state (their last state and "
                            f"the reason are in {out.file('summary.json')}); first: {failed[0].failure}")
    work.finish()
    return kit.EXIT_OK


def _figure(tmp: Path, cases: list[CurvingCase], x: str, nadal: float, title: str) -> None:
    from mbsrail.analyses.curving_figures import curving_figure  # matplotlib: only where a figure is drawn

    curving_figure(tmp, cases, x, nadal, title)


def maxima(valid: list[CurvingCase]) -> dict:
    """The largest |angle of attack|, T gamma, Y/Q towards the flange, |Sigma Y| and flange force
    over the valid cases, each with its case."""
    pick: dict[str, Callable[[WheelsetCurving], float]] = {"aoa_max_mrad": lambda w: abs(w.aoa) * 1e3,
            "tgamma_max_N": lambda w: max(w.tgamma_left, w.tgamma_right),
            "yq_max": lambda w: w.climbing_yq,
            "sum_y_max_kN": lambda w: abs(w.sum_y) / 1e3,
            "flange_force_max_kN": lambda w: w.flange_force / 1e3}
    out: dict = {}
    for key, f in pick.items():
        best = None
        for c in valid:
            for w in c.wheelsets:
                v = f(w)
                if math.isfinite(v) and (best is None or v > best[0]):
                    best = (v, c, w.wheelset)
        if best is not None:
            v, c, ws = best
            out[key] = {"value": v, "wheelset": ws, "radius_m": c.radius, "cant_m": c.cant, "speed_kmh": c.speed_kmh}
    return out


def _print(valid, failed, mx, path) -> None:
    print(f"{len(valid)} valid cases, {len(failed)} failed")
    for key, m in mx.items():
        print(f"  {key}: {m['value']:.4g} ({m['wheelset']}, R {m['radius_m']:g} m, cant {m['cant_m'] * 1e3:g} mm, "
              f"{m['speed_kmh']:g} km/h)")
    print(f"output folder: {path}")


if __name__ == "__main__":
    from mbsrail.core.process import exit_command

    exit_command(main())
