"""Kalker's linear creep coefficients C11, C22, C23 (Kalker 1967; table as in DOMAIN.md sec. 2).

Interpolation as DOMAIN.md describes: quadratic (Lagrange) in Poisson's ratio through
nu = 0, 0.25, 0.5, then linear in the ellipse ratio (a/b for a <= b, else b/a).
"""
from __future__ import annotations

import numpy as np

# rows: a/b = 0.1 .. 1.0, then b/a = 0.9 .. 0.1; columns: nu = 0, 0.25, 0.5
_C11 = [
    (2.51, 3.31, 4.85), (2.59, 3.37, 4.81), (2.68, 3.44, 4.80), (2.78, 3.53, 4.82), (2.88, 3.62, 4.83),
    (2.98, 3.72, 4.91), (3.09, 3.81, 4.97), (3.19, 3.91, 5.05), (3.29, 4.01, 5.12), (3.40, 4.12, 5.20),
    (3.51, 4.22, 5.30), (3.65, 4.36, 5.42), (3.82, 4.54, 5.58), (4.06, 4.78, 5.80), (4.37, 5.10, 6.11),
    (4.84, 5.57, 6.57), (5.57, 6.34, 7.34), (6.96, 7.78, 8.82), (10.7, 11.7, 12.9),
]
_C22 = [
    (2.51, 2.52, 2.53), (2.59, 2.63, 2.66), (2.68, 2.75, 2.81), (2.78, 2.88, 2.98), (2.88, 3.01, 3.14),
    (2.98, 3.14, 3.31), (3.09, 3.28, 3.48), (3.19, 3.41, 3.65), (3.29, 3.54, 3.82), (3.40, 3.67, 3.98),
    (3.51, 3.81, 4.16), (3.65, 3.99, 4.39), (3.82, 4.21, 4.67), (4.06, 4.50, 5.04), (4.37, 4.90, 5.56),
    (4.84, 5.48, 6.31), (5.57, 6.40, 7.51), (6.96, 8.14, 9.79), (10.7, 12.8, 16.0),
]
_C23 = [
    (0.334, 0.473, 0.731), (0.483, 0.603, 0.809), (0.607, 0.715, 0.889), (0.720, 0.823, 0.977),
    (0.827, 0.929, 1.07), (0.930, 1.03, 1.18), (1.03, 1.14, 1.29), (1.13, 1.25, 1.40), (1.23, 1.36, 1.51),
    (1.33, 1.47, 1.63), (1.44, 1.59, 1.77), (1.58, 1.75, 1.94), (1.76, 1.95, 2.18), (2.01, 2.23, 2.50),
    (2.35, 2.62, 2.96), (2.88, 3.24, 3.70), (3.79, 4.32, 5.01), (5.72, 6.63, 7.89), (12.2, 14.6, 18.0),
]
# a continuous abscissa: s = a/b for a/b <= 1, s = 2 - b/a beyond (b/a = 0.9 -> 1.1, 0.1 -> 1.9)
_S = np.concatenate([np.arange(1, 11) / 10.0, 2.0 - np.arange(9, 0, -1) / 10.0])
_NU = (0.0, 0.25, 0.5)


def _lagrange_nu(row: tuple[float, float, float], nu: float) -> float:
    x0, x1, x2 = _NU
    y0, y1, y2 = row
    return (
        y0 * (nu - x1) * (nu - x2) / ((x0 - x1) * (x0 - x2))
        + y1 * (nu - x0) * (nu - x2) / ((x1 - x0) * (x1 - x2))
        + y2 * (nu - x0) * (nu - x1) / ((x2 - x0) * (x2 - x1))
    )


def kalker_coefficients(a_over_b: float, nu: float) -> tuple[float, float, float]:
    """(C11, C22, C23) at ellipse ratio a/b (a: rolling direction) and Poisson's ratio nu."""
    if not 0.0 <= nu <= 0.5:
        raise ValueError(f"Poisson's ratio {nu} outside Kalker's table (0 to 0.5)")
    s = a_over_b if a_over_b <= 1.0 else 2.0 - 1.0 / a_over_b
    if not _S[0] - 1e-12 <= s <= _S[-1] + 1e-12:
        raise ValueError(f"ellipse ratio a/b = {a_over_b:.4g} outside Kalker's table (0.1 to 10)")
    out = []
    for table in (_C11, _C22, _C23):
        col = np.array([_lagrange_nu(r, nu) for r in table])
        out.append(float(np.interp(s, _S, col)))
    return out[0], out[1], out[2]
