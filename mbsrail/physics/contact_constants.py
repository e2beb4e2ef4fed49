"""The per-scene constants of the wheel/rail model (:class:`~.wheelrail.ContactConstants`), from
the scene's contact and vehicle parameters: linearised contact geometry (seed eqs 3.7, 3.9, 3.10,
3.13), the Hertz ellipse, Kalker's coefficients, the static wheel load.

Plain functions of plain values (``c``: the contact parameters, ``v``: the vehicle parameters,
read by attribute); invalid combinations raise ``ValueError``, which the model turns into a
scene error naming the key.
"""
from __future__ import annotations

import math

import numpy as np

from mbsrail.physics.hertz import hertz_coefficients
from mbsrail.physics.kalker import kalker_coefficients
from mbsrail.physics.wheelrail import ContactConstants


def equivalent_conicity(r_0: float, e_0: float, gamma_0: float, rho_w: float, rho_r: float) -> float:
    """Eq. 3.10 with erratum E3: rho_w (not rho_r) in the numerator; 0.1301 for the seed's values."""
    return rho_w * gamma_0 / (rho_w - rho_r) * (e_0 + rho_r * gamma_0) / (e_0 - r_0 * gamma_0)


def static_wheel_load(v) -> float:
    """Q0 = (m_c + 2 m_b + 4 m_w) g / 8 (DOMAIN.md sec. 7: 57.63 kN for Table 1); a two-axle
    vehicle (``v.type``): (m_c + 2 m_w) g / 4."""
    if getattr(v, "type", "bogie_coach") == "two_axle":
        return (v.m_c + 2 * v.m_w) * v.g / 4.0
    return (v.m_c + 2 * v.m_b + 4 * v.m_w) * v.g / 8.0


def contact_constants(c, v) -> tuple[ContactConstants, dict]:
    """(constants, derived values for the run's summary). Raises ValueError for a wheel profile
    that is not concave, e_0 <= r_0 gamma_0, or an ellipse/Poisson ratio outside Kalker's table."""
    if c.rho_r >= c.rho_w:
        raise ValueError(f"rho_r ({c.rho_r}) must be smaller than rho_w ({c.rho_w}) (concave wheel)")
    den = c.e_0 - c.r_0 * c.gamma_0
    if den <= 0:
        raise ValueError("e_0 - r_0 gamma_0 must be positive")
    gamma_e = (
        equivalent_conicity(c.r_0, c.e_0, c.gamma_0, c.rho_w, c.rho_r) if c.gamma_e == "derived" else float(c.gamma_e)
    )
    G = c.G if c.G is not None else c.E / (2.0 * (1.0 + c.nu))
    Q0 = c.Q_0 if c.Q_0 is not None else static_wheel_load(v)
    hz = hertz_coefficients(c.r_0, c.rho_w, c.rho_r, c.E, c.nu)
    a_over_b = hz.ca / hz.cb
    C11, C22, C23 = kalker_coefficients(a_over_b, c.nu)
    C11 = c.kalker.C11 or C11
    C22 = c.kalker.C22 or C22
    C23 = c.kalker.C23 or C23
    cc = ContactConstants(
        r0=c.r_0, e0=c.e_0, gamma0=c.gamma_0, gamma_e=gamma_e,
        eps_r=(c.e_0 + c.rho_w * c.gamma_0) / ((c.rho_w - c.rho_r) * den),  # eq. 3.7
        eps_w=(c.e_0 + c.rho_r * c.gamma_0) / ((c.rho_w - c.rho_r) * den),  # eq. 3.13
        sigma_roll=c.gamma_0 / den,
        lam=c.r_0 * c.gamma_0 / den,  # eq. 3.9
        mu=c.mu, G=G, C11=C11, C22=C22, C23=C23, ca=hz.ca, cb=hz.cb,
        K_S=1.0 + 6.3 * (1.0 - math.exp(-a_over_b)),
        Q0=Q0, cbrt_Q0=float(np.cbrt(Q0)), k_yr=c.k_yr, half_sigma=0.5 * c.sigma,
        J_xw=v.J_xw, J_yw=v.J_yw, m_w=v.m_w,
        kz_roll=2 * v.b_b**2 * v.k_zb, cz_roll=2 * v.b_b**2 * v.c_zb,
        linear=1.0 if c.creep_law == "linear" else 0.0, spin=1.0 if c.spin else 0.0,
        tol=c.normal_force_tol, max_iter=float(c.normal_force_max_iter),
        fastsim_n=float(c.fastsim_grid) if c.creep_law == "fastsim" else 0.0,
    )
    a0, b0 = hz.semi_axes(Q0)
    derived = {
        "Q_0_N": Q0, "G_Pa": G, "gamma_e": gamma_e,
        "gamma_e_derived_E3": equivalent_conicity(c.r_0, c.e_0, c.gamma_0, c.rho_w, c.rho_r),
        "hertz_a_m_at_Q0": a0, "hertz_b_m_at_Q0": b0, "a_over_b": a_over_b,
        "C11": C11, "C22": C22, "C23": C23,
        "f11_N": G * a0 * b0 * C11, "f22_N": G * a0 * b0 * C22, "f23_Nm": G * (a0 * b0) ** 1.5 * C23,
        "klingel_wavelength_m": 2 * math.pi * math.sqrt(c.r_0 * c.e_0 / gamma_e),
        "eps_r_rad_per_m": cc.eps_r, "eps_w_rad_per_m": cc.eps_w, "roll_per_lateral_rad_per_m": cc.sigma_roll,
        "lambda": cc.lam, "K_S": cc.K_S,
        "gravitational_stiffness_N_per_m": 2 * Q0 * cc.eps_r,
    }
    return cc, derived
