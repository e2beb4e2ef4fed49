"""Statistical (Gaussian-equivalent) linearisation for the frequency engine.

A non-linear force F(u) of a zero-mean Gaussian u (std sigma) is replaced by the gain
k_eq = E[F'(u)] = E[u F(u)] / sigma^2 (Stein's lemma; the gain minimising E[(F - k u)^2],
Booton 1954, Kazakov 1956; Roberts & Spanos, Random Vibration and Statistical Linearization,
ch. 5). The two non-linearities of the seed's model:

- the flange, a dead-zone spring k_yr beyond the clearance sigma/2 (eq. 2.5):
  k_eq = k_yr P(|u| > sigma/2) = k_yr erfc(sigma/2 / (sqrt(2) s_u)), s_u the std of y - zeta;
- Polach's creep forces (eqs 3.8, 3.14-3.17 with E6/E7) at the static normal force Q0, whose
  slope falls as the creepage saturates: the gains g_x = E[nu_x T_x] / (sigma_x^2 (-f11)),
  g_y = E[nu_y T_y] / (sigma_y^2 (-f22)) over independent Gaussian nu_x, nu_y (the longitudinal
  and lateral creepages of a wheel are about 90 deg apart in a kinematic oscillation, so
  uncorrelated at zero lag), by 2-D Gauss-Hermite quadrature of :func:`polach_creep` itself.
  The static spin creepage -+gamma_0/r_0 of centred running (seed 3.12 at y = zeta) is held in
  the forces, so that its share of the saturation (eq. 3.11: nu_yc = nu_y + a nu_s) counts; the
  fluctuating spin is not (f23 is scaled with g_y). Both wheels have the same gains (mirror symmetry).

The equivalent linear vehicle is the reference equations with Kalker's linear law scaled by
(g_x, g_y) per wheelset and the flange as a linear spring k_eq (half clearance 0), linearised
exactly by :func:`mbsrail.engines.frequency.assemble`. The gains are iterated on the response's
standard deviations until these change by less than ``tol`` (0.1 %).
"""
from __future__ import annotations

import math

import numpy as np

from mbsrail.core.jit import njit
from mbsrail.engines._linearised import assemble, input_matrices_of, output_matrices, spectral
from mbsrail.engines._stability_probe import stable_or_raise
from mbsrail.physics.polach import polach_creep
from mbsrail.physics.profile_contact import NPT, PT_C11, PT_C22, PT_C23, ProfileContact

GH_NODES = 48
_GH_X, _GH_W = np.polynomial.hermite_e.hermegauss(GH_NODES)  # probabilists': weight exp(-x^2/2)
_GH_W = _GH_W / math.sqrt(2 * math.pi)


def deadzone_gain(sigma: float, k: float, half_gap: float) -> float:
    """E[F'(u)] of F(u) = k (|u| - d)+ sgn(u) for u ~ N(0, sigma^2): k erfc(d / (sqrt 2 sigma))."""
    if sigma <= 0:
        return 0.0
    return float(k * math.erfc(half_gap / (math.sqrt(2.0) * sigma)))


def gaussian_gain(F, sigma: float, nodes: int = GH_NODES) -> float:
    """E[u F(u)] / sigma^2 for u ~ N(0, sigma^2) by Gauss-Hermite quadrature (any vectorised F)."""
    x, w = np.polynomial.hermite_e.hermegauss(nodes)
    u = sigma * x
    return float(np.sum(w * u * F(u)) / math.sqrt(2 * math.pi) / sigma**2)


@njit
def _polach_moments(sx, sy, ns, N, a, b, mu, G, C11, C22, C23, K_S, xs, ws):
    ex = 0.0
    ey = 0.0
    for i in range(xs.size):
        nx = sx * xs[i]
        for k in range(xs.size):
            ny = sy * xs[k]
            tx, ty = polach_creep(nx, ny, ns, N, a, b, mu, G, C11, C22, C23, K_S)
            wgt = ws[i] * ws[k]
            ex += wgt * nx * tx
            ey += wgt * ny * ty
    return ex, ey


def polach_gains(sigma_x: float, sigma_y: float, cc) -> tuple[float, float]:
    """(g_x, g_y): the Gaussian-equivalent slopes of Polach's T_x(nu_x), T_y(nu_y) at Q0 over
    Kalker's linear slopes f11, f22 (1 at small creepage, falling with saturation)."""
    N = cc.Q0
    n3 = cc.cbrt_Q0
    a, b = cc.ca * n3, cc.cb * n3
    sx, sy = max(sigma_x, 1e-12), max(sigma_y, 1e-12)
    ns = -cc.gamma0 / cc.r0 * cc.spin  # static spin of wheel 1 in centred running
    ex, ey = _polach_moments(sx, sy, ns, N, a, b, cc.mu, cc.G, cc.C11, cc.C22, cc.C23, cc.K_S, _GH_X, _GH_W)
    f11, f22 = cc.G * a * b * cc.C11, cc.G * a * b * cc.C22
    return float(-ex / (sx**2 * f11)), float(-ey / (sy**2 * f22))


def _sigmas(var: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """(wheelsets, 3): per wheelset the std of nu_x (mean square over both wheels), nu_y, y - zeta."""
    idx = {n: i for i, n in enumerate(names)}
    ws = [n[: -len("/y_rel")] for n in names if n.endswith("/y_rel")]
    out = np.empty((len(ws), 3))
    for j, w in enumerate(ws):
        out[j, 0] = math.sqrt(0.5 * (var[idx[f"{w}/nu_x1"]] + var[idx[f"{w}/nu_x2"]]))
        out[j, 1] = math.sqrt(var[idx[f"{w}/nu_y"]])
        out[j, 2] = math.sqrt(var[idx[f"{w}/y_rel"]])
    return out


def equivalent_contact(cc, g_x: float, g_y: float, k_flange: float):
    """The contact ``cc`` with Kalker's linear law scaled by (g_x, g_y) and the flange as a linear
    spring ``k_flange`` (half clearance 0). On a contact-geometry table the scaled coefficients are
    the table's own, per contact point and lateral position."""
    eq = cc._replace(linear=1.0, half_sigma=0.0)._replace(C11=cc.C11 * g_x, C22=cc.C22 * g_y, C23=cc.C23 * g_y,
                                                           k_yr=k_flange)
    if isinstance(cc, ProfileContact):
        tab = cc.tab.copy()  # type: ignore[attr-defined]  # fields computed at import (profile_contact)
        for b in range(0, 4 * NPT, NPT):
            tab[:, b + PT_C11] *= g_x
            tab[:, b + PT_C22] *= g_y
            tab[:, b + PT_C23] *= g_y
        eq = eq._replace(tab=tab)
    return eq


def statistical_solution(model, psd_fn, level: int = 1, tol: float = 1e-3, max_iter: int = 50) -> dict:
    cc = model.contact
    polach = cc.linear == 0.0
    # a table has no flange spring: its flange is a contact point (physics/profile_contact.py)
    k_flange = 0.0 if isinstance(cc, ProfileContact) else cc.k_yr
    nw = model.layout.n_wheelsets
    gains = np.tile([1.0, 1.0, 0.0], (nw, 1))  # g_x, g_y, k_flange_eq per wheelset
    prev = None
    iterations = []
    relax = 1.0
    for it in range(1, max_iter + 1):
        ccs = [equivalent_contact(cc, *g) for g in gains]
        J, LJ, NJ = assemble(model, ccs)
        A, E = input_matrices_of(J)
        out = output_matrices(model, LJ, NJ)
        eig = np.linalg.eig(A)
        stable_or_raise(model, eig[0], ccs)
        f, wf, H, G, var, lam = spectral(model, A, E, out, psd_fn, level, eig)
        sig = _sigmas(var, out.names)
        change: float | None = None if prev is None else float(np.max(np.abs(sig / np.where(prev > 0, prev, 1.0) - 1.0)))
        iterations.append({"iteration": it, "max_relative_change": change,
                           "sigma_nu_x": sig[:, 0].tolist(), "sigma_nu_y": sig[:, 1].tolist(),
                           "sigma_y_rel_m": sig[:, 2].tolist(),
                           "g_x": gains[:, 0].tolist(), "g_y": gains[:, 1].tolist(), "k_flange_N_per_m": gains[:, 2].tolist()})
        if change is not None and change < tol:
            break
        if it > 8 and change is not None and change > 0.5 * iterations[-2]["max_relative_change"]:
            relax = 0.5  # slow or oscillating fixed point: under-relax the gains
        new = np.empty_like(gains)
        for j in range(nw):
            gx, gy = polach_gains(sig[j, 0], sig[j, 1], cc) if polach else (1.0, 1.0)
            new[j] = gx, gy, deadzone_gain(sig[j, 2], k_flange, cc.half_sigma)
        gains = relax * new + (1 - relax) * gains
        prev = sig
    else:
        iterations[-1]["not_converged"] = True
    eq = {f"wheelset{j + 1}": {"g_x": float(gains[j, 0]), "g_y": float(gains[j, 1]),
                               "k_flange_eq_N_per_m": float(gains[j, 2]),
                               "sigma_nu_x": float(sig[j, 0]), "sigma_nu_y": float(sig[j, 1]),
                               "sigma_y_rel_m": float(sig[j, 2])} for j in range(nw)}
    return {"f": f, "wf": wf, "H": H, "G": G, "var": var, "lam": lam, "out": out, "iterations": iterations,
            "gains": {"converged": "not_converged" not in iterations[-1], "iterations": len(iterations),
                      "tolerance": tol, "per_wheelset": eq}}
