"""Hertz contact ellipse of the wheel/rail contact (DOMAIN.md sec. 3).

The semi-axes scale with N^(1/3) and their ratio depends only on the curvatures, so the model
precomputes ``a = ca * N^(1/3)``, ``b = cb * N^(1/3)`` once per scene (the profile curvatures of
the seed's linearised geometry are constant).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk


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


def hertz_coefficients(r_0: float, rho_w: float, rho_r: float, E: float, nu: float) -> HertzCoefficients:
    """Exact Hertz solution through the complete elliptic integrals K(e), E(e) (scipy's m = e^2)."""
    A, B = curvatures(r_0, rho_w, rho_r)
    a_small, b_big = min(A, B), max(A, B)
    e_star = E / (2.0 * (1.0 - nu**2))  # identical wheel and rail steel
    ratio = b_big / a_small

    def f(m: float) -> float:  # B_big/A_small as a function of m = e^2 minus the target
        K, Ee = ellipk(m), ellipe(m)
        return (Ee / (1.0 - m) - K) / (K - Ee) - ratio

    if abs(ratio - 1.0) < 1e-12:
        major = np.cbrt(3.0 / (8.0 * e_star * A))  # circle: r^3 = 3 N R / (4 E*), R = 1/(2A)
        return HertzCoefficients(major, major)
    m = brentq(f, 1e-14, 1.0 - 1e-14, xtol=1e-15, rtol=1e-15, maxiter=500)
    K, Ee = ellipk(m), ellipe(m)
    major = np.cbrt(3.0 * (K - Ee) / (2.0 * np.pi * e_star * m * a_small))
    minor = major * np.sqrt(1.0 - m)
    # the major axis lies along the direction of the smaller curvature
    if A <= B:
        return HertzCoefficients(ca=major, cb=minor)
    return HertzCoefficients(ca=minor, cb=major)
