"""Running-stability (instability) criteria of EN 14363 / UIC 518 on a run (DOMAIN.md sec. 5.4,
the commonly cited forms; not checked against the standard's text).

- Track-shift force per wheelset, Sigma Y = Y_1 + Y_2 - Y_sigma: the lateral forces of the two
  wheels (creep plus normal-force components, channels ``wheelset<j>/wheel<k>/Y``) and the flange
  force, which acts on the wheelset as -Y_sigma (seed eq. 3.3a; ``wheelset<j>/Y_sigma`` is
  positive when wheel 1's flange, on the +y side, touches). Band-passed f0 +- 2 Hz around the
  hunting frequency f0, sliding r.m.s. over 100 m in 10 m steps, against half the Prud'homme
  limit, (10 + 2 Q0/3 [kN]) / 2 (24.2 kN for the seed's vehicle).
- Bogie-frame lateral acceleration at the frame centre (second derivative of the bogie's y; the
  centre is the frame's CoM, so roll and yaw do not enter there), same filter and windows,
  against (12 - m+/5) / 2 m/s^2, m+ the bogie mass in t (frame and two wheelsets).

Pure functions of arrays and of the model's :class:`~mbsrail.model.CriteriaSettings`;
:func:`assess` applies them to a run's channels, :func:`assess_spectrum` to a stationary
response. The band's centre f0 comes from the caller (the linearisation is the engine's, its
modes are named by :func:`mbsrail.analyses.modes.hunting_frequency`), asked only when the
settings give none and the record is long enough.
"""
from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from mbsrail.analyses import filters
from mbsrail.physics.speed import evaluate as speed_evaluate

if TYPE_CHECKING:
    from mbsrail.model import CriteriaSettings, Model

WINDOW_M = 100.0
STEP_M = 10.0
BAND_HZ = 2.0


def prudhomme_limit_N(Q0: float) -> float:
    """The Prud'homme limit of the track-shift force, 10 kN + 2 Q0/3 [N] (Q0 the static wheel
    load; 2 Q0 the axle load)."""
    return 10e3 + 2.0 * Q0 / 3.0


def prudhomme_rms_limit_N(Q0: float) -> float:
    """Half the Prud'homme limit [N]: the sliding-r.m.s. limit of Sigma Y."""
    return 0.5 * prudhomme_limit_N(Q0)


def bogie_acc_rms_limit(m_plus_kg: float) -> float:
    """(12 - m+/5) / 2 [m/s^2], m+ in t."""
    return 0.5 * (12.0 - m_plus_kg / 1000.0 / 5.0)


def _numbers(channels: dict, kind: str, suffix: str) -> list[int]:
    """The numbers j of the channels "<kind><j><suffix>" present (the vehicle's wheelsets or bogies)."""
    pat = re.compile(rf"{kind}(\d+){re.escape(suffix)}")
    return [int(m.group(1)) for m in map(pat.fullmatch, channels) if m]


def sum_y(channels: dict, j: int) -> np.ndarray:
    """Sigma Y of wheelset j = 1..4 [N]: Y_1 + Y_2 - Y_sigma (see the module docstring)."""
    w = f"wheelset{j}"
    return channels[f"{w}/wheel1/Y"] + channels[f"{w}/wheel2/Y"] - channels[f"{w}/Y_sigma"]


def band_pass(x: np.ndarray, fs: float, f0: float, half_band: float = BAND_HZ, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth band-pass f0 +- half_band [Hz] (:func:`mbsrail.analyses.filters.band_pass`),
    the lower edge kept above 0.1 Hz and the upper below 0.45 fs."""
    return filters.band_pass(x, fs, max(0.1, f0 - half_band), min(f0 + half_band, 0.45 * fs), order)


def sliding_rms(x: np.ndarray, s: np.ndarray, window: float = WINDOW_M, step: float = STEP_M
                ) -> tuple[np.ndarray, np.ndarray]:
    """R.m.s. of x over windows [s0, s0 + window) of the travelled distance s (increasing), s0
    from s[0] in ``step`` steps, every window lying wholly inside the record. Returns (window
    starts [m], r.m.s.); empty when the record is shorter than one window. Uses cumulative sums
    (one pass), so the windows need not hold equal sample counts (variable speed)."""
    s = np.asarray(s, float)
    if s.size < 2 or s[-1] - s[0] < window:
        return np.zeros(0), np.zeros(0)
    starts = s[0] + step * np.arange(int(math.floor((s[-1] - s[0] - window) / step + 1e-9)) + 1)
    c = np.concatenate([[0.0], np.cumsum(np.asarray(x, float) ** 2)])
    i0 = np.searchsorted(s, starts, side="left")
    i1 = np.searchsorted(s, starts + window, side="left")
    n = np.maximum(i1 - i0, 1)
    return starts, np.sqrt((c[i1] - c[i0]) / n)


def second_derivative(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.gradient(np.gradient(y, t), t)


def first_exceedance(starts: np.ndarray, values: np.ndarray, limit: float) -> float | None:
    over = np.flatnonzero(values > limit)
    return float(starts[over[0]]) if over.size else None


def _limits(cfg: CriteriaSettings) -> tuple[float, float]:
    """(Sigma Y limit [N], bogie-frame acceleration limit [m/s^2]): the settings', or the standard's."""
    sy = cfg.sum_y_limit_kN * 1e3 if cfg.sum_y_limit_kN is not None else prudhomme_rms_limit_N(cfg.Q0)
    acc = cfg.bogie_acc_limit if cfg.bogie_acc_limit is not None else bogie_acc_rms_limit(cfg.m_plus_kg)
    return sy, acc


def assess(cfg: CriteriaSettings, t: np.ndarray, channels: dict, distance: np.ndarray,
           hunting: Callable[[], float]) -> dict:
    """Both criteria on a run's channels after the transient; ``distance`` the travelled distance
    at each sample [m]; ``hunting()`` the band's centre f0 [Hz] unless the settings give it."""
    sy_lim, acc_lim = _limits(cfg)
    out: dict = {"sum_y_rms_limit_N": sy_lim, "bogie_acc_rms_limit_m_s2": acc_lim,
                 "window_m": cfg.window_m, "step_m": cfg.step_m}
    keep = t >= cfg.transient - 1e-12
    if keep.sum() < 16 or t.size < 2:
        out.update(evaluated=False, message="instability criteria: the run is too short after the transient")
        return out
    f0 = cfg.hunting_frequency_hz or hunting()
    out["f0_hz"] = f0
    fs = 1.0 / float(t[1] - t[0])
    tt, s = t[keep], distance[keep]
    if s[-1] - s[0] < cfg.window_m:
        out.update(evaluated=False, message=f"instability criteria: less than one {cfg.window_m:g} m window "
                                            f"after the transient ({s[-1] - s[0]:.0f} m)")
        return out
    first: list[tuple[float, str]] = []
    sy: dict[str, dict[str, Any]] = {}  # max_sliding_rms_N: float, first_exceeded_at_m: float | None
    for j in _numbers(channels, "wheelset", "/Y_sigma"):
        starts, r = sliding_rms(band_pass(sum_y(channels, j)[keep], fs, f0), s, cfg.window_m, cfg.step_m)
        x_first = first_exceedance(starts, r, sy_lim)
        sy[f"wheelset{j}"] = {"max_sliding_rms_N": float(r.max()), "first_exceeded_at_m": x_first}
        if x_first is not None:
            first.append((x_first, f"Sigma Y of wheelset {j}"))
    acc: dict[str, dict[str, Any]] = {}
    for i in _numbers(channels, "bogie", "/y"):  # none on a two-axle vehicle: the criterion is Sigma Y alone
        a = second_derivative(channels[f"bogie{i}/y"][keep], tt)
        starts, r = sliding_rms(band_pass(a, fs, f0), s, cfg.window_m, cfg.step_m)
        x_first = first_exceedance(starts, r, acc_lim)
        acc[f"bogie{i}"] = {"max_sliding_rms_m_s2": float(r.max()), "first_exceeded_at_m": x_first}
        if x_first is not None:
            first.append((x_first, f"bogie {i} frame acceleration"))
    out.update(evaluated=True, sum_y=sy, bogie_acceleration=acc, stable=not first)
    worst_sy = max(d["max_sliding_rms_N"] for d in sy.values())
    worst_acc = max((d["max_sliding_rms_m_s2"] for d in acc.values()), default=0.0)
    frame = f"bogie frame {worst_acc:.2f} <= {acc_lim:.2f} m/s²" if acc else "no bogie frames"
    if first:
        x, what = min(first)
        out["unstable_from_m"] = x
        out["message"] = (f"unstable from x = {x:.0f} m (EN 14363 criterion: {what} sliding r.m.s. over "
                          f"{cfg.window_m:g} m, band {f0:.2f} +- 2 Hz, above its limit)")
    else:
        out["message"] = (f"running stability: below the EN 14363 limits (Sigma Y sliding r.m.s. max "
                          f"{worst_sy / 1e3:.2f} kN <= {sy_lim / 1e3:.1f} kN; {frame}; f0 = {f0:.2f} Hz)")
    return out


def assess_spectrum(cfg: CriteriaSettings, f: np.ndarray, psd: dict, weights: np.ndarray,
                    hunting: Callable[[], float]) -> dict:
    """The same criteria for the frequency engine's stationary response: the r.m.s. of Sigma Y and
    of the bogie-frame acceleration in the band f0 +- 2 Hz, integrated from their one-sided PSDs
    (``weights``: the quadrature weights on ``f``). It is what the sliding r.m.s. of a long run
    tends to, not its worst window, so a margin remains to be judged by the reader."""
    sy_lim, acc_lim = _limits(cfg)
    f0 = cfg.hunting_frequency_hz or hunting()
    band = np.abs(np.asarray(f) - f0) <= BAND_HZ
    w = np.asarray(weights) * band

    def band_rms(name: str) -> float:
        return float(np.sqrt(max(float(w @ psd[name]), 0.0)))

    sy = {f"wheelset{j}": {"band_rms_N": band_rms(f"wheelset{j}/sum_Y")} for j in _numbers(psd, "wheelset", "/sum_Y")}
    acc = {f"bogie{i}": {"band_rms_m_s2": band_rms(f"bogie{i}/a_y")} for i in _numbers(psd, "bogie", "/a_y")}
    worst_sy = max(d["band_rms_N"] for d in sy.values())
    worst_acc = max((d["band_rms_m_s2"] for d in acc.values()), default=0.0)
    frame = f"bogie frame {worst_acc:.2f} vs {acc_lim:.2f} m/s²" if acc else "no bogie frames"
    stable = worst_sy <= sy_lim and worst_acc <= acc_lim
    return {"evaluated": True, "method": "stationary band r.m.s. from the spectra", "f0_hz": f0,
            "sum_y_rms_limit_N": sy_lim, "bogie_acc_rms_limit_m_s2": acc_lim, "sum_y": sy,
            "bogie_acceleration": acc, "stable": stable,
            "message": (f"running stability ({'below' if stable else 'ABOVE'} the EN 14363 limits, stationary "
                        f"band r.m.s.): Sigma Y {worst_sy / 1e3:.2f} kN vs {sy_lim / 1e3:.1f} kN; {frame}; "
                        f"f0 = {f0:.2f} Hz")}


def assess_run(model: Model, result, warnings: list[str], hunting: Callable[[], float]) -> dict:
    """:func:`assess` on a finished run of ``model`` (the summary's ``instability`` entry); an
    exceedance is appended to ``warnings``. Never fails the run: an error in the assessment is
    reported in it."""
    try:
        distance = speed_evaluate(model.law, result.t)[0]
        out = assess(model.criteria, result.t, result.channels, distance, hunting)
    except Exception as exc:  # the criteria must not cost the user the run
        return {"evaluated": False, "message": f"instability criteria not evaluated: {exc}"}
    if out.get("unstable_from_m") is not None:
        warnings.append(out["message"])
    return out
