"""Wheel/rail loads of one wheelset on a contact-geometry table (issue 13, item 3).

:func:`profile_wheelset_loads` has the signature and return tuple of
:func:`mbsrail.physics.wheelrail.wheelset_loads`; its constants ``c`` are a
:data:`ProfileContact` (every field of :class:`~.wheelrail.ContactConstants` plus the table on a
uniform grid in u = y_w - zeta). :func:`contact_loads` picks the kernel by the type of ``c`` at
compile time, so the circular path compiles to exactly the code it was before.

What the table replaces (seed equation numbers; L = wheel 1 on the +y side, s = +1; R: s = -1):

- radii, angles, roll, contact positions: the table's ``r_X, gamma_X, gammaw_X, phi, z, Yc_X,
  Zc_X`` at u (instead of 3.7, 3.10, 3.13 and the implied roll sigma_roll u). Lever arms about
  the axle: lateral e = s (Yc - y), vertical h = z - Zc.
- creepages (3.9, 3.12 generalised): the slip velocity of the wheel at the contact point, divided
  by V and projected on the contact plane (Kalker's definition):
  nu_x = 1 - r/r0 - omega r / V - s e alpha'/V   (Omega = V/r0 + omega; the rolling-radius
  difference replaces -+u gamma_e / r0);
  nu_y = [(y' + h phi' - V alpha) cos gamma + (z' + s e phi') s sin gamma] / V
  (phi' = dphi/du u', z' = dz/du u'; the seed's ((1+lambda) y' - lambda zeta')/V - alpha is the
  small-angle limit with phi = sigma u);
  nu_s = alpha' cos gamma / V - s (1/r0 + omega/V) sin gamma_w  (normal component of the wheel's
  angular velocity; 3.12 is its small-angle form).
- Hertz (DOMAIN.md sec. 3) per contact point from the table's curvatures: A = kwx/2,
  B = (kw + kr)/2, semi-axes a, b = (ca, cb) N^(1/3) and the approach delta = cd N^(2/3),
  delta = 3 N K(e) / (2 pi a_major E*) (Johnson, Contact Mechanics, 1985, sec. 4.2); Kalker's
  C11, C22, C23 and K_S = 1 + 6.3 (1 - exp(-a/b)) (E7) at each point's a/b.
- forces per point (3.6 without the small-angle step): Y = T_y cos gamma - s N sin gamma,
  Q = s T_y sin gamma + N cos gamma. With T_y = -N P (P of 3.19):
  Q = N q, q = cos gamma - s P sin gamma;  Y = -N p, p = P cos gamma + s sin gamma.
- normal forces (3.18-3.21): vertical sum Q = 2 Q0 and the roll balance about the axle,
  sum N (h p - s e q) = -c_j, c_j = J_xw phi'' - J_yw (V/r0) alpha' - 2 b_b^2 (c_zb phi_b' +
  k_zb phi_b) with phi'' = dphi/du (y'' - zeta'') (the dphi/du^2 u'^2 term is dropped);
  the same simple iteration as the seed (3.21), here on the aggregated coefficients of each
  wheel's contact points, and the same lift-off rule.
- two-point contact (tread and flange, or two tread points): the table's second candidate on each
  wheel, at vertical gap g2, carries load when the wheel's elastic approach reaches it: the
  wheelset sinks by dz = delta_1 / cos gamma_1 under the first point, the second is compressed by
  delta_2 = (dz - g2) cos gamma_2, N_2 = (delta_2 / cd_2)^(3/2). Where the table jumps from one
  point to the other (g2 = 0 there), both carry the same share from either side, so the loads do
  not jump. There is no flange spring (2.5): the flange is a contact point with its angle.
- reported loads: F_y = sum Y, M_z = -sum s e X - J_yw (V/r0) phi', M_spin = -sum r X; per wheel
  X, Q, N summed over its points; ``Y_sigma`` = minus the lateral force of the points steeper
  than FLANGE_ANGLE (the flange), ``Y1, Y2`` the rest, so F_y = Y1 + Y2 - Y_sigma as in 3.3a and
  the run's Y/Q and flange channels keep their meaning.
"""
from __future__ import annotations

import collections
import math

import numpy as np

from mbsrail.core.jit import njit
from mbsrail.physics.fastsim import fastsim_creep
from mbsrail.physics.hertz import ellipke_array
from mbsrail.physics.kalker import _C11, _C22, _C23, _S, _lagrange_nu
from mbsrail.physics.polach import linear_creep, polach_factors, polach_scaled
from mbsrail.physics.wheelrail import ContactConstants, _cbrt, wheelset_loads

FLANGE_ANGLE = 0.35  # [rad] (20 deg) a contact steeper than this is on the flange (reporting only)
FLANGE_SIN = math.sin(FLANGE_ANGLE)
GRID_DU = 5e-6  # [m] grid of the numba table: the elastic two-point transition spans ~ 40 um in u

# table rows: per point P (0: L first, 1: L second, 2: R first, 3: R second) the NPT quantities
(PT_R, PT_G, PT_GW, PT_E, PT_H, PT_CA, PT_CB, PT_CD, PT_C11, PT_C22, PT_C23, PT_KS, PT_GAP,
 PT_CG, PT_SG, PT_SGW) = range(16)
NPT = 16  # PT_G, PT_GW: gamma, gamma_w; PT_CG, PT_SG, PT_SGW: cos gamma, sin gamma, sin gamma_w
ROW_PHI, ROW_DPHI, ROW_DZ = 4 * NPT, 4 * NPT + 1, 4 * NPT + 2
N_ROWS = 4 * NPT + 3
NO_GAP = 1.0  # [m] gap of a missing second candidate: never reached

RISE_FULL = 2e-6  # [m] a second candidate whose hump is lower than this fades out (faded_gap)

# mypy cannot read fields computed at import: ContactConstants' fields and the table's
ProfileContact = collections.namedtuple(  # type: ignore[misc]
    "ProfileContact", ContactConstants._fields + ("u0", "du", "n_grid", "tab"))


# --------------------------------------------------------------------------------------------
# building the table (plain numpy, once per model)


def _hertz_inverse(nu_e: float, E: float):
    """Vectorised Hertz: from (A, B) arrays to (ca, cb, cd, a/b, clamped) with the exact
    elliptic-integral solution of :mod:`.hertz`, inverted on a dense grid of m = e^2 (the ellipse
    ratio is limited to Kalker's table, 0.1..10)."""
    # m from 1e-9 to 0.99 (axis ratio sqrt(1 - m) down to 0.1), 1 - m log-spaced: dense where the
    # curvature ratio grows fast
    m = 1.0 - np.logspace(math.log10(1.0 - 1e-9), -2.0, 20001)
    K, Ee = ellipke_array(m)
    ratio = (Ee / (1.0 - m) - K) / (K - Ee)  # B_big / A_small, increasing in m
    e_star = E / (2.0 * (1.0 - nu_e**2))

    def solve(A, B):
        A = np.asarray(A, float)
        B = np.asarray(B, float)
        bad = ~(A > 0) | ~(B > 0)
        small = np.where(bad, A, np.minimum(A, B))
        big = np.where(bad, A * ratio[-1], np.maximum(A, B))
        r = big / small
        clamped = bad | (r > ratio[-1])
        mm = np.interp(np.minimum(r, ratio[-1]), ratio, m)
        Km, Em = ellipke_array(mm)
        major = np.cbrt(3.0 * (Km - Em) / (2.0 * np.pi * e_star * mm * small))
        minor = major * np.sqrt(1.0 - mm)
        along_x = np.where(bad, True, A <= B)  # the major axis lies along the smaller curvature
        ca = np.where(along_x, major, minor)
        cb = np.where(along_x, minor, major)
        cd = 3.0 * Km / (2.0 * np.pi * major * e_star)  # delta = cd N^(2/3) (major ~ N^(1/3))
        return ca, cb, cd, ca / cb, clamped

    return solve


def _kalker_vec(a_over_b: np.ndarray, nu: float):
    s = np.where(a_over_b <= 1.0, a_over_b, 2.0 - 1.0 / a_over_b)
    s = np.clip(s, _S[0], _S[-1])
    return [np.interp(s, _S, np.array([_lagrange_nu(r, nu) for r in tab])) for tab in (_C11, _C22, _C23)]


def faded_gap(gap2: np.ndarray, rise2: np.ndarray) -> np.ndarray:
    """The gap the kernel gives a second candidate: g2 / w with w = S(min(1, rise / RISE_FULL)),
    S the smoothstep 3t^2 - 2t^3, so that its load fades to zero as the hump separating it from
    the contact sinks to nothing (where the two dips merge into one band and the candidate
    ceases to exist). Cutting it at a fixed rise made the wheel/rail forces jump within one 5 um
    cell (S1002/60E1 near |y| = 0.4 mm, tests/engines/test_profile_dynamics.py), which no steady
    state can sit across. At a contact jump g2 = 0, so both points still share the load equally
    from either side. RISE_FULL = 2 um lies below the rise at S1002/60E1's tread jump (4.3 um):
    there nothing changes."""
    t = np.clip(np.nan_to_num(np.asarray(rise2, float), nan=0.0) / RISE_FULL, 0.0, 1.0)
    w = t * t * (3.0 - 2.0 * t)  # smoothstep: no kink in the load where the fade begins
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(w > 0.0, gap2 / w, NO_GAP)
    return np.minimum(np.where(np.isfinite(g), g, NO_GAP), NO_GAP)


def grid_table(df, E: float, nu: float, kalker=(None, None, None), du: float = GRID_DU):
    """The numba table (N_ROWS, n) on a uniform grid in u from a geometry table ``df``
    (:mod:`mbsrail.profiles.contact_table` columns), and facts about it for ``derived``."""
    y = df["y"].to_numpy()
    order = np.argsort(y, kind="stable")
    y = y[order]
    col = {k: df[k].to_numpy()[order] for k in df.columns}
    n = int(round((y[-1] - y[0]) / du)) + 1
    u = y[0] + du * np.arange(n)
    u[-1] = min(u[-1], y[-1])

    def at(v):
        return np.interp(u, y, v)

    tab = np.empty((N_ROWS, n))
    phi = at(col["phi"])
    hertz = _hertz_inverse(nu, E)
    clamped = 0
    for p, (X, sec) in enumerate((("L", ""), ("L", "2"), ("R", ""), ("R", "2"))):
        s = 1.0 if X == "L" else -1.0
        r = col[f"r{sec}_{X}"]
        g = col[f"gamma{sec}_{X}"]
        missing = ~np.isfinite(r)
        if sec:  # a missing second candidate: copy the first, and never reach it
            for k in ("r", "gamma", "Yc", "Zc", "kw", "kr"):
                col[f"{k}2_{X}"] = np.where(missing, col[f"{k}_{X}"], col[f"{k}2_{X}"])
            r, g = col[f"r2_{X}"], col[f"gamma2_{X}"]
            gap = np.where(missing | ~np.isfinite(col[f"gap2_{X}"]), NO_GAP,
                           faded_gap(np.maximum(col[f"gap2_{X}"], 0.0), col[f"rise2_{X}"]))
            gw = g - s * col["phi"]
            kwx = np.cos(gw) / r
        else:
            gap = np.zeros_like(r)
            gw = col[f"gammaw_{X}"]
            kwx = col[f"kwx_{X}"]
        e = s * (col[f"Yc{sec}_{X}"] - y)
        h = col["z"] - col[f"Zc{sec}_{X}"]
        ca, cb, cd, ab, cl = hertz(0.5 * kwx, 0.5 * (col[f"kw{sec}_{X}"] + col[f"kr{sec}_{X}"]))
        clamped += int(np.sum(cl & (gap < NO_GAP)))
        C11, C22, C23 = _kalker_vec(ab, nu)
        C11 = kalker[0] or C11
        C22 = kalker[1] or C22
        C23 = kalker[2] or C23
        KS = 1.0 + 6.3 * (1.0 - np.exp(-ab))
        vals = (r, g, gw, e, h, ca, cb, cd, C11, C22, C23, KS, gap, np.cos(g), np.sin(g), np.sin(gw))
        for n, v in enumerate(vals):
            tab[p * NPT + n] = at(np.broadcast_to(v, y.shape))
    tab[ROW_PHI] = phi
    tab[ROW_DPHI] = row_slope(y, col["phi"], u)
    tab[ROW_DZ] = row_slope(y, col["z"], u)
    return tab, u[0], {"grid_points": n, "hertz_clamped_rows": clamped}


JUMP_SPACING = 1e-8  # [m] rows closer than this bracket a contact jump (the table puts them 1e-10 apart)


def row_slope(y: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
    """dv/dy at the grid points u from the table's rows (y increasing): the derivative of the
    shape-preserving piecewise cubic through the rows (PCHIP, Fritsch & Carlson, SIAM J. Numer.
    Anal. 17, 1980), on each piece between two contact jumps. It is continuous between the jumps
    and integrates over each row interval to v's increment there, so it agrees with v's linear
    interpolation in the mean. The slope of the interpolated v (np.gradient on the grid) was
    instead constant between rows and jumped at each: in flange contact, where the rows are
    50 um apart and the roll's slope falls from 17 to 5 rad/m within 0.4 mm (S1002/60E1), the
    J_xw phi'' term of eq. 3.19 made the normal forces step by kilonewtons at every row
    (tests/engines/test_profile_dynamics.py)."""
    from scipy.interpolate import PchipInterpolator  # lazy: scipy.interpolate 1.3 s at import (tools/import_costs.py)

    out = np.empty_like(u)
    cuts = np.flatnonzero(np.diff(y) < JUMP_SPACING) + 1  # the first row after each jump
    piece = np.searchsorted(y[cuts], u, side="right")  # the piece each grid point lies in
    for k, (a, b) in enumerate(zip(np.r_[0, cuts], np.r_[cuts, y.size])):
        at = piece == k
        if b - a < 2:  # a single row between two jumps: no slope to take (no table has one)
            out[at] = 0.0
            continue
        out[at] = PchipInterpolator(y[a:b], v[a:b], extrapolate=True).derivative()(u[at])
    # at a jump v has a kink (its slope jumps from one contact point's to the other's); the
    # elastic two-point contact spreads it, so the grid points whose neighbours straddle it keep
    # the central difference across it, which shares the slope's jump between two cells
    du = u[1] - u[0]
    for yj in y[cuts]:
        i = np.flatnonzero(np.abs(u - yj) < du)
        i = i[(i > 0) & (i < u.size - 1)]
        out[i] = (np.interp(u[i + 1], y, v) - np.interp(u[i - 1], y, v)) / (u[i + 1] - u[i - 1])
    return out


EQ_COLUMNS = ("phi", "z") + tuple(f"{k}_{X}" for X in ("L", "R") for k in (
    "r", "gamma", "gammaw", "kw", "kr", "kwx", "Yc", "Zc"))


def equivalent_table(df, amplitude: float, n: int = 2048):
    """The table linearised at lateral amplitude ``amplitude`` [m] by the first harmonic
    (describing function, as EN 15302's harmonic method does for Delta r): every quantity f
    becomes f0 + K u with the cycle's mean f0 = (1 / 2 pi) int_0^{2 pi} f(A sin t) dt and
    K = (1 / (pi A)) int_0^{2 pi} f(A sin t) sin t dt; one contact point per wheel. (The mean, not
    f(0): the centred contact of new S1002 on 60E1 sits next to a jump, so f(0) changes abruptly
    with the gauge while the cycle's mean does not.) For linear analyses at a chosen amplitude
    (``contact.equivalent_amplitude``): the
    linearised vehicle then sees tan(gamma_e) of that amplitude instead of the local slope at
    u = 0, which for new S1002 on 60E1 changes abruptly near the centre (a jump at 0.2 mm)."""
    import pandas as pd  # lazy: pandas 480 ms at import (tools/import_costs.py)

    y = df["y"].to_numpy()
    order = np.argsort(y, kind="stable")
    y = y[order]
    th = 2.0 * np.pi * (np.arange(n) + 0.5) / n
    st = np.sin(th)
    out = {"y": y}
    for k in EQ_COLUMNS:
        f = df[k].to_numpy()[order]
        fc = np.interp(amplitude * st, y, f)
        out[k] = np.mean(fc) + (2.0 * np.mean(fc * st) / amplitude) * y
    out["dr"] = out["r_L"] - out["r_R"]
    for X in ("L", "R"):
        out[f"n_{X}"] = np.ones(y.size, dtype=int)
        for k in ("gap2", "rise2", "r2", "gamma2", "sw2", "ur2", "kw2", "kr2", "Yc2", "Zc2"):
            out[f"{k}_{X}"] = np.full(y.size, np.nan)
    return pd.DataFrame(out)


def flange_onset(df) -> float:
    """The smallest |y| where a first contact point is steeper than FLANGE_ANGLE (either side)."""
    y = df["y"].to_numpy()
    steep = (df["gamma_L"].to_numpy() > FLANGE_ANGLE) | (df["gamma_R"].to_numpy() > FLANGE_ANGLE)
    return float(np.min(np.abs(y[steep]))) if steep.any() else math.nan


def contact_from_table(cc: ContactConstants, df, E: float, nu: float, kalker=(None, None, None),
                       du: float = GRID_DU, half_sigma: float | None = None) -> tuple:
    """(ProfileContact, derived) from the circular constants ``cc`` (friction, elasticity,
    masses, creep law, iteration) and a geometry table. The scalar fields describe the centred
    contact (r0, e0, gamma0, Hertz and Kalker at u = 0); ``half_sigma`` is the flange-contact
    onset (the derailment bound is measured from it)."""
    tab, u0, info = grid_table(df, E, nu, kalker, du)
    i0 = int(round(-u0 / du))
    r0 = 0.5 * (tab[PT_R, i0] + tab[2 * NPT + PT_R, i0])
    e0 = 0.5 * (tab[PT_E, i0] + tab[2 * NPT + PT_E, i0])
    g0 = 0.5 * (tab[PT_G, i0] + tab[2 * NPT + PT_G, i0])
    sroll = float(tab[ROW_DPHI, i0])
    onset = flange_onset(df)
    hs = half_sigma if half_sigma is not None else (onset if math.isfinite(onset) else cc.half_sigma)
    ca, cb = float(tab[PT_CA, i0]), float(tab[PT_CB, i0])
    f = cc._asdict() | {
        "r0": float(r0), "e0": float(e0), "gamma0": float(g0),
        "eps_r": float(np.gradient(tab[PT_G], du)[i0]), "eps_w": float(np.gradient(tab[PT_GW], du)[i0]),
        "sigma_roll": sroll, "lam": float(r0 * sroll),
        "C11": float(tab[PT_C11, i0]), "C22": float(tab[PT_C22, i0]), "C23": float(tab[PT_C23, i0]),
        "ca": ca, "cb": cb, "K_S": float(tab[PT_KS, i0]), "half_sigma": float(hs),
        "u0": float(u0), "du": float(du), "n_grid": float(tab.shape[1]),
        "tab": np.ascontiguousarray(tab.T),  # node by node: (n_grid, N_ROWS), see the kernel
    }
    pc = ProfileContact(**f)
    derived = {"profile_" + k: v for k, v in info.items()} | {
        "profile_r0_m": f["r0"], "profile_e0_m": f["e0"], "profile_gamma0_rad": f["gamma0"],
        "profile_roll_per_lateral_rad_per_m": sroll, "profile_flange_onset_m": onset,
        "profile_grid_du_m": du,
    }
    return pc, derived


# --------------------------------------------------------------------------------------------
# the kernel. The table is stored node by node, tab[i, row] (:func:`contact_from_table`): the two
# grid nodes of a lookup are 2 x N_ROWS contiguous doubles, not N_ROWS pairs in separate rows.
# Cost (tools/profile_rhs.py --profiles): latency-bound scalar code whose time is its divisions,
# square roots, cube roots and the arctangent of the creep law; hence the constants of a point
# (its creep-law factors, the second point's approach factors) are formed once per call, a cube
# root is taken from the previous iterate's (two Halley steps) or, for a second point, from the
# square root its load already has, and a balance without second points is solved in one step.


@njit
def _locate(c, u):
    """Grid cell i and weight w of u (clamped to the table)."""
    x = (u - c.u0) / c.du
    nmax = c.n_grid - 1.0
    if x < 0.0:
        x = 0.0
    elif x > nmax:
        x = nmax
    i = int(x)
    if i > nmax - 1.0:
        i = int(nmax) - 1
    return i, x - i


@njit
def _consts(tab, b, i, w):
    """Hertz and Kalker constants of one contact point (row block b): ca, cb, C11, C22, C23, K_S."""
    wm = 1.0 - w
    t0 = tab[i]
    t1 = tab[i + 1]
    return (t0[b + PT_CA] * wm + t1[b + PT_CA] * w, t0[b + PT_CB] * wm + t1[b + PT_CB] * w,
            t0[b + PT_C11] * wm + t1[b + PT_C11] * w, t0[b + PT_C22] * wm + t1[b + PT_C22] * w,
            t0[b + PT_C23] * wm + t1[b + PT_C23] * w, t0[b + PT_KS] * wm + t1[b + PT_KS] * w)


ZERO11 = (0.0,) * 11


@njit
def _law_factors(p, k, c):
    """The creep law's factors of a point that do not depend on N (:func:`.polach.polach_factors`;
    zeros for the other laws, which take ``k`` at each N)."""
    if c.fastsim_n > 0.0 or c.linear != 0.0:
        return ZERO11
    return polach_factors(p[6], p[7], p[8], k[0], k[1], c.mu, c.G, k[2], k[3], k[4], k[5])


@njit
def _creep(nu_x, nu_y, nu_s, N, n3, inv_n3, k, f, c):
    """Creep forces of one contact point at normal force N (n3 = N^(1/3), inv_n3 = 1 / n3);
    k = :func:`_consts`, f = :func:`_law_factors` of the point."""
    if N <= 0.0:
        return 0.0, 0.0
    if c.fastsim_n > 0.0:
        return fastsim_creep(nu_x, nu_y, nu_s, N, k[0] * n3, k[1] * n3, c.mu, c.G, k[2], k[3], k[4], c.fastsim_n)
    if c.linear != 0.0:
        return linear_creep(nu_x, nu_y, nu_s, N, k[0] * n3, k[1] * n3, c.G, k[2], k[3], k[4])
    return polach_scaled(f, N, n3, inv_n3)


@njit
def _cbrt_near(N, y, cq, Q0):
    """N^(1/3) from a nearby estimate y (the previous iterate's): one Halley step when
    |y^3 - N| <= 1e-5 N, two when <= 1e-2 N (cubic convergence: both within 2 ulp), else
    :func:`.wheelrail._cbrt`."""
    if N <= 0.0:
        return 0.0
    y3 = y * y * y
    err = abs(y3 - N)
    if not err <= 1e-2 * N:
        return _cbrt(N, cq, Q0)
    if err > 1e-5 * N:
        y = y * (y3 + 2.0 * N) / (2.0 * y3 + N)
        y3 = y * y * y
    return y * (y3 + 2.0 * N) / (2.0 * y3 + N)


@njit
def _approach(p_first, p_second, gap2):
    """A wheel's second-point factors (A, B, A B) with A = cd_1 / cos gamma_1 (the first point's
    vertical approach per N_1^(2/3)) and B = cos gamma_2 / cd_2; zeros without a second candidate."""
    if gap2 >= NO_GAP:
        return 0.0, 0.0, 0.0
    A = p_first[5] / p_first[1]
    B = p_second[1] / p_second[5]
    return A, B, A * B


@njit
def _second(N1, n13, inv_n13, gap2, ab):
    """Normal force of a wheel's second point, its derivative d N2 / d N1 and N2^(1/3), from its
    gap and the first point's elastic approach (module docstring): delta_2 = (A N1^(2/3) - g2) B,
    N2 = delta_2^(3/2); n13 = N1^(1/3), inv_n13 = 1 / n13, ab = :func:`_approach`."""
    if N1 <= 0.0 or gap2 >= NO_GAP:
        return 0.0, 0.0, 0.0
    A, B, AB = ab
    d2 = (A * n13 * n13 - gap2) * B
    if d2 <= 0.0:
        return 0.0, 0.0, 0.0
    sq = math.sqrt(d2)
    return d2 * sq, sq * AB * inv_n13, sq


@njit
def _point(tab, b, s, i, w, yd, alpha, alphad, phid, zd, V, iv, rot, r0, spin):
    """Geometry and creepages of one contact point (row block b, side s): (r, cos gamma,
    sin gamma, e, h, cd, nu_x, nu_y, nu_s)."""
    wm = 1.0 - w
    t0 = tab[i]
    t1 = tab[i + 1]
    r = t0[b + PT_R] * wm + t1[b + PT_R] * w
    e = t0[b + PT_E] * wm + t1[b + PT_E] * w
    h = t0[b + PT_H] * wm + t1[b + PT_H] * w
    cd = t0[b + PT_CD] * wm + t1[b + PT_CD] * w
    cg = t0[b + PT_CG] * wm + t1[b + PT_CG] * w  # cos, sin interpolated: no trig here
    sg = t0[b + PT_SG] * wm + t1[b + PT_SG] * w
    sgw = t0[b + PT_SGW] * wm + t1[b + PT_SGW] * w
    nx = 1.0 - r / r0 - (rot - 1.0 / r0) * r - s * e * alphad * iv  # rot - 1/r0 = omega / V
    ny = ((yd + h * phid - V * alpha) * cg + (zd + s * e * phid) * s * sg) * iv
    ns = (alphad * cg * iv - s * rot * sgw) * spin
    return r, cg, sg, e, h, cd, nx, ny, ns


@njit
def _qp(Ty, N, cg, sg, s):
    """q = cos gamma - s P sin gamma, p = P cos gamma + s sin gamma with P = -T_y / N (3.19)."""
    P = -Ty / N if N > 0.0 else 0.0
    return cg - s * P * sg, P * cg + s * sg


@njit
def _gap_of(tab, b, i, w):
    """Gap of a second point (row block b); NO_GAP where the candidate is missing at either node."""
    g0 = tab[i, b + PT_GAP]
    g1 = tab[i + 1, b + PT_GAP]
    if g0 >= NO_GAP or g1 >= NO_GAP:
        return NO_GAP
    return g0 * (1.0 - w) + g1 * w


@njit
def _inv(x):
    return 1.0 / x if x > 0.0 else 0.0


@njit
def _balance(q0, q1, q2, q3, a0, a1, a2, a3, cj0, NL, NR, nl3, nr3, gapL, gapR, abL, abR, Q0, tol, cq):
    """First points' normal forces (N_L, N_R) from the vertical (3.4) and roll (3.5) balances for
    given coefficients q, a of the four points (second points' loads N_2(N_1)): Newton's method
    from (NL, NR) (nl3, nr3: their cube roots, read only where the wheel has a second point; the
    balance is linear without second points and one step solves it); a lifted wheel carries
    nothing and the other takes the vertical balance alone."""
    nl, nr = NL, NR
    two_l = gapL < NO_GAP
    two_r = gapR < NO_GAP
    if not (two_l or two_r):
        inv_det = 1.0 / (q0 * a2 - q2 * a0)
        f1 = q0 * nl + q2 * nr - 2.0 * Q0
        f2 = a0 * nl + a2 * nr + cj0
        nl -= (f1 * a2 - f2 * q2) * inv_det
        nr -= (f2 * q0 - f1 * a0) * inv_det
    else:
        for k in range(20):  # Newton for the given P
            if k:  # the cube roots at the start are the caller's
                if two_l:
                    nl3 = _cbrt_near(nl, nl3, cq, Q0)
                if two_r:
                    nr3 = _cbrt_near(nr, nr3, cq, Q0)
            n1, d1, _ = _second(nl, nl3, _inv(nl3) if two_l else 0.0, gapL, abL)
            n3, d3, _ = _second(nr, nr3, _inv(nr3) if two_r else 0.0, gapR, abR)
            f1 = q0 * nl + q1 * n1 + q2 * nr + q3 * n3 - 2.0 * Q0
            f2 = a0 * nl + a1 * n1 + a2 * nr + a3 * n3 + cj0
            j11 = q0 + q1 * d1
            j12 = q2 + q3 * d3
            j21 = a0 + a1 * d1
            j22 = a2 + a3 * d3
            inv_det = 1.0 / (j11 * j22 - j12 * j21)
            dl = (f1 * j22 - f2 * j12) * inv_det
            dr = (f2 * j11 - f1 * j21) * inv_det
            nl -= dl
            nr -= dr
            if nl < 0.0 or nr < 0.0:
                break
            if abs(dl) + abs(dr) <= 1e-2 * tol * Q0:
                break
    # a lifted wheel carries nothing: the vertical balance (3.4) on the other wheel alone
    if nl < 0.0 or nr < 0.0:
        if nl < 0.0:
            nl, qa, qb, gx, abx = 0.0, q2, q3, gapR, abR
            nx_ = NR if NR > 0.0 else Q0
        else:
            nr, qa, qb, gx, abx = 0.0, q0, q1, gapL, abL
            nx_ = NL if NL > 0.0 else Q0
        for _ in range(20):
            n3x = _cbrt(nx_, cq, Q0) if gx < NO_GAP else 0.0
            n2, d2, _ = _second(nx_, n3x, _inv(n3x), gx, abx)
            step = (qa * nx_ + qb * n2 - 2.0 * Q0) / (qa + qb * d2)
            nx_ -= step
            if abs(step) <= 1e-2 * tol * Q0:
                break
        if nl == 0.0:
            nr = nx_
        else:
            nl = nx_
    return nl, nr


@njit(inline="always")
def _geometry(c, u, ud, yd, alpha, alphad, omega, V):
    """Everything the wheelset's loads take from the table at u = y - zeta (one index search):
    (dphi/du, phi', gap_L, gap_R, p0, p1, p2, p3, k0, k1, k2, k3, ab_L, ab_R) with p =
    :func:`_point`, k = :func:`_consts` of the points (0: L first, 1: L second, 2: R first,
    3: R second) and ab = :func:`_approach` of the wheels.

    A wheel without a second candidate at this u (gap NO_GAP) never loads it: its geometry is
    not looked up and its p, k are zeros (they only ever multiply N_2 = 0 and dN_2/dN_1 = 0)."""
    tab = c.tab
    i, w = _locate(c, u)
    wm = 1.0 - w
    dphi = tab[i, ROW_DPHI] * wm + tab[i + 1, ROW_DPHI] * w
    phid = dphi * ud
    zd = (tab[i, ROW_DZ] * wm + tab[i + 1, ROW_DZ] * w) * ud
    iv = 1.0 / V
    rot = 1.0 / c.r0 + omega * iv
    B0, B1, B2, B3 = 0, NPT, 2 * NPT, 3 * NPT
    gapL = _gap_of(tab, B1, i, w)
    gapR = _gap_of(tab, B3, i, w)
    p0 = _point(tab, B0, 1.0, i, w, yd, alpha, alphad, phid, zd, V, iv, rot, c.r0, c.spin)
    p2 = _point(tab, B2, -1.0, i, w, yd, alpha, alphad, phid, zd, V, iv, rot, c.r0, c.spin)
    k0 = _consts(tab, B0, i, w)
    k2 = _consts(tab, B2, i, w)
    zero9 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    zero6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if gapL < NO_GAP:
        p1 = _point(tab, B1, 1.0, i, w, yd, alpha, alphad, phid, zd, V, iv, rot, c.r0, c.spin)
        k1 = _consts(tab, B1, i, w)
    else:
        p1 = zero9
        k1 = zero6
    if gapR < NO_GAP:
        p3 = _point(tab, B3, -1.0, i, w, yd, alpha, alphad, phid, zd, V, iv, rot, c.r0, c.spin)
        k3 = _consts(tab, B3, i, w)
    else:
        p3 = zero9
        k3 = zero6
    return (dphi, phid, gapL, gapR, p0, p1, p2, p3, k0, k1, k2, k3, _approach(p0, p1, gapL),
            _approach(p2, p3, gapR))


@njit(inline="always")
def _start(p0, p1, p2, p3, gapL, gapR, abL, abR, kap, cj0, c):
    """The first points' normal forces of the balance without creep (P = 0), which holds the
    geometric load transfer: the start of the iteration."""
    _, cg0, sg0, e0_, h0, _, _, _, _ = p0
    _, cg1, sg1, e1_, h1, _, _, _, _ = p1
    _, cg2, sg2, e2_, h2, _, _, _, _ = p2
    _, cg3, sg3, e3_, h3, _, _, _, _ = p3
    Q0 = c.Q0
    cq = c.cbrt_Q0
    return _balance(cg0, cg1, cg2, cg3, h0 * sg0 - e0_ * cg0 - kap * sg0, h1 * sg1 - e1_ * cg1 - kap * sg1,
                    -h2 * sg2 + e2_ * cg2 + kap * sg2, -h3 * sg3 + e3_ * cg3 + kap * sg3, cj0, Q0, Q0, cq, cq,
                    gapL, gapR, abL, abR, Q0, c.tol, cq)


@njit(inline="always")
def _normal_forces(p0, p1, p2, p3, k0, k1, k2, k3, gapL, gapR, abL, abR, kap, cj0, NL, NR, c):
    """The outer iteration (3.21) from the start (NL, NR): (N_0, N_1, N_2, N_3, T_x0 .. T_x3,
    T_y0 .. T_y3, iterations, not_converged) with the creep forces at the final N. A first
    point's cube root is taken once per iterate (from the previous one) and shared by its creep
    law, its second point and the next Newton start; a second point's is the square root of
    its approach."""
    _, cg0, sg0, e0_, h0, _, nx0, ny0, ns0 = p0
    _, cg1, sg1, e1_, h1, _, nx1, ny1, ns1 = p1
    _, cg2, sg2, e2_, h2, _, nx2, ny2, ns2 = p2
    _, cg3, sg3, e3_, h3, _, nx3, ny3, ns3 = p3
    f0 = _law_factors(p0, k0, c)
    f2 = _law_factors(p2, k2, c)
    f1 = _law_factors(p1, k1, c) if gapL < NO_GAP else ZERO11
    f3 = _law_factors(p3, k3, c) if gapR < NO_GAP else ZERO11
    Q0 = c.Q0
    cq = c.cbrt_Q0
    nL3 = _cbrt(NL, cq, Q0)
    nR3 = _cbrt(NR, cq, Q0)
    iL3 = _inv(nL3)
    iR3 = _inv(nR3)
    N1, _, s1 = _second(NL, nL3, iL3, gapL, abL)
    N3, _, s3 = _second(NR, nR3, iR3, gapR, abR)
    it = 0
    not_converged = 0.0
    prev_change = 0.0
    while True:
        Tx0, Ty0 = _creep(nx0, ny0, ns0, NL, nL3, iL3, k0, f0, c)
        Tx1, Ty1 = _creep(nx1, ny1, ns1, N1, s1, _inv(s1), k1, f1, c)
        Tx2, Ty2 = _creep(nx2, ny2, ns2, NR, nR3, iR3, k2, f2, c)
        Tx3, Ty3 = _creep(nx3, ny3, ns3, N3, s3, _inv(s3), k3, f3, c)
        it += 1
        if it > c.max_iter:  # cut without meeting the tolerance (layout.LOAD_COLUMNS: not_converged)
            not_converged = 1.0
            break
        q0, p0_ = _qp(Ty0, NL, cg0, sg0, 1.0)
        q1, p1_ = _qp(Ty1, N1, cg1, sg1, 1.0)
        q2, p2_ = _qp(Ty2, NR, cg2, sg2, -1.0)
        q3, p3_ = _qp(Ty3, N3, cg3, sg3, -1.0)
        # roll coefficients: sum N (h p - s e q - kap p) = -cj0
        a0 = h0 * p0_ - e0_ * q0 - kap * p0_
        a1 = h1 * p1_ - e1_ * q1 - kap * p1_
        a2 = h2 * p2_ + e2_ * q2 - kap * p2_
        a3 = h3 * p3_ + e3_ * q3 - kap * p3_
        nl, nr = _balance(q0, q1, q2, q3, a0, a1, a2, a3, cj0, NL, NR, nL3, nR3, gapL, gapR, abL, abR, Q0, c.tol, cq)
        nL3 = _cbrt_near(nl, nL3, cq, Q0)
        nR3 = _cbrt_near(nr, nR3, cq, Q0)
        iL3 = _inv(nL3)
        iR3 = _inv(nR3)
        n1, _, s1 = _second(nl, nL3, iL3, gapL, abL)
        n3, _, s3 = _second(nr, nR3, iR3, gapR, abR)
        change = abs(nl - NL) + abs(nr - NR) + abs(n1 - N1) + abs(n3 - N3)
        NL, NR, N1, N3 = nl, nr, n1, n3
        if change <= c.tol * Q0 or change * change <= c.tol * Q0 * prev_change:
            Tx0, Ty0 = _creep(nx0, ny0, ns0, NL, nL3, iL3, k0, f0, c)
            Tx1, Ty1 = _creep(nx1, ny1, ns1, N1, s1, _inv(s1), k1, f1, c)
            Tx2, Ty2 = _creep(nx2, ny2, ns2, NR, nR3, iR3, k2, f2, c)
            Tx3, Ty3 = _creep(nx3, ny3, ns3, N3, s3, _inv(s3), k3, f3, c)
            break
        prev_change = change
    return NL, N1, NR, N3, Tx0, Tx1, Tx2, Tx3, Ty0, Ty1, Ty2, Ty3, float(it), not_converged


@njit
def profile_wheelset_loads(y, yd, alpha, alphad, omega, zeta, zetad, zetadd, phi_b, phi_bd, f_other, V, c):
    """:func:`mbsrail.physics.wheelrail.wheelset_loads` on the table of ``c`` (a ProfileContact):
    same arguments, same return tuple (F_y, M_z, M_spin, X1, X2, Y1, Y2, Q1, Q2, N1, N2, Y_sigma,
    iterations, not_converged, Tgamma1, Tgamma2). See the module docstring for the equations.

    Normal forces: the outer iteration is the seed's (3.21: creep coefficients P from the current
    N); for given P the two balance equations are solved by Newton's method in the first points'
    N_L, N_R with the second points' loads N_2(N_1) and the J_xw phi'' term (phi'' = dphi/du
    (y'' - zeta''), y'' from the same forces) on the left-hand side: near the flange dphi/du is
    large and the explicit form of 3.19 would not contract.

    Three stages (timed apart by tools/profile_rhs.py --profiles): :func:`_geometry` (the table),
    :func:`_start` (the balance without creep), :func:`_normal_forces` (the iteration with the
    creep law)."""
    dphi, phid, gapL, gapR, p0, p1, p2, p3, k0, k1, k2, k3, abL, abR = _geometry(c, y - zeta, yd - zetad, yd, alpha,
                                                                                 alphad, omega, V)
    r0_, cg0, sg0, e0_, _, _, _, _, _ = p0
    r1_, cg1, sg1, e1_, _, _, _, _, _ = p1
    r2_, cg2, sg2, e2_, _, _, _, _, _ = p2
    r3_, cg3, sg3, e3_, _, _, _, _, _ = p3
    gyro = c.J_yw * V / c.r0
    kap = c.J_xw * dphi / c.m_w
    cj0 = c.J_xw * dphi * (f_other / c.m_w - zetadd) - gyro * alphad - c.cz_roll * phi_bd - c.kz_roll * phi_b
    NL, NR = _start(p0, p1, p2, p3, gapL, gapR, abL, abR, kap, cj0, c)
    NL, N1, NR, N3, Tx0, Tx1, Tx2, Tx3, Ty0, Ty1, Ty2, Ty3, it, not_converged = _normal_forces(
        p0, p1, p2, p3, k0, k1, k2, k3, gapL, gapR, abL, abR, kap, cj0, NL, NR, c)
    # eq. 3.6 with the real angles, per point; the flange's lateral force reported as Y_sigma
    Yk0 = Ty0 * cg0 - NL * sg0
    Yk1 = Ty1 * cg1 - N1 * sg1
    Yk2 = Ty2 * cg2 + NR * sg2
    Yk3 = Ty3 * cg3 + N3 * sg3
    y_sig = 0.0
    YL = 0.0
    YR = 0.0
    if sg0 > FLANGE_SIN:
        y_sig -= Yk0
    else:
        YL += Yk0
    if sg1 > FLANGE_SIN:
        y_sig -= Yk1
    else:
        YL += Yk1
    if sg2 > FLANGE_SIN:
        y_sig -= Yk2
    else:
        YR += Yk2
    if sg3 > FLANGE_SIN:
        y_sig -= Yk3
    else:
        YR += Yk3
    QL = Ty0 * sg0 + NL * cg0 + Ty1 * sg1 + N1 * cg1
    QR = -Ty2 * sg2 + NR * cg2 - Ty3 * sg3 + N3 * cg3
    M_z = -(e0_ * Tx0 + e1_ * Tx1) + (e2_ * Tx2 + e3_ * Tx3) - gyro * phid
    M_spin = -(r0_ * Tx0 + r1_ * Tx1 + r2_ * Tx2 + r3_ * Tx3)
    F_y = YL + YR - y_sig
    # the wear number per wheel, summed over its contact points (see wheelrail.wheelset_loads)
    tgL = -(Tx0 * p0[6] + Ty0 * p0[7] + Tx1 * p1[6] + Ty1 * p1[7])
    tgR = -(Tx2 * p2[6] + Ty2 * p2[7] + Tx3 * p3[6] + Ty3 * p3[7])
    return (F_y, M_z, M_spin, Tx0 + Tx1, Tx2 + Tx3, YL, YR, QL, QR, NL + N1, NR + N3, y_sig, it, not_converged,
            tgL, tgR)


def contact_loads(y, yd, alpha, alphad, omega, zeta, zetad, zetadd, phi_b, phi_bd, f_other, V, c):
    """The wheelset's loads by the kernel that fits ``c``: the table when it is a ProfileContact,
    else the seed's circular contact (resolved by type when compiled: no runtime branch)."""
    fn = profile_wheelset_loads if isinstance(c, ProfileContact) else wheelset_loads
    return fn(y, yd, alpha, alphad, omega, zeta, zetad, zetadd, phi_b, phi_bd, f_other, V, c)


try:  # the compiled dispatch
    import numba
    from numba.extending import overload

    if not numba.config.DISABLE_JIT:
        @overload(contact_loads, jit_options={"cache": True, "error_model": "numpy"})
        def _contact_loads_ol(y, yd, alpha, alphad, omega, zeta, zetad, zetadd, phi_b, phi_bd, f_other, V, c):
            if getattr(c, "instance_class", None) is ProfileContact:
                def impl(y, yd, alpha, alphad, omega, zeta, zetad, zetadd, phi_b, phi_bd, f_other, V, c):
                    return profile_wheelset_loads(y, yd, alpha, alphad, omega, zeta, zetad, zetadd, phi_b, phi_bd,
                                                  f_other, V, c)
            else:
                def impl(y, yd, alpha, alphad, omega, zeta, zetad, zetadd, phi_b, phi_bd, f_other, V, c):
                    return wheelset_loads(y, yd, alpha, alphad, omega, zeta, zetad, zetadd, phi_b, phi_bd,
                                          f_other, V, c)
            return impl
except ImportError:  # pragma: no cover
    pass
