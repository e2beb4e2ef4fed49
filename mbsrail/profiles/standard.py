"""The standard profiles from their definitions: the S1002 wheel (h28/e32.5) and the 60E1
(UIC60) rail, both in millimetres as defined and as :class:`~.core.Profile` in metres.

S1002: sections A-H with the coefficients of PROFILES.md sec. 1 [NET] (S toward the field side,
F the radius offset, F > 0 toward the flange tip; flange back at S = -70).
60E1: the head arcs R300 / R80 / R13 and the 1:20 side of PROFILES.md sec. 2 (un-canted, |y|
from the rail axis, z down from the crown). The arc centres are recomputed from the crown and
the stated lateral centre positions so that the arcs are exactly tangent (centre distances
220 and 67); the results match the rounded table to 1e-3 mm.
"""
from __future__ import annotations

import math

import numpy as np

from mbsrail.profiles.core import Profile, make_profile

# --- S1002 -------------------------------------------------------------------------------------
_B = (0.0, 3.358537058e-02, 1.565681624e-03, 2.810427944e-05, 5.844240864e-08,
      1.562379023e-08, 5.309217349e-15, 5.957839843e-12, 2.646656573e-13)
_B_SIGN = (1, -1, 1, -1, 1, -1, 1, -1, 1)  # F = AB - BB S + CB S^2 - DB S^3 + ...
_C = (4.320221063e03, 1.038384026e03, 1.065501873e02, 6.051367875, 2.054332446e-01,
      4.169739389e-03, 4.687195829e-05, 2.252755540e-07)
S_AB, S_BC, S_CD, S_DE, S_EF, S_FG, S_GH, S_END = (
    32.15796, -26.0, -35.0, -38.426669071, -39.764473993, -49.662510381, -62.764705882, -70.0)
S_START = 60.0


def _circle_lower(S, a, b, c):  # a - sqrt(b^2 - (S + c)^2)
    return a - np.sqrt(np.maximum(b * b - (S + c) ** 2, 0.0))


def _circle_upper(S, a, b, c):  # a + sqrt(b^2 - (S + c)^2)
    return a + np.sqrt(np.maximum(b * b - (S + c) ** 2, 0.0))


def s1002_F(S) -> np.ndarray:
    """S1002 radius offset F(S) [mm] for S in [-70, 60] mm (PROFILES.md sec. 1)."""
    S = np.asarray(S, dtype=float)
    if np.any((S < S_END - 1e-9) | (S > S_START + 1e-9)):
        raise ValueError("S1002 is defined for -70 <= S <= 60 mm")
    F = np.empty_like(S)
    a = S >= S_AB
    F[a] = 1.364323640 - 0.066666667 * S[a]
    b = (S < S_AB) & (S >= S_BC)
    Sb = S[b]
    F[b] = sum(sg * k * Sb**n for n, (sg, k) in enumerate(zip(_B_SIGN, _B)))
    c = (S < S_BC) & (S >= S_CD)
    Sc = S[c]
    F[c] = -sum(k * Sc**n for n, k in enumerate(_C))
    d = (S < S_CD) & (S >= S_DE)
    F[d] = _circle_lower(S[d], 16.446, 13.0, 26.210665)
    e = (S < S_DE) & (S >= S_EF)
    F[e] = -93.576667419 - 2.747477419 * S[e]
    f = (S < S_EF) & (S >= S_FG)
    F[f] = _circle_upper(S[f], 8.834924130, 20.0, 58.558326413)
    g = (S < S_FG) & (S >= S_GH)
    F[g] = _circle_upper(S[g], 16.0, 12.0, 55.0)
    h = S < S_GH
    F[h] = _circle_upper(S[h], 9.519259302, 20.5, 49.5)
    return F


def s1002(step_mm: float = 0.05) -> Profile:
    """The S1002 wheel as a Profile (metres; y = S, z = F). The flange back (vertical at
    S = -70, never in contact with the rail) lies beyond the usable, not steeper than 80 deg part."""
    S = np.linspace(S_END, S_START, int(round((S_START - S_END) / step_mm)) + 1)
    return make_profile(S * 1e-3, s1002_F(S) * 1e-3, "wheel", "S1002")


# --- 60E1 -------------------------------------------------------------------------------------
R_CROWN, R_SHOULDER, R_CORNER = 300.0, 80.0, 13.0
Y_SHOULDER, Y_CORNER = 7.700, 23.016
SIDE_SLOPE = 1.0 / 20.0   # dy/dz of the side below the corner (outward)
Z_SIDE_END = 37.5


def _e60_geometry():
    zc1 = R_CROWN
    zc2 = zc1 - math.sqrt((R_CROWN - R_SHOULDER) ** 2 - Y_SHOULDER**2)
    zc3 = zc2 - math.sqrt((R_SHOULDER - R_CORNER) ** 2 - (Y_CORNER - Y_SHOULDER) ** 2)
    # the contact point of internally tangent circles lies beyond the small centre, seen from
    # the large one: P = C_a + r_a (C_b - C_a)/|C_b - C_a|, with z measured down (centres below)
    def tangent_point(yc_a, zc_a, r_a, yc_b, zc_b):
        dy, dz = yc_b - yc_a, zc_b - zc_a
        n = math.hypot(dy, dz)
        return yc_a + r_a * dy / n, zc_a + r_a * dz / n
    y12, z12 = tangent_point(0.0, zc1, R_CROWN, Y_SHOULDER, zc2)
    y23, z23 = tangent_point(Y_SHOULDER, zc2, R_SHOULDER, Y_CORNER, zc3)
    # side line tangent to R13 where dz/dy = 1/SIDE_SLOPE
    k = 1.0 / SIDE_SLOPE
    y34 = Y_CORNER + R_CORNER * k / math.sqrt(1 + k * k)
    z34 = zc3 - R_CORNER / math.sqrt(1 + k * k)
    return dict(zc=(zc1, zc2, zc3), y12=y12, z12=z12, y23=y23, z23=z23, y34=y34, z34=z34)


E60 = _e60_geometry()


def e60_points(ds_mm: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """60E1 head, un-canted, as points (y, z) [mm] from one 1:20 side to the other, spaced
    about ``ds_mm`` along the contour (dense where the flank is steep)."""
    g = E60
    zc1, zc2, zc3 = g["zc"]
    # the half from the axis outward, parametrised by the tangent angle t (dz/dy = tan t)
    parts = []
    t12 = math.atan2(g["y12"], zc1 - g["z12"])
    t23 = math.atan2(g["y23"] - Y_SHOULDER, zc2 - g["z23"])
    t34 = math.atan(1.0 / SIDE_SLOPE)
    for (yc, zc, R, t0, t1) in ((0.0, zc1, R_CROWN, 0.0, t12), (Y_SHOULDER, zc2, R_SHOULDER, t12, t23),
                                (Y_CORNER, zc3, R_CORNER, t23, t34)):
        n = max(2, int(math.ceil(R * (t1 - t0) / ds_mm)))
        t = np.linspace(t0, t1, n + 1)[:-1]
        parts.append((yc + R * np.sin(t), zc - R * np.cos(t)))
    zs = np.arange(g["z34"], Z_SIDE_END + 1e-9, ds_mm)
    parts.append((g["y34"] + SIDE_SLOPE * (zs - g["z34"]), zs))
    yh = np.concatenate([p[0] for p in parts])
    zh = np.concatenate([p[1] for p in parts])
    y = np.concatenate([-yh[::-1], yh[1:]])
    z = np.concatenate([zh[::-1], zh[1:]])
    return y, z


def rail_60e1(ds_mm: float = 0.05) -> Profile:
    """The un-canted 60E1 rail head as a Profile (metres, y from the rail axis, z down from the crown)."""
    y, z = e60_points(ds_mm)
    return make_profile(y * 1e-3, z * 1e-3, "rail", "60E1")


_CACHE: dict[str, Profile] = {}


def standard_wheel(name: str) -> Profile | None:
    """The named standard wheel ('S1002'), or None for any other name."""
    if name != "S1002":
        return None
    if name not in _CACHE:
        _CACHE[name] = s1002()
    return _CACHE[name]


def standard_rail(name: str) -> Profile | None:
    """The named standard rail ('60E1' or its old name 'UIC60'), or None."""
    if name not in ("60E1", "UIC60"):
        return None
    if "60E1" not in _CACHE:
        _CACHE["60E1"] = rail_60e1()
    return _CACHE["60E1"]
