"""Wheel/rail loads of one wheelset: contact geometry, creepages, normal-force iteration with
load transfer, flange force. Scalar ``njit`` functions shared by both engines.

Seed equations and errata (DOMAIN.md sec. 8):
- (3.7), (3.13) contact angles in the track and wheelset frames (both correct as printed);
- (3.9) creepages, (3.10) equivalent conicity (E3 handled when the scene derives gamma_e);
- (3.12) spin; (3.8)/(3.14)-(3.17) Polach (:mod:`.polach`, E5-E7);
- (3.4), (3.5), (3.18)-(3.21) normal forces by simple iteration, with E8: the flange force acts
  r_0 below the axle as a lateral force -Y_sigma, so eq. 3.5 reads r_0 (Y_1 + Y_2 - Y_sigma) and
  c_j contains + r_0 Y_sigma;
- (2.5) flange force beyond the clearance sigma/2;
- the implied wheelset roll phi_w = sigma_roll (y_w - zeta), sigma_roll = gamma_0/(e_0 - r_0 gamma_0),
  used in J_xw phi_w'' (eq. 3.19's c_j) and in the gyroscopic moment of eq. 3.3.

Wheel 1 is on the +y side (upper signs of the seed), wheel 2 on the -y side.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from mbsrail.core.jit import njit
from mbsrail.physics.fastsim import fastsim_creep
from mbsrail.physics.polach import linear_creep, polach_creep, polach_factors, polach_scaled


class ContactConstants(NamedTuple):
    """Per-scene constants of the wheel/rail model (all floats, so numba can take the tuple)."""

    r0: float          # rolling radius [m]
    e0: float          # half distance of contact points [m]
    gamma0: float      # contact angle, centred [rad]
    gamma_e: float     # equivalent conicity [-]
    eps_r: float       # d gamma_r / d(y - zeta), track frame, eq. 3.7 [rad/m]
    eps_w: float       # d gamma_w / d(y - zeta), wheelset frame, eq. 3.13 [rad/m]
    sigma_roll: float  # wheelset roll per lateral displacement [rad/m]
    lam: float         # lambda of eq. 3.9 [-]
    mu: float          # friction coefficient
    G: float           # shear modulus [Pa]
    C11: float
    C22: float
    C23: float
    ca: float          # Hertz: a = ca N^(1/3)
    cb: float          # Hertz: b = cb N^(1/3)
    K_S: float         # 1 + 6.3 (1 - exp(-a/b)), constant since a/b is
    Q0: float          # static wheel load [N]
    cbrt_Q0: float     # Q0^(1/3), start of the cube roots of the normal forces
    k_yr: float        # rail lateral stiffness [N/m]
    half_sigma: float  # flange clearance per side [m]
    J_xw: float
    J_yw: float
    m_w: float
    kz_roll: float     # 2 b_b^2 k_zb [N m/rad]
    cz_roll: float     # 2 b_b^2 c_zb [N m s/rad]
    linear: float      # 1.0: Kalker linear creep, 0.0: Polach
    spin: float        # 1.0: spin creepage included
    tol: float         # relative tolerance of the normal-force iteration
    max_iter: float
    fastsim_n: float = 0.0  # > 0: FASTSIM creep on an n x n grid (overrides ``linear``)
    start_balance: float = 0.0  # 1.0: normal_forces starts from a balance estimate (curved track), 0.0: from Q0


@njit
def flange_force(u, k_yr, half_sigma):
    """Eq. 2.5: Y_sigma = H(|u| - sigma/2) sgn(u) k_yr (|u| - sigma/2), u = y_w - zeta [N]."""
    excess = abs(u) - half_sigma
    if excess <= 0.0:
        return 0.0
    return math.copysign(k_yr * excess, u)


@njit
def creepages(u, yd, zetad, alpha, alphad, omega, V, c):
    """Seed eqs 3.7, 3.9, 3.12, 3.13 for wheels 1 (+) and 2 (-).

    Returns (nu_x1, nu_x2, nu_y, nu_s1, nu_s2, gamma_r1, gamma_r2).
    """
    gr1 = c.gamma0 + c.eps_r * u
    gr2 = c.gamma0 - c.eps_r * u
    gw1 = c.gamma0 + c.eps_w * u
    gw2 = c.gamma0 - c.eps_w * u
    iv = 1.0 / V  # one division; the hot path multiplies
    roll_x = u * c.gamma_e / c.r0
    spin_x = omega * c.r0 * iv
    yaw_x = c.e0 * alphad * iv
    nu_x1 = -roll_x - spin_x - yaw_x
    nu_x2 = roll_x - spin_x + yaw_x
    nu_y = ((1.0 + c.lam) * yd - c.lam * zetad) * iv - alpha
    rot = 1.0 / c.r0 + omega * iv
    nu_s1 = (alphad * iv - rot * gw1) * c.spin
    nu_s2 = (alphad * iv + rot * gw2) * c.spin
    return nu_x1, nu_x2, nu_y, nu_s1, nu_s2, gr1, gr2


@njit
def _cbrt(N, cbrt_ref, ref):
    """N^(1/3) for N near ``ref`` (normal forces stay within a factor of a few of Q0): a
    first-order start and two Halley steps (cubic convergence: 1e-16 for 0.25 < N/ref < 4),
    about twice as fast as a library cube root in the hot path."""
    if N <= 0.0:
        return 0.0
    if N > 4.0 * ref or N < 0.25 * ref:
        return np.cbrt(N)
    y = cbrt_ref * (2.0 + N / ref) / 3.0
    for _ in range(2):
        y3 = y * y * y
        y = y * (y3 + 2.0 * N) / (2.0 * y3 + N)
    y3 = y * y * y
    return y * (y3 + 2.0 * N) / (2.0 * y3 + N)


@njit
def wheel_creep(nu_x, nu_y, nu_s, N, c):
    """Creep forces (T_x, T_y) of one wheel with Hertz semi-axes from its normal force."""
    n3 = _cbrt(N, c.cbrt_Q0, c.Q0)
    a = c.ca * n3
    b = c.cb * n3
    if c.fastsim_n > 0.0:
        return fastsim_creep(nu_x, nu_y, nu_s, N, a, b, c.mu, c.G, c.C11, c.C22, c.C23, c.fastsim_n)
    if c.linear != 0.0:
        return linear_creep(nu_x, nu_y, nu_s, N, a, b, c.G, c.C11, c.C22, c.C23)
    return polach_creep(nu_x, nu_y, nu_s, N, a, b, c.mu, c.G, c.C11, c.C22, c.C23, c.K_S)


@njit
def wheel_creep_factors(nu_x, nu_y, nu_s, c):
    """What :func:`wheel_creep_at` keeps of a wheel's creepages during the normal-force
    iteration (they do not change while N does): Polach's N-independent factors
    (:func:`mbsrail.physics.polach.polach_factors`); FASTSIM and Kalker's linear law take the
    creepages as they are (their first three entries)."""
    return polach_factors(nu_x, nu_y, nu_s, c.ca, c.cb, c.mu, c.G, c.C11, c.C22, c.C23, c.K_S)


@njit
def wheel_creep_at(f, N, c):
    """:func:`wheel_creep` at normal force N from :func:`wheel_creep_factors` ``f``: for Polach
    the same forces to rounding, without recomputing the N-independent part at every iteration."""
    if c.fastsim_n > 0.0 or c.linear != 0.0:
        return wheel_creep(f[0], f[1], f[2], N, c)
    n3 = _cbrt(N, c.cbrt_Q0, c.Q0)
    return polach_scaled(f, N, n3, 1.0 / n3 if n3 > 0.0 else 0.0)


@njit
def polach_coefficients(T_y, N):
    """K nu_y/nu_c + K_s nu_s/nu_c of eq. 3.19: the Polach coefficients K, K_s of eq. 3.20
    weighted by the creepages, for one wheel.

    Polach's lateral force is T_y = -N (K nu_y + K_s nu_s) / nu_c (eq. 3.8 with K = mu f(kappa)
    and K_s = -(9/16) mu a K_M K_S, E5/E7), so the sum is -T_y / N: one division instead of a
    second evaluation of eqs 3.14-3.17, and the same definition for Kalker's linear law."""
    return -T_y / N if N > 0.0 else 0.0


@njit
def normal_force_update(P1, P2, gr1, gr2, cj, c):
    """One step of the simple iteration of eq. 3.21: the solution (N1, N2) of the linear system
    3.18 for the current coefficients q, p of eq. 3.19.

    A lifted wheel carries nothing: the vertical balance (first row of 3.18, from 3.4) is kept on
    the other wheel and the roll equation (second row, from 3.5) is dropped, since it no longer
    constrains a wheelset resting on one wheel."""
    r0, e0, Q0 = c.r0, c.e0, c.Q0
    q1 = 1.0 - P1 * gr1
    q2 = 1.0 + P2 * gr2
    p1 = P1 + gr1
    p2 = P2 - gr2
    inv_det = 1.0 / (r0 * (q1 * p2 - q2 * p1) + 2.0 * e0 * q1 * q2)
    N1 = (2.0 * (r0 * p2 + e0 * q2) * Q0 + q2 * cj) * inv_det  # eq. 3.21
    N2 = (-q1 * cj - 2.0 * (r0 * p1 - e0 * q1) * Q0) * inv_det
    if N1 < 0.0:
        return 0.0, 2.0 * Q0 / q2
    if N2 < 0.0:
        return 2.0 * Q0 / q1, 0.0
    return N1, N2


@njit
def normal_forces(nu_x1, nu_x2, nu_y, nu_s1, nu_s2, gr1, gr2, y_sig, f_other, zetadd, d_static, c):
    """Normal forces N1, N2 of one wheelset by the simple iteration of eqs 3.18-3.21 (with the
    wheel-lift handling of :func:`normal_force_update`), started from the static load Q0, or
    with ``c.start_balance`` (curved track) from the balance 3.18 whose creep forces' lateral sum
    is that of the wheelset's quasi-static lateral equilibrium, T_y1 + T_y2 = Y_sigma - f_other +
    Q0 (gamma_r1 - gamma_r2), shared equally (P1 = P2), and y'' = 0 in c_j. A curve's wheel loads
    differ from Q0 by the load transfer of its cant deficiency and flange force, kilonewtons that
    cost the iteration one more step in two (tools/bench_route.py); straight track keeps Q0, bit
    for bit its results of before.

    c_j of eq. 3.19 with E8 (+ r_0 Y_sigma): J_xw phi_w'' comes from the wheelset's lateral
    acceleration y'' = (Y1 + Y2 - Y_sigma + f_other) / m_w through the implied roll phi_w =
    sigma_roll (y_w - zeta); ``d_static`` holds the remaining terms. Returns (N1, N2, T_x1,
    T_y1, T_x2, T_y2, iterations, not_converged) with the creep forces at the final N: the
    iteration count is that of creep-force evaluations pairs (max_iter + 1 when cut at
    ``max_iter`` without meeting the tolerance, flagged by not_converged = 1.0)."""
    Q0 = c.Q0
    inv_m = 1.0 / c.m_w
    N1 = Q0
    N2 = Q0
    if c.start_balance != 0.0:
        P0 = -(y_sig - f_other + Q0 * (gr1 - gr2)) / (2.0 * Q0)  # P = -T_y / N of eq. 3.19
        cj0 = -c.J_xw * c.sigma_roll * zetadd + d_static + c.r0 * y_sig
        N1, N2 = normal_force_update(P0, P0, gr1, gr2, cj0, c)
    it = 0
    prev_change = 0.0
    f1 = wheel_creep_factors(nu_x1, nu_y, nu_s1, c)  # once per call: only N changes below
    f2 = wheel_creep_factors(nu_x2, nu_y, nu_s2, c)
    while True:
        T_x1, T_y1 = wheel_creep_at(f1, N1, c)
        T_x2, T_y2 = wheel_creep_at(f2, N2, c)
        it += 1
        if it > c.max_iter:
            return N1, N2, T_x1, T_y1, T_x2, T_y2, float(it), 1.0
        P1 = polach_coefficients(T_y1, N1)
        P2 = polach_coefficients(T_y2, N2)
        Y_sum = (T_y1 - N1 * gr1) + (T_y2 + N2 * gr2)
        ydd = (Y_sum - y_sig + f_other) * inv_m
        phidd = c.sigma_roll * (ydd - zetadd)
        cj = c.J_xw * phidd + d_static + c.r0 * y_sig  # eq. 3.19 with E8
        N1n, N2n = normal_force_update(P1, P2, gr1, gr2, cj, c)
        change = abs(N1n - N1) + abs(N2n - N2)
        N1, N2 = N1n, N2n
        # the iteration contracts geometrically: stop when the change, or the next change
        # predicted from the contraction ratio (change^2 / previous change), is within tolerance
        if change <= c.tol * Q0 or change * change <= c.tol * Q0 * prev_change:
            T_x1, T_y1 = wheel_creep_at(f1, N1, c)
            T_x2, T_y2 = wheel_creep_at(f2, N2, c)
            return N1, N2, T_x1, T_y1, T_x2, T_y2, float(it), 0.0
        prev_change = change


@njit
def contact_forces(T_x1, T_y1, T_x2, T_y2, N1, N2, gr1, gr2, y_sig, ud, V, c):
    """Wheel/rail forces in the track frame and the wheelset loads.

    Eq. 3.6 (small-angle form consistent with 3.18/3.19): Y = T_y -+ N gamma_r, Q = N +- T_y
    gamma_r; the loads of eqs 3.3a-c: F_y = Y1 + Y2 - Y_sigma, M_z = -e0 (X1 - X2) - J_yw (V/r0)
    phi_w' (the gyroscopic term as an explicit load, phi_w' = sigma_roll (y_w - zeta)'), M_spin =
    -r0 (X1 + X2); they are the right-hand sides of the balances 3.4-3.5 that the normal forces
    satisfy. Returns (F_y, M_z, M_spin, Y1, Y2, Q1, Q2)."""
    Y1 = T_y1 - N1 * gr1
    Y2 = T_y2 + N2 * gr2
    Q1 = N1 + T_y1 * gr1
    Q2 = N2 - T_y2 * gr2
    F_y = Y1 + Y2 - y_sig
    M_z = -c.e0 * (T_x1 - T_x2) - c.J_yw * V / c.r0 * c.sigma_roll * ud
    M_spin = -c.r0 * (T_x1 + T_x2)
    return F_y, M_z, M_spin, Y1, Y2, Q1, Q2


@njit
def wheelset_loads(y, yd, alpha, alphad, omega, zeta, zetad, zetadd, phi_b, phi_bd, f_other, V, c):
    """Wheel/rail loads on one wheelset.

    Parameters: lateral displacement y [m] and velocity yd, yaw alpha [rad] and rate, spin-rate
    perturbation omega [rad/s]; alignment zeta [m] under the wheelset and its time derivatives;
    roll angle and rate of the wheelset's bogie (eq. 3.5); f_other [N], the non-contact lateral
    force on the wheelset (its primary suspension), which with the contact forces gives y'' for
    the J_xw phi_w'' term of c_j; V [m/s]; c: :class:`ContactConstants`.

    Returns (F_y, M_z, M_spin, X1, X2, Y1, Y2, Q1, Q2, N1, N2, Y_sigma, iterations,
    not_converged, Tgamma1, Tgamma2) (:data:`mbsrail.core.coordinates.LOAD_COLUMNS`): creepages (:func:`creepages`), flange
    force (:func:`flange_force`), normal forces (:func:`normal_forces`), then
    :func:`contact_forces`.
    """
    u = y - zeta
    nu_x1, nu_x2, nu_y, nu_s1, nu_s2, gr1, gr2 = creepages(u, yd, zetad, alpha, alphad, omega, V, c)
    y_sig = flange_force(u, c.k_yr, c.half_sigma)
    # the terms of c_j (eq. 3.19) that do not depend on the normal forces
    d_static = -(c.J_yw * V / c.r0) * alphad - c.cz_roll * phi_bd - c.kz_roll * phi_b
    N1, N2, T_x1, T_y1, T_x2, T_y2, it, not_conv = normal_forces(
        nu_x1, nu_x2, nu_y, nu_s1, nu_s2, gr1, gr2, y_sig, f_other, zetadd, d_static, c)
    F_y, M_z, M_spin, Y1, Y2, Q1, Q2 = contact_forces(T_x1, T_y1, T_x2, T_y2, N1, N2, gr1, gr2, y_sig,
                                                      yd - zetad, V, c)
    # the wear number T gamma = F_x nu_x + F_y nu_y per wheel [N], positive (the creep forces
    # oppose the creepages; gensys.se wear.html, CURVING.md sec. 4), without the spin term
    tg1 = -(T_x1 * nu_x1 + T_y1 * nu_y)
    tg2 = -(T_x2 * nu_x2 + T_y2 * nu_y)
    return F_y, M_z, M_spin, T_x1, T_x2, Y1, Y2, Q1, Q2, N1, N2, y_sig, it, not_conv, tg1, tg2
