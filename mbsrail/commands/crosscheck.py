"""Cross-check of the Exudyn engine against the reference engine (issue 3): ``mbsrail crosscheck SCENE``.

Three checks, tolerances as the issue states them (not to be loosened):
- linearised about centred running at 100 and 200 km/h: Exudyn's M, K, D
  (``mbsrail.linearize(..., engine="exudyn")``) against the reference engine's; every
  eigenvalue within 1 % in frequency Im(lambda)/2pi (the damped frequency, as ``mbsrail
  stability`` reports a mode's frequency) and 0.01 in damping ratio -Re(lambda)/|lambda|;
- time histories on the scene over at least 5 s: floor RMS at the three points within 1 % (after
  the scene's transient), carbody lateral displacement correlating above 0.999;
- above the critical speed (default 300 km/h; linear critical speed of the reference vehicle is
  between 250 and 300 km/h), from wheelset1/y = 3 mm on the design alignment: both engines reach a
  hunting limit cycle of the same amplitude (3 %) and frequency (1 %).
On a scene with a curved ``track.route`` the eigenvalue and hunting checks run on the same scene
without the route (both linearise about straight running), and a fourth check, ``curve``, runs
both engines on the route without the irregularity (Exudyn's bodies moving along it in inertial
coordinates): for every wheelset's y and alpha, the carbody's y and phi and the first and last
wheelsets' Q and Y, the mean over the last second of the vehicle in the body of the curve (the
quasi-static curving state; the run's last second if it never is) within 1 % and the r.m.s. of
the difference within 5 % (the transitions), each relative to its quantity's scale: the largest
|mean| and r.m.s. among the channels of the same quantity (every wheelset's y, every wheel's Q).
Measured: on an 80 m transition into 1200 m with 120 mm cant at 160 km/h, 4 s at 1 ms
(tests/engines/test_exudyn_curve.py runs it at 2.5 ms), 0.34 % and 1.6 % at most through Bloss, 0.46 % and
3.2 % through a clothoid (whose kinks the reference engine applies as kicks, mbsrail.model.rhs.frame_kicks);
0.58 % and 4.0 % through a 40 m Bloss transition, the r.m.s. growing about as 1/L^2 like the
error of the reference engine's offsets between bodies (curvature linear between them). On
scenes/curve.yaml 0.21 % and 0.9 %. In scenes/tight_curve.yaml (300 m) the carbody's roll
differs by 1.8 %, beyond the 1 %: a second-order difference of the steady state itself (0.22 %
at 1200 m, 1.75 % at 300 m from the quasi-static state, tools/curving_numbers.py --exudyn),
likely the reference engine's offsets between bodies, linear in the bogies' 32 mrad yaw.
The reference engine always runs at its scene step; the Exudyn engine at ``--exudyn-step``, in
the formulation the scene selects (``simulation.exudyn_formulation``: 'tree' or 'rigid', e.g.
``--set simulation.exudyn_formulation=tree``); every check runs the same for both.
Exit codes: 0 every check passed, 2 invalid input, 3 a check failed, 130 interrupted.
"""
from __future__ import annotations

import argparse
from typing import Any

import numpy as np
from pydantic import ValidationError
from scipy.optimize import linear_sum_assignment

from mbsrail.analyses.metrics import rms
from mbsrail.commands import kit
from mbsrail.core.channels import FLOOR_POINTS
from mbsrail.errors import InputError, Interrupted, RunFailed
from mbsrail.scene.schema import Scene, Track, apply_overrides, load_scene, scene_dict, scene_from_dict

FREQ_TOL = 0.01
DAMP_TOL = 0.01
RMS_TOL = 0.01
CORR_MIN = 0.999
AMP_TOL = 0.03
LC_FREQ_TOL = 0.01
MIN_DURATION = 5.0
CURVE_MEAN_TOL = 0.01
CURVE_RMS_TOL = 0.05
CURVE_WINDOW = 1.0  # s: the mean over the run's last second


def with_changes(scene: Scene, changes: dict[str, Any]) -> Scene:
    return scene_from_dict(apply_overrides(scene_dict(scene), changes), source=f"{scene.name} (cross-check)")


def modal(ev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(damped frequency Im(lambda)/2pi [Hz], damping ratio -Re/|lambda|) of eigenvalues (the
    frequency of a real eigenvalue is 0)."""
    mag = np.abs(ev)
    return np.abs(ev.imag) / (2 * np.pi), np.where(mag > 0, -ev.real / np.where(mag > 0, mag, 1.0), 0.0)


def match_eigenvalues(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pair the eigenvalues of a with those of b (upper half-plane only) by minimum relative distance."""
    a = a[a.imag >= -1e-9]
    b = b[b.imag >= -1e-9]
    cost = np.abs(a[:, None] - b[None, :]) / np.maximum(np.abs(b[None, :]), 1e-12)
    ia, ib = linear_sum_assignment(cost)
    order = np.argsort(np.abs(b[ib]))
    return a[ia][order], b[ib][order]


def eigen_check(scene: Scene, speed_kmh: float) -> dict:
    from mbsrail.api import linearize  # lazy: numba's compiled model, after the input checks
    ex, ref = match_eigenvalues(np.linalg.eigvals(linearize(scene, engine="exudyn", speed_kmh=speed_kmh).A),
                                np.linalg.eigvals(linearize(scene, engine="reference", speed_kmh=speed_kmh).A))
    fe, ze = modal(ex)
    fr, zr = modal(ref)
    # relative to the reference frequency; for an eigenvalue that is real up to rounding (its
    # imaginary part below 1e-6 of its modulus) relative to |lambda|/2pi instead
    oscillating = np.abs(ref.imag) > 1e-6 * np.abs(ref)
    scale = np.where(oscillating, fr, np.abs(ref) / (2 * np.pi))
    df = np.abs(fe - fr) / np.maximum(scale, 1e-12)
    dz = np.abs(ze - zr)
    return {"speed_kmh": speed_kmh, "formulation": scene.simulation.exudyn_formulation, "exudyn": ex,
            "reference": ref, "f_exudyn": fe, "f_reference": fr,
            "zeta_exudyn": ze, "zeta_reference": zr, "df": df, "dzeta": dz,
            "ok": bool(np.all(df <= FREQ_TOL) and np.all(dz <= DAMP_TOL))}


def _run_both(scene: Scene, exudyn_step: float | None, should_stop=None):
    from mbsrail.api import simulate  # lazy: numba's compiled model, after the input checks
    r = simulate(scene, engine="reference", should_stop=should_stop)
    se = scene if exudyn_step is None else with_changes(scene, {"simulation.step": exudyn_step})
    e = simulate(se, engine="exudyn", should_stop=should_stop)
    if "interrupted" in (r.status, e.status):
        raise Interrupted(f"{scene.name}: a run of the cross-check was interrupted")
    return r, e


def time_history_check(scene: Scene, exudyn_step: float | None = None, should_stop=None) -> dict:
    if scene.simulation.duration < MIN_DURATION:
        scene = with_changes(scene, {"simulation.duration": MIN_DURATION})
    r, e = _run_both(scene, exudyn_step, should_stop)
    out: dict = {"formulation": scene.simulation.exudyn_formulation, "status": (r.status, e.status),
                 "rtf_exudyn": scene.simulation.duration / max(e.summary.wall_time_s, 1e-9),
                 "rtf_reference": scene.simulation.duration / max(r.summary.wall_time_s, 1e-9), "rms": {}}
    if not (r.ok and e.ok) or r.t.size != e.t.size:
        out["ok"] = False
        out["message"] = f"reference: {r.status} {r.message}; exudyn: {e.status} {e.message}"
        return out
    m = r.t >= scene.simulation.transient - 1e-12
    ok = True
    for p in FLOOR_POINTS:
        a, b = rms(r.channels[f"floor/{p}/a_y"][m]), rms(e.channels[f"floor/{p}/a_y"][m])
        rel = abs(b - a) / a
        out["rms"][p] = (a, b, rel)
        ok &= rel <= RMS_TOL
    corr = float(np.corrcoef(r.channels["carbody/y"][m], e.channels["carbody/y"][m])[0, 1])
    out["corr"] = corr
    out["ok"] = bool(ok and corr > CORR_MIN)
    return out


def curve_channels(layout) -> list[str]:
    first, last = layout.wheelsets[0], layout.wheelsets[-1]
    return ([f"{w}/{d}" for w in layout.wheelsets for d in ("y", "alpha")] + ["carbody/y", "carbody/phi"]
            + [f"{w}/wheel{k}/{f}" for w in (first, last) for k in (1, 2) for f in ("Q", "Y")])


def curve_quantity(name: str) -> str:
    """The quantity a curving channel shows: 'carbody/y', 'wheelset/y', 'wheel/Q', ..."""
    body, _, rest = name.partition("/")
    if rest.startswith("wheel"):
        return "wheel/" + rest.rpartition("/")[2]
    return ("wheelset/" if body.startswith("wheelset") else f"{body}/") + rest


def curve_window(model, t: np.ndarray) -> tuple[np.ndarray, str]:
    """The samples where the whole vehicle is in the body of a circular curve (a section of
    constant nonzero curvature and cant), the last second of the longest such stay; else the
    run's last second. With a description for the report."""
    from mbsrail.physics.speed import (  # lazy: numba's compiled model, after the input checks
        evaluate as speed_evaluate,
    )
    r = model.route
    X = speed_evaluate(model.law, t)[0]
    front, rear = model.s_body.max(), model.s_body.min()  # the vehicle spans its wheelsets
    best = None
    for i in range(r.k0.size):
        if r.k0[i] == 0.0 or r.k0[i] != r.k1[i] or r.h0[i] != r.h1[i]:
            continue
        inside = (X + rear >= r.s[i]) & (X + front <= r.s[i + 1])
        if inside.any() and (best is None or inside.sum() > best[0].sum()):
            best = (inside, i)
    if best is None:
        return t >= t[-1] - CURVE_WINDOW - 1e-12, f"the run's last {CURVE_WINDOW:g} s (no curve body)"
    inside, i = best
    t_end = t[inside][-1]
    window = inside & (t >= t_end - CURVE_WINDOW - 1e-12)
    radius = 1.0 / abs(r.k0[i])
    return window, (f"the last {CURVE_WINDOW:g} s of the vehicle in the {radius:.0f} m curve "
                    f"(t = {t[window][0]:.2f}-{t_end:.2f} s)")


def curve_check(scene: Scene, exudyn_step: float | None = None, should_stop=None) -> dict:
    """Both engines on the scene's curved route without the irregularity (the curve terms only;
    the time check covers the irregularity): per curving channel the mean in the body of the
    curve (:func:`curve_window`) and the r.m.s. of the difference (module docstring)."""
    from mbsrail.model import build_model  # lazy: numba's compiled model, after the input checks
    scene = with_changes(scene, {"track.irregularity.spectrum": "none"})
    r, e = _run_both(scene, exudyn_step, should_stop)
    out: dict = {"status": (r.status, e.status), "channels": {}}
    if not (r.ok and e.ok) or r.t.size != e.t.size:
        out["ok"] = False
        out["message"] = f"reference: {r.status} {r.message}; exudyn: {e.status} {e.message}"
        return out
    model = build_model(scene, alignment=False)
    window, out["window"] = curve_window(model, r.t)
    names = curve_channels(model.layout)
    means = {n: (float(r.channels[n][window].mean()), float(e.channels[n][window].mean())) for n in names}
    # each difference relative to its quantity's scale: the largest |mean| and r.m.s. among the
    # channels of the same quantity (every wheelset's y, every wheel's Q, ...), so that a wheelset
    # near the centreline is not judged by its own near-zero value
    group = {n: curve_quantity(n) for n in names}
    mean_scale: dict[str, float] = {}
    rms_scale: dict[str, float] = {}
    for n in names:
        g = group[n]
        mean_scale[g] = max(mean_scale.get(g, 0.0), abs(means[n][0]))
        rms_scale[g] = max(rms_scale.get(g, 0.0), rms(r.channels[n]))
    ok = True
    for n in names:
        ma, mb = means[n]
        d_mean = abs(mb - ma) / max(mean_scale[group[n]], 1e-12)
        d_rms = rms(e.channels[n] - r.channels[n]) / max(rms_scale[group[n]], 1e-12)
        out["channels"][n] = (ma, mb, d_mean, d_rms)
        ok &= d_mean <= CURVE_MEAN_TOL and d_rms <= CURVE_RMS_TOL
    out["ok"] = bool(ok)
    return out


def limit_cycle(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(amplitude = half peak-to-peak [m], frequency from upward mean crossings [Hz])."""
    y = y - y.mean()
    amp = 0.5 * (y.max() - y.min())
    i = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
    tc = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])
    freq = (tc.size - 1) / (tc[-1] - tc[0]) if tc.size > 2 else float("nan")
    return float(amp), float(freq)


def hunting_check(scene: Scene, speed_kmh: float = 300.0, duration: float = 6.0, window: float = 3.0,
                  exudyn_step: float | None = None, should_stop=None) -> dict:
    s = with_changes(scene, {
        "track.speed_kmh": speed_kmh, "track.irregularity.spectrum": "none", "simulation.duration": duration,
        "simulation.transient": min(scene.simulation.transient, duration - window),
        "simulation.initial": {"wheelset1/y": 0.003},
    })
    r, e = _run_both(s, exudyn_step, should_stop)
    out: dict = {"speed_kmh": speed_kmh, "formulation": scene.simulation.exudyn_formulation,
                 "status": (r.status, e.status)}
    if not (r.ok and e.ok):
        out["ok"] = False
        out["message"] = f"reference: {r.status} {r.message}; exudyn: {e.status} {e.message}"
        return out
    res = {}
    for name, run in (("reference", r), ("exudyn", e)):
        m = run.t >= duration - window - 1e-12
        res[name] = limit_cycle(run.t[m], run.channels["wheelset1/y"][m])
    (ar, fr), (ae, fe) = res["reference"], res["exudyn"]
    out.update(amp=(ar, ae, abs(ae - ar) / ar), freq=(fr, fe, abs(fe - fr) / fr))
    out["ok"] = bool(ar > 1e-3 and abs(ae - ar) / ar <= AMP_TOL and abs(fe - fr) / fr <= LC_FREQ_TOL)
    return out


def _mark(ok: bool) -> str:
    return "ok" if ok else "FAIL"


def print_eigen(res: dict) -> None:
    print(f"\nEigenvalues about centred running, {res['speed_kmh']:g} km/h "
          f"(tolerance {FREQ_TOL:.0%} in frequency f = Im(lambda)/2pi, {DAMP_TOL} in damping ratio): "
          f"{_mark(res['ok'])}")
    print(f"{'#':>3} {'reference lambda':>26} {'exudyn lambda':>26} {'f_ref Hz':>10} {'f_exu Hz':>10} "
          f"{'df':>9} {'zeta_ref':>9} {'zeta_exu':>9} {'dzeta':>9}")
    for k in range(res["reference"].size):
        lr, le = res["reference"][k], res["exudyn"][k]
        print(f"{k + 1:3d} {lr.real:12.5f}{lr.imag:+12.5f}j {le.real:12.5f}{le.imag:+12.5f}j "
              f"{res['f_reference'][k]:10.4f} {res['f_exudyn'][k]:10.4f} {res['df'][k]:9.2e} "
              f"{res['zeta_reference'][k]:9.5f} {res['zeta_exudyn'][k]:9.5f} {res['dzeta'][k]:9.2e}")


def print_time(res: dict, scene: Scene) -> None:
    print(f"\nTime histories, {scene.name}, {max(scene.simulation.duration, MIN_DURATION):g} s "
          f"(RMS within {RMS_TOL:.0%}, correlation > {CORR_MIN}): {_mark(res['ok'])}")
    if "message" in res:
        print("  " + res["message"])
        return
    print(f"{'floor point':>12} {'RMS ref m/s2':>14} {'RMS exu m/s2':>14} {'rel diff':>10}")
    for p, (a, b, rel) in res["rms"].items():
        print(f"{p:>12} {a:14.6f} {b:14.6f} {rel:10.2e}")
    print(f"carbody/y correlation: {res['corr']:.9f}")
    print(f"real-time factor: reference {res['rtf_reference']:.1f}, exudyn {res['rtf_exudyn']:.2f}")


def print_hunting(res: dict) -> None:
    print(f"\nHunting limit cycle at {res['speed_kmh']:g} km/h, wheelset1/y "
          f"(amplitude within {AMP_TOL:.0%}, frequency within {LC_FREQ_TOL:.0%}): {_mark(res['ok'])}")
    if "message" in res:
        print("  " + res["message"])
        return
    (ar, ae, da), (fr, fe, df) = res["amp"], res["freq"]
    print(f"{'':>10} {'reference':>12} {'exudyn':>12} {'rel diff':>10}")
    print(f"{'amp mm':>10} {ar * 1e3:12.4f} {ae * 1e3:12.4f} {da:10.2e}")
    print(f"{'freq Hz':>10} {fr:12.4f} {fe:12.4f} {df:10.2e}")


def print_curve(res: dict, scene: Scene) -> None:
    print(f"\nCurved route, {scene.name} without the irregularity, {scene.simulation.duration:g} s (mean in the "
          f"curve's body within {CURVE_MEAN_TOL:.0%}, r.m.s. of the difference within {CURVE_RMS_TOL:.0%}): "
          f"{_mark(res['ok'])}")
    if "message" in res:
        print("  " + res["message"])
        return
    print(f"mean over {res['window']}")
    print(f"{'channel':>20} {'mean ref':>12} {'mean exu':>12} {'rel diff':>9} {'rms diff':>9}")
    for name, (ma, mb, dm, dr) in res["channels"].items():
        print(f"{name:>20} {ma:12.5g} {mb:12.5g} {dm:9.2e} {dr:9.2e}")


CHECKS = ("eig", "time", "hunt", "curve")


def _speed(text: str, option: str) -> float:
    """A speed [km/h] from the command line, valid as ``track.speed_kmh`` (the scene's bounds)."""


    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{option}: '{text}' is not a number; give speeds in km/h, e.g. {option} 200") from None
    try:
        Track(speed_kmh=v)
        if not np.isfinite(v):
            raise ValueError
    except (ValidationError, ValueError) as err:
        why = err.errors()[0]["msg"].lower() if isinstance(err, ValidationError) else "not finite"
        raise InputError(f"{option}: {text} km/h is not a valid speed (as track.speed_kmh: {why})") from None
    return v


def check_args(args) -> tuple[set[str], list[float]]:
    """The checks and eigenvalue speeds asked for; :class:`InputError` (exit 2) naming the option
    and what it accepts (issue 9: an unknown check used to pass with nothing checked)."""
    text = args.checks if args.checks is not None else "eig,time,hunt"
    checks = [c.strip() for c in text.split(",") if c.strip()]
    unknown = [c for c in checks if c not in CHECKS]
    if unknown or not checks:
        what = f"unknown check '{unknown[0]}'" if unknown else "no check given"
        raise InputError(f"--checks: {what}; accepted: {', '.join(CHECKS)} (comma-separated, e.g. --checks eig,time)")
    parts = [x.strip() for x in args.speeds.split(",")]
    if "eig" in checks and not any(parts):
        raise InputError("--speeds: no speed given; give speeds in km/h, comma-separated, e.g. --speeds 100,200")
    speeds = [_speed(x, "--speeds") for x in parts if x] if "eig" in checks else []
    _speed(str(args.hunting_speed), "--hunting-speed")
    if args.exudyn_step is not None and not (np.isfinite(args.exudyn_step) and args.exudyn_step > 0):
        raise InputError(f"--exudyn-step: {args.exudyn_step:g} s is not a valid step; give a step > 0 in seconds")
    return set(checks), speeds


def build_parser(prog: str = "mbsrail crosscheck") -> argparse.ArgumentParser:
    p = kit.parser(prog, (__doc__ or "").splitlines()[0], "scenes/ref.yaml --checks eig,time --speeds 100,200",
                   scene="scene YAML file", out=None, quiet="no progress bar")
    p.add_argument("--checks", default=None,
                   help="comma list of eig, time, hunt, curve (default: eig,time,hunt, and curve on a curved route)")
    p.add_argument("--speeds", default="100,200", help="eigenvalue speeds [km/h]")
    p.add_argument("--hunting-speed", type=float, default=300.0, help="speed above critical [km/h]")
    p.add_argument("--exudyn-step", type=float, default=None, help="Exudyn step [s] (default: the scene's)")
    return p


def main(argv: list[str] | None = None, prog: str = "mbsrail crosscheck") -> int:
    args = build_parser(prog).parse_args(argv)
    return kit.execute("crosscheck", lambda work: _main(args, work))


def _main(args, work: kit.Work) -> int:
    from mbsrail.model import build_model  # lazy: numba's compiled model, after the input checks
    checks, speeds = check_args(args)
    scene = load_scene(args.scene, args.overrides)
    curved = scene.track.route is not None and build_model(scene, alignment=False).curved
    if curved and args.checks is None:
        checks.add("curve")
    if "curve" in checks and not curved:
        raise InputError(f"--checks curve: {scene.name} has no curved track.route; accepted on a scene with one")
    straight = with_changes(scene, {"track.route": None}) if curved else scene  # eig, hunt: about straight running
    step = args.exudyn_step if args.exudyn_step is not None else scene.simulation.step
    print(f"Exudyn formulation '{scene.simulation.exudyn_formulation}', step {step:g} s")
    stop = work.stop
    steps = len(speeds) * ("eig" in checks) + ("time" in checks) + ("hunt" in checks) + ("curve" in checks)
    bar = kit.progress(steps, "cross-check", "checks", quiet=args.quiet)
    ok = True
    try:
        if "eig" in checks:
            for v in speeds:
                with stop.interruptible():
                    res = eigen_check(straight, v)
                print_eigen(res)
                ok &= res["ok"]
                bar.update(1)
        if "time" in checks:
            res = time_history_check(scene, args.exudyn_step, should_stop=stop)
            print_time(res, scene)
            ok &= res["ok"]
            bar.update(1)
        if "hunt" in checks:
            res = hunting_check(straight, args.hunting_speed, exudyn_step=args.exudyn_step, should_stop=stop)
            print_hunting(res)
            ok &= res["ok"]
            bar.update(1)
        if "curve" in checks:
            res = curve_check(scene, args.exudyn_step, should_stop=stop)
            print_curve(res, scene)
            ok &= res["ok"]
            bar.update(1)
    finally:
        bar.close()
    stop.check()
    print(f"\ncross-check: {'PASSED' if ok else 'FAILED'}")
    if not ok:
        raise RunFailed("the cross-check FAILED: see the checks marked FAIL above")
    return kit.EXIT_OK


if __name__ == "__main__":
    from mbsrail.core.process import exit_command

    exit_command(main())
