"""Equivalent conicity tan(gamma_e)(y_hat) from a rolling-radius difference Delta r(y).

Two methods (PROFILES.md sec. 3; EN 15302):

- :func:`conicity_en15302`, the standard's Annex B integration method. Klingel's free wheelset
  e r0 y'' = -Delta r(y) has the first integral (e r0 / 2) y'^2 + S(y) = C with
  S(y) = int_{y0}^{y} Delta r; the turning points y1 < y0 < y2 have S = C and the amplitude is
  y_hat = (y2 - y1)/2. The wavelength is lambda = 2 int_{y1}^{y2} dy / y' and tan(gamma_e) =
  2 pi^2 e r0 / lambda^2, in which e r0 cancels: tan(gamma_e) = pi^2 / J^2 with
  J = int_{y1}^{y2} dy / sqrt(C - S(y)). The integral is taken with y = yc + y_hat sin(theta),
  which removes the turning-point singularities, by Gauss-Legendre quadrature.
  Delta r is interpolated by PCHIP (shape preserving: no overshoot at the jumps of a contact
  table) and S is its exact antiderivative.
- :func:`conicity_harmonic`, harmonic linearisation about y0:
  tan(gamma_e) = 1/(2 pi y_hat) int_0^{2 pi} Delta r(y0 + y_hat sin theta) sin theta d theta.

For a cone of slope t (Delta r = 2 t y) both give t. ``y`` and ``dr`` in the same unit.
"""
from __future__ import annotations

import functools
import math

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import brentq

from mbsrail.errors import InputError

AMPLITUDES_MM = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0)  # the amplitudes a conicity table is given at

AMPLITUDES_MM = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0)  # wheelset amplitudes y_hat reported by a geometry table


class ConicityError(InputError):
    """Delta r does not allow the requested amplitude (no zero, wrong sign, data too short)."""


def _prepare(y, dr):
    y = np.asarray(y, float).ravel()
    dr = np.asarray(dr, float).ravel()
    if y.shape != dr.shape or y.size < 4:
        raise ConicityError(f"Delta r needs one value per y, at least 4 (got {dr.size} values for {y.size} y)")
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(dr))):
        raise ConicityError("Delta r or y has non-finite values")
    order = np.argsort(y, kind="stable")
    y, dr = y[order], dr[order]
    keep = np.concatenate([[True], np.diff(y) > 0])
    y, dr = y[keep], dr[keep]
    p = PchipInterpolator(y, dr, extrapolate=False)
    # y0: the zero of Delta r nearest the middle of the data
    sgn = np.sign(dr)
    cross = np.flatnonzero(sgn[:-1] * sgn[1:] <= 0)
    if cross.size == 0:
        raise ConicityError("Delta r has no zero: the wheelset has no central position")
    mid = 0.5 * (y[0] + y[-1])
    i = cross[np.argmin(np.abs(y[cross] - mid))]
    if dr[i] == 0.0:
        y0 = float(y[i])
    elif dr[i + 1] == 0.0:
        y0 = float(y[i + 1])
    else:
        y0 = brentq(lambda t: float(p(t)), y[i], y[i + 1], xtol=1e-15 * max(1.0, abs(y[i])))
    return y, p, y0


@functools.lru_cache(maxsize=4)  # leggauss(400) costs ~0.5 s: once per process
def _gauss(n: int):
    x, w = np.polynomial.legendre.leggauss(n)
    return x * (math.pi / 2), w * (math.pi / 2)  # on [-pi/2, pi/2]


def conicity_en15302(y, dr, amplitudes, n_quad: int = 400) -> np.ndarray:
    """EN 15302 Annex B tan(gamma_e) at each amplitude y_hat (same unit as y)."""
    y, p, y0 = _prepare(y, dr)
    S = p.antiderivative()
    S0 = float(S(y0))

    def s_of(t):
        return S(t) - S0

    ymin, ymax = float(y[0]), float(y[-1])
    if not (float(s_of(ymax)) > 0 and float(s_of(ymin)) > 0):
        raise ConicityError("Delta r does not rise on both sides of its zero (not a restoring wheelset)")
    # S on a fine grid, each side made monotone (Delta r keeps its sign there), for the inverse
    # S^-1(C) on either side: a table look-up polished by Newton steps (S' = Delta r)
    yl = np.linspace(ymin, y0, 4001)
    yr = np.linspace(y0, ymax, 4001)
    Sl = np.maximum.accumulate(s_of(yl)[::-1])  # increasing from y0 outward
    Sr = np.maximum.accumulate(s_of(yr))

    def inverse(C, grid, Sg, lo, hi):
        t = float(np.interp(C, Sg, grid))
        for _ in range(4):
            d = float(p(t))
            if d == 0.0:
                break
            t = min(max(t - (float(s_of(t)) - C) / d, lo), hi)
        return t

    def turning(C):
        return inverse(C, yl[::-1], Sl, ymin, y0), inverse(C, yr, Sr, y0, ymax)

    Cmax = min(Sl[-1], Sr[-1])
    th, wq = _gauss(n_quad)
    out = []
    for a in np.atleast_1d(np.asarray(amplitudes, float)):
        y1m, y2m = turning(Cmax)
        if (y2m - y1m) / 2 < a:
            raise ConicityError(
                f"amplitude {a:g} needs Delta r beyond the data ({ymin:g} .. {ymax:g}): at most {(y2m - y1m) / 2:.4g}"
            )
        C = brentq(lambda c, a=a: (lambda t: (t[1] - t[0]) / 2 - a)(turning(c)), 0.0, Cmax, xtol=1e-300, rtol=1e-13)
        y1, y2 = turning(C)
        yc, ah = 0.5 * (y1 + y2), 0.5 * (y2 - y1)
        yy = yc + ah * np.sin(th)
        q = np.maximum(C - s_of(yy), 1e-300)
        J = float(np.sum(wq * ah * np.cos(th) / np.sqrt(q)))
        out.append(math.pi**2 / J**2)
    return np.array(out)


def conicity_harmonic(y, dr, amplitudes, n: int = 2048) -> np.ndarray:
    """Harmonic linearisation of Delta r about its zero at each amplitude."""
    y, p, y0 = _prepare(y, dr)
    th = (np.arange(n) + 0.5) * (2 * math.pi / n)
    out = []
    for a in np.atleast_1d(np.asarray(amplitudes, float)):
        yy = y0 + a * np.sin(th)
        if yy.min() < y[0] or yy.max() > y[-1]:
            raise ConicityError(f"amplitude {a:g} needs Delta r beyond the data ({y[0]:g} .. {y[-1]:g})")
        out.append(float(np.mean(p(yy) * np.sin(th))) / a)  # (1/(2 pi a)) * 2 pi * mean
    return np.array(out)
