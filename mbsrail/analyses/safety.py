"""Running safety and track loading of EN 14363 / UIC 518 on a run's wheel/rail forces, per track
section: the processed values beside the instantaneous peaks, each against a limit, and a verdict.

The processing (GENSYS course, "Acceptance test according to UIC 518 and EN 14363",
gensys.se/course/UIC518_tests.html; CURVING.md sec. 4; not checked against the standard's text):

- every force signal low-passed at 20 Hz (here the zero-phase order-4 Butterworth of
  :mod:`mbsrail.analyses.filters`: the standard names the cut-off, not the filter);
- (Y/Q)2m per wheel and (Sigma Y)2m per wheelset: sliding means over 2 m of travelled distance in
  0.5 m steps, then the 0.15 % and 99.85 % percentiles of the means of each section; the processed
  value is the larger magnitude of the two;
- Q per wheel: no sliding mean; the 0.15 % percentile is the processed minimum (wheel unloading),
  and Delta Q / Q0 = (Q0 - Q) / Q0 is its image (a decreasing affine map commutes with the
  percentiles of linear interpolation, so it is the 99.85 % percentile of Delta Q / Q0);
- Y_qst and Q_qst per wheel: the medians (50 %) of the low-passed Y and Q of the section.

The limits (CURVING.md sec. 4; *unverified* ones as marked there): (Y/Q)2m <= 0.8;
(Sigma Y)2m <= alpha (10 kN + 2 Q0 / 3) (Prud'homme; alpha = 1 passenger, 0.85 freight,
*unverified*); Y_qst <= 60 kN and Q_qst <= 145 kN (*unverified*); Delta Q / Q0 <= 0.6 (the
commonly cited EN 14363 twisted-track limit, *unverified*); Nadal's flange-climbing quotient
(tan beta - mu) / (1 + mu tan beta) (1.20 at beta = 70 deg, mu = 0.36).

Signs: Y of wheel k is its total lateral force from the rail, creep and normal force (channel
``wheel<k>/Y``) less its share of the flange force (``Y_sigma`` > 0 is wheel 1's flange), so that
the two wheels' Y add up to the track-shift force Sigma Y of :func:`mbsrail.analyses.criteria.sum_y`; Y/Q is
the channel ``wheel<k>/Y_Q``, which is that Y over Q.

Sections are (name, s_start, s_end) in travelled distance [m]; until the track has a design
geometry the whole run is one section, "straight"; with ``track.route`` each section of the route
(:func:`run_sections`). Pure functions of arrays, and
:func:`assess_run` for a finished run.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mbsrail.analyses import filters
from mbsrail.analyses.criteria import _numbers, prudhomme_limit_N, sum_y
from mbsrail.core.channels import flange_share
from mbsrail.model import static_wheel_load
from mbsrail.physics.profile_contact import NPT, PT_G
from mbsrail.physics.speed import distance_travelled

LOW_PASS_HZ = 20.0
WINDOW_M = 2.0
STEP_M = 0.5
PERCENTILES = (0.15, 99.85)
FLANGE_ANGLE_CIRCULAR_DEG = 70.0  # the flange angle of the circular (seed) contact, Nadal's usual beta

Section = tuple[str, float, float]
# the checks of a section: (label, what the peak beside it is)
CHECKS = {"yq_2m": ("(Y/Q)2m per wheel", "|Y/Q|"), "nadal": ("(Y/Q)2m vs Nadal", "|Y/Q|"),
          "sum_y_2m": ("(ΣY)2m per wheelset", "|ΣY|"), "unloading": ("ΔQ/Q0 (Q at 0.15 %)", "ΔQ/Q0"),
          "y_qst": ("Y_qst (median)", "|Y|"), "q_qst": ("Q_qst (median)", "Q")}


def fmt(value: float, unit: str) -> str:
    """A check's number as the console and the messages show it (forces in kN)."""
    return f"{value / 1e3:.1f} kN" if unit == "N" else f"{value:.3f}"


@dataclass(frozen=True)
class Limits:
    """The limits of the checks (``output.safety`` in the scene; the defaults' sources there)."""

    yq_2m: float = 0.8
    sum_y_alpha: float = 1.0
    y_qst_N: float = 60e3
    q_qst_N: float = 145e3
    unloading: float = 0.6
    flange_angle_deg: float = FLANGE_ANGLE_CIRCULAR_DEG
    mu: float = 0.36


def nadal_limit(beta_rad: float, mu: float) -> float:
    """Nadal's limit of Y/Q for flange climbing, (tan beta - mu) / (1 + mu tan beta)."""
    tb = math.tan(beta_rad)
    return (tb - mu) / (1.0 + mu * tb)


def window_starts(s0: float, s1: float, window: float = WINDOW_M, step: float = STEP_M) -> np.ndarray:
    """Starts of the windows [a, a + window] inside [s0, s1], a = s0 + k step."""
    if not s1 - s0 >= window:
        return np.zeros(0)
    return s0 + step * np.arange(int(math.floor((s1 - s0 - window) / step + 1e-9)) + 1)


def _cumulative(x: np.ndarray, s: np.ndarray, e: np.ndarray) -> np.ndarray:
    """The integral from s[0] to each e of the piecewise-linear interpolant of (s, x)."""
    h = np.diff(s)
    c = np.concatenate([[0.0], np.cumsum(0.5 * h * (x[1:] + x[:-1]))])
    i = np.clip(np.searchsorted(s, e, side="right") - 1, 0, s.size - 2)
    d = e - s[i]
    slope = np.divide(x[i + 1] - x[i], h[i], out=np.zeros(e.size), where=h[i] > 0)
    return c[i] + x[i] * d + 0.5 * slope * d * d


def sliding_mean(x: np.ndarray, s: np.ndarray, window: float = WINDOW_M, step: float = STEP_M
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Means of x over the distance windows [a, a + window] (a from s[0] in ``step`` steps, every
    window inside the record): (window centres [m], means). The mean of a window is the exact
    integral of the signal's linear interpolation over it, divided by the window: a few samples
    per 2 m at speed, so a count of samples would be coarse; ``s`` non-decreasing."""
    s = np.asarray(s, float)
    x = np.asarray(x, float)
    if s.size < 2:
        return np.zeros(0), np.zeros(0)
    a = window_starts(float(s[0]), float(s[-1]), window, step)
    if a.size == 0:
        return a, a
    return a + 0.5 * window, (_cumulative(x, s, a + window) - _cumulative(x, s, a)) / window


def percentiles(x: np.ndarray, p: Sequence[float] = PERCENTILES) -> np.ndarray:
    """The percentiles ``p`` [%] of x, linear interpolation between the order statistics."""
    return np.percentile(np.asarray(x, float), list(p))


def _wheels(channels: dict[str, np.ndarray]) -> list[tuple[int, int]]:
    return [(j, k) for j in sorted(_numbers(channels, "wheelset", "/Y_sigma")) for k in (1, 2)]


def wheel_lateral_force(channels: dict[str, np.ndarray], j: int, k: int) -> np.ndarray:
    """Y of wheel k of wheelset j [N] with its share of the flange force (module docstring)."""
    w = f"wheelset{j}"
    return channels[f"{w}/wheel{k}/Y"] - flange_share(channels[f"{w}/Y_sigma"], k)


def _check(key: str, value: float, peak: float, where: str, limit: float, unit: str) -> dict[str, Any]:
    label, peak_of = CHECKS[key]
    return {"label": label, "value": float(value), "peak_of": peak_of, "peak": float(peak), "limit": float(limit),
            "where": where, "unit": unit, "pass": bool(value <= limit)}


def _worst(per: Mapping[str, Mapping[str, float]], key: str, peak_key: str) -> tuple[float, float, str]:
    where = max(per, key=lambda n: per[n][key])
    return per[where][key], max(v[peak_key] for v in per.values()), where


def assess(t: np.ndarray, channels: dict[str, np.ndarray], distance: np.ndarray, sections: Sequence[Section],
           Q0: float, limits: Limits = Limits(), start: int = 0) -> dict[str, Any]:
    """The checks per section on the samples from index ``start`` (after the transient); the
    20 Hz low-pass runs on the whole record, so the transient is its lead-in."""
    t = np.asarray(t, float)
    s_all = np.asarray(distance, float)
    fs = 1.0 / float(t[1] - t[0])
    fc = min(LOW_PASS_HZ, 0.45 * fs)
    nadal = nadal_limit(math.radians(limits.flange_angle_deg), limits.mu)
    sy_lim = limits.sum_y_alpha * prudhomme_limit_N(Q0)
    out: dict[str, Any] = {
        "method": (f"EN 14363 / UIC 518 processing: {fc:g} Hz zero-phase low-pass, {WINDOW_M:g} m sliding means "
                   f"in {STEP_M:g} m steps, {PERCENTILES[0]:g} / {PERCENTILES[1]:g} % percentiles, medians "
                   f"per section; peaks are the unfiltered extremes of the same samples"),
        "low_pass_hz": fc, "window_m": WINDOW_M, "step_m": STEP_M, "Q0_N": float(Q0),
        "flange_angle_deg": limits.flange_angle_deg, "nadal_mu": limits.mu,
        "limits": {"yq_2m": limits.yq_2m, "nadal": nadal, "sum_y_2m_N": sy_lim, "y_qst_N": limits.y_qst_N,
                   "q_qst_N": limits.q_qst_N, "unloading": limits.unloading}}
    if fc < LOW_PASS_HZ:
        out["note"] = f"the output rate {fs:g} Hz is below 2 x 20 Hz: the signals are not low-passed"
    forces = [x for n, x in channels.items() if n.endswith(("/Q", "/Y", "/Y_sigma"))]
    if not all(np.isfinite(x).all() for x in forces):
        return out | {"evaluated": False, "verdict": "not evaluated", "exceeded": [],
                      "message": "safety not evaluated: the wheel/rail forces hold NaN or infinite values"}
    sig: dict[str, dict[str, np.ndarray]] = {}  # per wheel / wheelset: raw and low-passed, after `start`
    for j, k in _wheels(channels):
        n = f"wheelset{j}/wheel{k}"
        yq = np.asarray(channels[f"{n}/Y_Q"], float)
        # a wheel off the rail (Q <= 0, Y/Q undefined) carries no force: its quotient counts as 0
        # in the means, and the unloading check judges it
        y, q = wheel_lateral_force(channels, j, k), np.asarray(channels[f"{n}/Q"], float)
        sig[n] = {"yq": yq[start:], "yq_lp": filters.low_pass(np.nan_to_num(yq, nan=0.0), fs, fc)[start:],
                  "y": y[start:], "y_lp": filters.low_pass(y, fs, fc)[start:],
                  "q": q[start:], "q_lp": filters.low_pass(q, fs, fc)[start:]}
    for j in sorted(_numbers(channels, "wheelset", "/Y_sigma")):
        sy = sum_y(channels, j)
        sig[f"wheelset{j}"] = {"sy": sy[start:], "sy_lp": filters.low_pass(sy, fs, fc)[start:]}
    s = s_all[start:]
    out["sections"] = {}
    exceeded: list[str] = []
    for name, s0, s1 in sections:
        sec = _section(sig, s, s0, s1, Q0, limits, nadal, sy_lim)
        out["sections"][name] = sec
        exceeded += [f"{c['label']} {fmt(c['value'], c['unit'])} > {fmt(c['limit'], c['unit'])} at {c['where']} "
                     f"(section {name}; instantaneous peak {c['peak_of']} {fmt(c['peak'], c['unit'])})"
                     for c in sec.get("checks", {}).values() if not c["pass"]]
    evaluated = [sec for sec in out["sections"].values() if sec["evaluated"]]
    out["evaluated"] = bool(evaluated)
    out["exceeded"] = exceeded
    if not evaluated:
        out["verdict"] = "not evaluated"
        out["message"] = "safety: " + "; ".join(sec["message"] for sec in out["sections"].values())
    elif exceeded:
        out["verdict"] = "limits exceeded"
        out["message"] = "safety (EN 14363 processed values): LIMITS EXCEEDED: " + "; ".join(exceeded)
    else:
        out["verdict"] = "within limits"
        out["message"] = "safety (EN 14363 processed values): within the limits in " + ", ".join(
            n for n, sec in out["sections"].items() if sec["evaluated"])
    return out


def _section(sig: dict[str, dict[str, np.ndarray]], s: np.ndarray, s0: float, s1: float, Q0: float, limits: Limits,
             nadal: float, sy_lim: float) -> dict[str, Any]:
    inside = (s >= s0) & (s <= s1)
    sec: dict[str, Any] = {"s_m": [float(s0), float(s1)]}
    if inside.sum() < 2 or window_starts(float(s[inside][0]), float(s[inside][-1])).size == 0:
        sec.update(evaluated=False, message=f"section from {s0:.0f} to {s1:.0f} m holds less than one "
                                            f"{WINDOW_M:g} m window of samples after the transient")
        return sec
    ss = s[inside]
    per_wheel: dict[str, dict[str, float]] = {}
    per_ws: dict[str, dict[str, float]] = {}
    for n, d in sig.items():
        if "sy" in d:
            _, m = sliding_mean(d["sy_lp"][inside], ss)
            per_ws[n] = {"sum_y_2m_N": float(np.max(np.abs(percentiles(m)))),
                         "sum_y_peak_N": float(np.max(np.abs(d["sy"][inside])))}
            continue
        _, m = sliding_mean(d["yq_lp"][inside], ss)
        q_lo = float(percentiles(d["q_lp"][inside], (PERCENTILES[0],))[0])
        q_raw_min = float(np.min(d["q"][inside]))
        yq_raw = d["yq"][inside]
        per_wheel[n] = {
            "yq_2m": float(np.max(np.abs(percentiles(m)))),
            "yq_peak": float(np.nanmax(np.abs(yq_raw))) if np.isfinite(yq_raw).any() else math.inf,
            "q_min_N": q_lo, "q_min_peak_N": q_raw_min,
            "unloading": (Q0 - q_lo) / Q0, "unloading_peak": (Q0 - q_raw_min) / Q0,
            "y_qst_N": float(abs(np.median(d["y_lp"][inside]))), "y_peak_N": float(np.max(np.abs(d["y"][inside]))),
            "q_qst_N": float(np.median(d["q_lp"][inside])), "q_peak_N": float(np.max(d["q"][inside])),
            "samples_off_rail": int(np.count_nonzero(~np.isfinite(yq_raw)))}
    checks = {
        "yq_2m": _check("yq_2m", *_worst(per_wheel, "yq_2m", "yq_peak"), limits.yq_2m, "-"),
        "nadal": _check("nadal", *_worst(per_wheel, "yq_2m", "yq_peak"), nadal, "-"),
        "sum_y_2m": _check("sum_y_2m", *_worst(per_ws, "sum_y_2m_N", "sum_y_peak_N"), sy_lim, "N"),
        "unloading": _check("unloading", *_worst(per_wheel, "unloading", "unloading_peak"), limits.unloading, "-"),
        "y_qst": _check("y_qst", *_worst(per_wheel, "y_qst_N", "y_peak_N"), limits.y_qst_N, "N"),
        "q_qst": _check("q_qst", *_worst(per_wheel, "q_qst_N", "q_peak_N"), limits.q_qst_N, "N"),
    }
    sec.update(evaluated=True, windows=int(window_starts(float(ss[0]), float(ss[-1])).size), checks=checks,
               verdict="within limits" if all(c["pass"] for c in checks.values()) else "limits exceeded",
               wheels=per_wheel, wheelsets=per_ws)
    return sec


def flange_angle_deg(scene, model) -> tuple[float, str]:
    """beta for Nadal: ``output.safety.flange_angle_deg`` if set, else :func:`model_flange_angle_deg`."""
    cfg = scene.output.safety
    if cfg.flange_angle_deg is not None:
        return cfg.flange_angle_deg, "output.safety.flange_angle_deg"
    return model_flange_angle_deg(model)


def model_flange_angle_deg(model) -> tuple[float, str]:
    """beta for Nadal from the model's contact: with ``contact.geometry: profiles`` the steepest
    contact angle of its contact table (the flange's); else 70 deg."""
    tab = getattr(model.contact, "tab", None)
    if tab is not None:
        gamma = np.asarray(tab)[:, [p * NPT + PT_G for p in range(4)]]
        return float(np.degrees(np.max(np.abs(gamma)))), "the steepest contact angle of the profiles' contact table"
    return FLANGE_ANGLE_CIRCULAR_DEG, "70 deg, the usual flange angle of the circular contact"


def run_sections(route_sections: list[dict] | None, s_start: float, s_end: float) -> list[Section]:
    """The sections of the route (``model.derived["route_sections"]``) the run covers between
    s_start (the end of the transient) and s_end, by the leading wheelset's position; the whole
    record is one section "straight" on straight track, and the track beyond the route's end
    (which keeps its last curvature and cant) is a section of its own."""
    if not route_sections:
        return [("straight", s_start, s_end)]
    out: list[Section] = []
    for sec in route_sections:
        a, b = max(sec["s_start_m"], s_start), min(sec["s_end_m"], s_end)
        if b > a:
            out.append((sec["name"], a, b))
    last = route_sections[-1]["s_end_m"]
    if s_end > max(last, s_start):
        out.append(("beyond the route", max(last, s_start), s_end))
    return out


def assess_run(scene, model, result, warnings: list[str], sections: Sequence[Section] | None = None) -> dict:
    """:func:`assess` on a finished run (the summary's ``safety`` entry); every exceeded limit is
    appended to ``warnings``. Never fails the run: an error in the assessment is reported in it."""

    try:
        t = result.t
        start = int(np.searchsorted(t, scene.simulation.transient - 1e-12))
        if t.size < 2 or t.size - start < 2:
            return {"evaluated": False, "verdict": "not evaluated",
                    "message": "safety: the run is too short after the transient"}
        cfg = scene.output.safety
        beta, beta_src = flange_angle_deg(scene, model)
        mu = cfg.nadal_mu if cfg.nadal_mu is not None else scene.contact.mu
        limits = Limits(yq_2m=cfg.yq_2m_max, sum_y_alpha=cfg.sum_y_alpha, y_qst_N=cfg.y_qst_max,
                        q_qst_N=cfg.q_qst_max, unloading=cfg.unloading_max, flange_angle_deg=beta, mu=mu)
        Q0 = model.derived.get("Q_0_N") or scene.contact.Q_0
        if Q0 is None:

            Q0 = static_wheel_load(scene.vehicle)
        s = distance_travelled(scene.speed, scene.track.speed_law, t)
        sections = sections or run_sections(model.derived.get("route_sections"), float(s[start]), float(s[-1]))
        out = assess(t, result.channels, s, sections, Q0, limits, start)
        out["flange_angle_source"] = beta_src
    except Exception as exc:  # the assessment must not cost the user the run
        return {"evaluated": False, "verdict": "not evaluated", "message": f"safety not evaluated: {exc}"}
    if out["exceeded"]:
        warnings.append(out["message"])
    return out
