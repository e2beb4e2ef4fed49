"""Hertz contact ellipse of the wheel/rail contact (DOMAIN.md sec. 3).

The semi-axes scale with N^(1/3) and their ratio depends only on the curvatures, so the model
precomputes ``a = ca * N^(1/3)``, ``b = cb * N^(1/3)`` once per scene (the profile curvatures of
the seed's linearised geometry are constant).
"""
from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np


class HertzCoefficients(NamedTuple):
    ca: float  # a = ca * N**(1/3): longitudinal semi-axis [m N^-1/3]
    cb: float  # b = cb * N**(1/3): lateral semi-axis [m N^-1/3]

    def semi_axes(self, normal_force: float) -> tuple[float, float]:
        n3 = np.cbrt(normal_force)
        return self.ca * n3, self.cb * n3


def curvatures(r_0: float, rho_w: float, rho_r: float) -> tuple[float, float]:
    """Relative curvatures A (rolling direction) and B (lateral) of the gap h = A x^2 + B y^2.

    Straight rail, wheel of radius r_0; concave (hollow) wheel profile of radius rho_w against a
    rail head of radius rho_r, as implied by the (rho_w - rho_r) terms of seed eqs 3.7/3.10/3.13.
    """
    A = 0.5 / r_0
    B = 0.5 * (1.0 / rho_r - 1.0 / rho_w)
    if B <= 0:
        raise ValueError(f"rho_r ({rho_r}) must be smaller than rho_w ({rho_w}) for a concave wheel profile")
    return A, B


def ellipke(m: float) -> tuple[float, float]:
    """Complete elliptic integrals K(m), E(m) (parameter m = e^2) by the arithmetic-geometric mean
    (Abramowitz & Stegun 17.6): quadratic convergence to rounding in a handful of steps, and no
    scipy import (0.2 s) on the way to a run's first result."""
    a, b = 1.0, math.sqrt(1.0 - m)
    s, w = 0.5 * m, 0.5  # sum of 2^(n-1) c_n^2, c_0^2 = m
    for _ in range(40):
        c = 0.5 * (a - b)
        a, b = 0.5 * (a + b), math.sqrt(a * b)
        w *= 2.0
        s += w * c * c
        if abs(c) <= 1e-17 * a:
            break
    K = math.pi / (2.0 * a)
    return K, K * (1.0 - s)


def ellipke_array(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`ellipke` elementwise on an array of m in [0, 1), the same AGM iteration."""
    m = np.asarray(m, dtype=float)
    a, b = np.ones_like(m), np.sqrt(1.0 - m)
    s, w = 0.5 * m, 0.5
    for _ in range(40):
        c = 0.5 * (a - b)
        a, b = 0.5 * (a + b), np.sqrt(a * b)
        w *= 2.0
        s = s + w * c * c
        if np.all(np.abs(c) <= 1e-17 * a):
            break
    K = np.pi / (2.0 * a)
    return K, K * (1.0 - s)


def _root_increasing(f, lo: float, hi: float) -> float:
    """The root of an increasing function in [lo, hi] by bisection, to the last bit."""
    if f(lo) > 0.0 or f(hi) < 0.0:
        raise ValueError("no Hertz ellipse for these curvatures (ellipse ratio beyond 1e7)")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if f(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@functools.lru_cache(maxsize=256)  # a pure function of five floats, asked again for every run of a study
def hertz_coefficients(r_0: float, rho_w: float, rho_r: float, E: float, nu: float) -> HertzCoefficients:
    """Exact Hertz solution through the complete elliptic integrals K(e), E(e) (m = e^2)."""
    A, B = curvatures(r_0, rho_w, rho_r)
    a_small, b_big = min(A, B), max(A, B)
    e_star = E / (2.0 * (1.0 - nu**2))  # identical wheel and rail steel
    ratio = b_big / a_small

    def f(m: float) -> float:  # B_big/A_small as a function of m = e^2 minus the target
        K, Ee = ellipke(m)
        return (Ee / (1.0 - m) - K) / (K - Ee) - ratio

    if abs(ratio - 1.0) < 1e-12:
        major = np.cbrt(3.0 / (8.0 * e_star * A))  # circle: r^3 = 3 N R / (4 E*), R = 1/(2A)
        return HertzCoefficients(major, major)
    m = _root_increasing(f, 1e-14, 1.0 - 1e-14)
    K, Ee = ellipke(m)
    major = np.cbrt(3.0 * (K - Ee) / (2.0 * np.pi * e_star * m * a_small))
    minor = major * np.sqrt(1.0 - m)
    # the major axis lies along the direction of the smaller curvature
    if A <= B:
        return HertzCoefficients(ca=major, cb=minor)
    return HertzCoefficients(ca=minor, cb=major)
