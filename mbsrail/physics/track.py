"""Lateral track alignment: ORE B176 spectrum, pseudo-stochastic synthesis and fast evaluation.

Seed eqs 2.1-2.4 with errata (DOMAIN.md sec. 1.4, 8):
- E1: zeta(x) = sum_k Z_k cos(Omega_k x + phi_k), Z_k = sqrt(2 S(Omega_k) dOmega) for the
  one-sided PSD S, phi_k ~ U[0, 2 pi) from the scene's seed;
- E2: wheelset offsets 0, 2a_b, 2a_c, 2a_c + 2a_b (the seed prints x2 = x - a_b);
- eq. 2.2: zeta = 0 for x <= 0 (an optional cosine fade-in softens the step at x = 0).

The sum of cosines is evaluated once per run on a uniform grid (value, slope and curvature,
exactly, by one inverse FFT each), and the engines interpolate it with cubic Hermite polynomials:
O(1) per call instead of O(N), with a relative error of about (Omega_max dx)^4 / 384.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from mbsrail.core import coordinates as layout
from mbsrail.core.jit import njit

# ORE B176 (ERRI) lateral alignment, one-sided in angular wavenumber (DOMAIN.md sec. 1.1)
OMEGA_C = 0.8246  # rad/m
OMEGA_R = 0.0206  # rad/m
A_LOW = 2.119e-7  # m rad
A_HIGH = 6.125e-7  # m rad
SPECTRUM_LEVELS = {"ore_b176_low": A_LOW, "ore_b176_high": A_HIGH}


def ore_b176_psd(omega: np.ndarray | float, A: float) -> np.ndarray:
    """S_a(Omega) = A Omega_c^2 / ((Omega^2 + Omega_r^2)(Omega^2 + Omega_c^2)) [m^2/(rad/m)]."""
    w2 = np.asarray(omega, dtype=float) ** 2
    return A * OMEGA_C**2 / ((w2 + OMEGA_R**2) * (w2 + OMEGA_C**2))


def band_variance(A: float, wavelength_min: float, wavelength_max: float) -> float:
    """Closed-form integral of the ORE B176 PSD over [2 pi/lambda_max, 2 pi/lambda_min] [m^2].

    Partial fractions: 1/((w^2+r^2)(w^2+c^2)) = (1/(w^2+r^2) - 1/(w^2+c^2)) / (c^2 - r^2).
    """
    lo, hi = 2 * np.pi / wavelength_max, 2 * np.pi / wavelength_min
    c, r = OMEGA_C, OMEGA_R

    def prim(w: float) -> float:
        return (np.arctan(w / r) / r - np.arctan(w / c) / c) / (c**2 - r**2)

    return float(A * c**2 * (prim(hi) - prim(lo)))


class Harmonics(NamedTuple):
    omega: np.ndarray  # wavenumbers Omega_k [rad/m]
    amplitude: np.ndarray  # Z_k [m]
    phase: np.ndarray  # phi_k [rad]

    @property
    def period(self) -> float:
        """The equally spaced sum repeats after 2 pi / dOmega [m]."""
        d = np.diff(self.omega)
        return float(2 * np.pi / d[0]) if d.size else math.inf


def harmonics(A: float, wavelength_min: float, wavelength_max: float, n: int, seed: int) -> Harmonics:
    """N equally spaced bins over the band, each at its centre, with random phases (eq. 2.1/E1)."""
    lo, hi = 2 * np.pi / wavelength_max, 2 * np.pi / wavelength_min
    d_omega = (hi - lo) / n
    omega = lo + (np.arange(n) + 0.5) * d_omega
    amp = np.sqrt(2.0 * ore_b176_psd(omega, A) * d_omega)
    phase = np.random.default_rng(seed).uniform(0.0, 2 * np.pi, n)
    return Harmonics(omega, amp, phase)


class AlignmentGrid(NamedTuple):
    """zeta, zeta', zeta'' on x_n = n dx, n = 0 .. len-1 (zero for x <= 0 is applied on lookup)."""

    z0: np.ndarray
    z1: np.ndarray
    z2: np.ndarray
    dx: float

    @property
    def length(self) -> float:
        return self.dx * (self.z0.size - 1)


def grid_from_harmonics(h: Harmonics, length: float, dx: float) -> AlignmentGrid:
    """Sample the sum of cosines (and its two derivatives) on a grid no coarser than ``dx``.

    Equally spaced wavenumbers make the sum an inverse FFT: with Omega_k = Omega_0 + k dOmega and
    x_n = n dx', dx' = 2 pi / (dOmega M), zeta(x_n) = Re[exp(i Omega_0 x_n) sum_k c_k exp(2 pi i k n / M)],
    c_k = Z_k exp(i phi_k). M points cover one period of the realisation; exact to rounding.
    """
    n_need = int(math.ceil(length / dx)) + 2
    if h.omega.size < 2:  # a single cosine: evaluate directly
        x = np.arange(n_need) * dx
        arg = np.outer(x, h.omega) + h.phase
        za = h.amplitude
        return AlignmentGrid((za * np.cos(arg)).sum(1), (-za * h.omega * np.sin(arg)).sum(1),
                             (-za * h.omega**2 * np.cos(arg)).sum(1), dx)
    d_omega = float(h.omega[1] - h.omega[0])
    m = max(int(math.ceil(2 * np.pi / (d_omega * dx))), h.omega.size)
    dxp = 2 * np.pi / (d_omega * m)
    c = h.amplitude * np.exp(1j * h.phase)
    n_need = int(math.ceil(length / dxp)) + 2
    idx = np.arange(n_need)
    base = np.exp(1j * h.omega[0] * idx * dxp)  # the sum itself has period m (longer runs repeat it)
    out = []
    for factor in (1.0, 1j * h.omega, -(h.omega**2)):
        coef = np.zeros(m, dtype=complex)
        coef[: h.omega.size] = c * factor
        out.append((base * (np.fft.ifft(coef) * m)[idx % m]).real)
    z0, z1, z2 = out
    return AlignmentGrid(z0, z1, z2, dxp)


def grid_from_samples(x: np.ndarray, y: np.ndarray, length: float, dx: float) -> AlignmentGrid:
    """A measured alignment (position, deviation) resampled by a C2 cubic spline."""
    from scipy.interpolate import CubicSpline  # lazy: scipy.interpolate 1.3 s at import (tools/import_costs.py)

    spline = CubicSpline(x, y)
    xs = np.arange(int(math.ceil(length / dx)) + 2) * dx
    return AlignmentGrid(spline(xs), spline(xs, 1), spline(xs, 2), dx)


def apply_fade_in(g: AlignmentGrid, ramp_length: float, scale: float) -> AlignmentGrid:
    """Multiply by ``scale`` and by w(x) = (1 - cos(pi x / L))/2 over the first L metres."""
    z0, z1, z2 = g.z0 * scale, g.z1 * scale, g.z2 * scale
    if ramp_length > 0:
        x = np.arange(z0.size) * g.dx
        m = x < ramp_length
        k = np.pi / ramp_length
        w0 = np.where(m, 0.5 * (1 - np.cos(k * x)), 1.0)
        w1 = np.where(m, 0.5 * k * np.sin(k * x), 0.0)
        w2 = np.where(m, 0.5 * k * k * np.cos(k * x), 0.0)
        z0, z1, z2 = w0 * z0, w1 * z0 + w0 * z1, w2 * z0 + 2 * w1 * z1 + w0 * z2
    return AlignmentGrid(z0, z1, z2, g.dx)


@njit
def alignment_at(x, z0, z1, z2, dx):
    """(zeta, dzeta/dx, d2zeta/dx2) at x by cubic Hermite interpolation; 0 for x <= 0 (eq. 2.2)."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0
    s = x / dx
    n = int(s)
    if n > z0.size - 2:
        n = z0.size - 2
    t = s - n
    t2 = t * t
    t3 = t2 * t
    h00 = 2 * t3 - 3 * t2 + 1
    h10 = t3 - 2 * t2 + t
    h01 = -2 * t3 + 3 * t2
    h11 = t3 - t2
    zeta = h00 * z0[n] + h10 * dx * z1[n] + h01 * z0[n + 1] + h11 * dx * z1[n + 1]
    slope = h00 * z1[n] + h10 * dx * z2[n] + h01 * z1[n + 1] + h11 * dx * z2[n + 1]
    curv = (
        (6 * t2 - 6 * t) * z1[n]
        + (3 * t2 - 4 * t + 1) * dx * z2[n]
        + (-6 * t2 + 6 * t) * z1[n + 1]
        + (3 * t2 - 2 * t) * dx * z2[n + 1]
    ) / dx
    return zeta, slope, curv


@njit(inline="always")
def track_under(X, V, A, s_body, trk, zeta, zetad, zetadd):
    """The track under each wheelset: the one look-up every kernel makes. Wheelset j sits at arc
    length s = X + s_body[j] (X the distance the vehicle's reference point, its leading wheelset,
    has travelled; s_body[j] = -d_j, eqs 2.3/2.4 with E2); at speed V and acceleration A its
    alignment zeta(s) moves by d zeta/dt = V zeta' and d2 zeta/dt2 = V^2 zeta'' + A zeta'.
    The design geometry (curvature, cant) is the route's (:mod:`mbsrail.physics.route`)."""
    track_at(X, V, A, s_body, trk.z0, trk.z1, trk.z2, trk.dx, zeta, zetad, zetadd)


@njit(inline="always")
def track_at(X, V, A, s_body, z0, z1, z2, dx, zeta, zetad, zetadd):
    """:func:`track_under` with the alignment grid's arrays given (a hot loop takes them out of
    the tuple once: :func:`mbsrail.model.rhs.unpacked`)."""
    for j in range(s_body.size):
        z, dz, ddz = alignment_at(X + s_body[j], z0, z1, z2, dx)
        zeta[j] = z
        zetad[j] = V * dz
        zetadd[j] = V * V * ddz + A * dz


def wheelset_offsets(a_c: float, a_b: float) -> np.ndarray:
    """Distance of each wheelset behind the leading one: eqs 2.3/2.4 with E2 [m]."""
    return np.array(layout.wheelset_offsets(a_c, a_b))
