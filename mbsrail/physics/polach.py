"""Creep forces of one wheel: Polach (1999) as in seed eqs 3.8, 3.11, 3.14-3.17, and Kalker's
linear theory. Scalar ``njit`` functions, callable from both engines and from plain Python.

Errata implemented (DOMAIN.md sec. 8):
- E5: the spin part of T_y has the same sign as the creep part (K_M <= 0), i.e. seed 3.8 with
  ``-(9/16) a K_M ...`` inside the braces; at small creepage this is Kalker's -f22 nu_y - f23 nu_s.
- E6: nu_c = sqrt(nu_x^2 + nu_yc^2), the spin-corrected creepage, in kappa and in the force
  directions; the uncorrected nu only weights C11/C22 in C_ii (eq. 3.15).
- E7: K_S = 1 + 6.3 (1 - exp(-a/b)) in both 3.8 and 3.17 (the seed prints 2*pi in 3.17).
Sign convention (seed): forces on the wheel, opposing the creepages.
"""
from __future__ import annotations

import math

from mbsrail.core.jit import njit

_TINY = 1e-14


@njit
def polach_creep(nu_x, nu_y, nu_s, normal_force, a, b, mu, G, C11, C22, C23, K_S):
    """Polach creep forces (T_x, T_y) [N] of one wheel.

    nu_x, nu_y [-], nu_s [1/m]: longitudinal, lateral and spin creepage (seed 3.9, 3.12);
    normal_force N [N]; a, b [m]: longitudinal and lateral Hertz semi-axes; mu; G [Pa];
    C11, C22, C23: Kalker coefficients; K_S = 1 + 6.3 (1 - exp(-a/b)) (E7, constant per scene).
    """
    if normal_force <= 0.0:
        return 0.0, 0.0
    # eq. 3.11: spin corrects the lateral creepage only where it adds to it
    nu_yc = nu_y + a * nu_s
    if abs(nu_yc) <= abs(nu_y):
        nu_yc = nu_y
    nu_c = math.sqrt(nu_x * nu_x + nu_yc * nu_yc)  # E6
    if nu_c < _TINY:
        return 0.0, 0.0
    nu2 = nu_x * nu_x + nu_y * nu_y
    # eq. 3.15: C_ii weights C11, C22 by the uncorrected creepage direction (pure spin: nu_yc's)
    if nu2 > _TINY * _TINY:
        C_ii = math.sqrt(((C11 * nu_x) ** 2 + (C22 * nu_y) ** 2) / nu2)
    else:
        C_ii = math.sqrt((C11 * nu_x) ** 2 + (C22 * nu_yc) ** 2) / nu_c
    mu_n = mu * normal_force
    kappa = 0.25 * G * math.pi * a * b * C_ii * nu_c / mu_n  # eq. 3.14
    f_creep = (2.0 / math.pi) * (kappa / (1.0 + kappa * kappa) + math.atan(kappa))
    # eqs 3.16-3.17 (E7). With k = kappa_s: 1 - delta^2 = (2k/(k^2+1))^2, so no root is needed
    kappa_s = 8.0 * G * b * math.sqrt(a * b) * C23 * abs(nu_yc) / (3.0 * K_S * mu_n)
    k2 = kappa_s * kappa_s
    inv = 1.0 / (k2 + 1.0)
    delta = (k2 - 1.0) * inv
    root = 2.0 * kappa_s * inv  # sqrt(1 - delta^2), kappa_s >= 0
    K_M = kappa_s * (delta * delta * delta / 3.0 - delta * delta / 2.0 + 1.0 / 6.0) - root * root * root / 3.0
    scale = mu_n / nu_c
    T_x = -scale * f_creep * nu_x
    T_y = -scale * f_creep * nu_y + (9.0 / 16.0) * a * K_S * K_M * scale * nu_s  # E5
    return T_x, T_y


@njit
def linear_creep(nu_x, nu_y, nu_s, normal_force, a, b, G, C11, C22, C23):
    """Kalker's linear theory: T_x = -f11 nu_x, T_y = -f22 nu_y - f23 nu_s (DOMAIN.md sec. 2)."""
    if normal_force <= 0.0:
        return 0.0, 0.0
    ab = a * b
    return -G * ab * C11 * nu_x, -G * ab * C22 * nu_y - G * ab * math.sqrt(ab) * C23 * nu_s


@njit
def polach_factors(nu_x, nu_y, nu_s, ca, cb, mu, G, C11, C22, C23, K_S):
    """The factors of :func:`polach_creep` that do not depend on the normal force, for a contact
    whose semi-axes grow as a = ca N^(1/3), b = cb N^(1/3) (Hertz): evaluated once per contact
    point and creepage, then :func:`polach_scaled` at each N of an iteration.

    With a b = ca cb n^2 and N = n^3 (n = N^(1/3)): kappa = [G pi ca cb C_ii / (4 mu)] nu_c / n
    (3.14) and kappa_s = [8 G cb sqrt(ca cb) C23 / (3 K_S mu)] |nu_yc| / n (3.17), where C_ii
    (3.15) depends only on the creepages (except for pure spin, nu_x = nu_y = 0, where it is
    taken per N from nu_yc). Returns (nu_x, nu_y, nu_s, ca, k_kappa, k_spin, spin_T, C11, C22,
    mu, G pi ca cb / (4 mu)) with k_kappa < 0 flagging pure spin."""
    nu2 = nu_x * nu_x + nu_y * nu_y
    kk = 0.25 * G * math.pi * ca * cb / mu
    if nu2 > _TINY * _TINY:
        k_kappa = kk * math.sqrt(((C11 * nu_x) ** 2 + (C22 * nu_y) ** 2) / nu2)
    else:
        k_kappa = -1.0
    k_spin = 8.0 * G * cb * math.sqrt(ca * cb) * C23 / (3.0 * K_S * mu)
    return nu_x, nu_y, nu_s, ca, k_kappa, k_spin, (9.0 / 16.0) * ca * K_S, C11, C22, mu, kk


@njit
def polach_scaled(f, normal_force, n, inv_n):
    """:func:`polach_creep` at normal force N from :func:`polach_factors` ``f``, with n = N^(1/3)
    and inv_n = 1 / n: the same forces to rounding (the identity N = n^3 replaces a division by
    N), in three divisions instead of six and one square root instead of three."""
    if normal_force <= 0.0:
        return 0.0, 0.0
    nu_x, nu_y, nu_s, ca, k_kappa, k_spin, spin_T, C11, C22, mu, kk = f
    nu_yc = nu_y + ca * n * nu_s  # eq. 3.11
    if abs(nu_yc) <= abs(nu_y):
        nu_yc = nu_y
    nu_c = math.sqrt(nu_x * nu_x + nu_yc * nu_yc)  # E6
    if nu_c < _TINY:
        return 0.0, 0.0
    if k_kappa >= 0.0:
        kappa = k_kappa * nu_c * inv_n  # eq. 3.14
    else:  # pure spin: C_ii by nu_yc's direction (eq. 3.15)
        kappa = kk * math.sqrt((C11 * nu_x) ** 2 + (C22 * nu_yc) ** 2) * inv_n
    f_creep = (2.0 / math.pi) * (kappa / (1.0 + kappa * kappa) + math.atan(kappa))
    kappa_s = k_spin * abs(nu_yc) * inv_n  # eqs 3.16-3.17 (E7)
    k2 = kappa_s * kappa_s
    inv = 1.0 / (k2 + 1.0)
    delta = (k2 - 1.0) * inv
    root = 2.0 * kappa_s * inv
    K_M = kappa_s * (delta * delta * delta / 3.0 - delta * delta / 2.0 + 1.0 / 6.0) - root * root * root / 3.0
    scale = mu * normal_force / nu_c
    T_x = -scale * f_creep * nu_x
    T_y = -scale * f_creep * nu_y + spin_T * n * K_M * scale * nu_s  # E5
    return T_x, T_y
