"""FASTSIM (Kalker's simplified theory) verified on its own, then Polach checked against it and
against properties derived by hand from seed eqs 3.8, 3.11, 3.14-3.17 with errata E5-E7.

Contact: DOMAIN.md sec. 3 worked example (a = 5.112 mm, b = 7.081 mm at Q0 = 57 634 N, G = E/2.6,
mu = 0.36) and sec. 2 Kalker coefficients (4.028, 3.349, 1.191 at a/b = 0.722, nu = 0.3).

FASTSIM itself: linear limit = Kalker's linear theory (f11 = G ab C11, f22 = G ab C22,
f23 = G (ab)^1.5 C23) up to the strip quadrature, whose relative error for translational
creepage is exactly 1/(2 n^2) (midpoint rule of int (1 - eta^2) d eta); second-order
convergence; full sliding |F| = mu N; odd and mirror symmetry; |F| <= mu N.

Polach vs FASTSIM, tolerances and the largest gaps measured (FASTSIM grid 20 x 20):
- no spin, |nu| 1e-6..3e-2 in 16 directions, N = 0.5, 1, 1.5 Q0: force magnitude within
  0.05 mu N and 10 % of FASTSIM's (largest gap 0.0432 mu N = 8.5 %, near |nu| = 1e-3, where
  Polach's curve saturates earlier); Polach's force is parallel to the creepage, FASTSIM's lies
  between the creepage and Kalker's direction (C11 nu_x, C22 nu_y), as the theory requires;
- pure spin |nu_s| <= 0.5 1/m (kappa_s <= 0.37): T_y within 5 % (largest 4.2 % at 0.5 1/m);
- creepage with spin, |nu| 1e-5..1e-2, |nu_s| 0.05..0.5 1/m: vector gap within 0.25 mu N
  (largest 0.222 mu N, at |nu| = 1.8e-3, 45 deg, nu_s = -0.5 1/m: Polach's spin part, divided by
  nu_c, is weak when nu_x is large) and the same sign of every force component above 0.1 mu N.
  This is the weakest agreement; it bounds gross errors only, the property tests below pin the
  spin formulas.
Together with the property tests these fail for each mutation of ``polach.py`` checked by
``tools/mutation_check.py``: the sign of the root term of K_M flipped, C_ii weighted with the
corrected nu_yc, the 3.11 correction always applied.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from mbsrail.physics.fastsim import fastsim_creep
from mbsrail.physics.polach import polach_creep
from mbsrail.scene.schema import SceneError

E, NU = 2.1e11, 0.3
G = E / (2 * (1 + NU))
Q0 = (34000 + 2 * 3200 + 4 * 1650) * 9.81 / 8
MU = 0.36
A0, B0 = 5.112e-3, 7.081e-3  # DOMAIN sec. 3 at Q0
C11, C22, C23 = 4.028, 3.349, 1.191
K_S = 1 + 6.3 * (1 - math.exp(-A0 / B0))  # E7


def axes(N: float) -> tuple[float, float]:
    """Hertz semi-axes scale with N^(1/3) (a/b fixed)."""
    k = (N / Q0) ** (1 / 3)
    return A0 * k, B0 * k


def fs(nu_x, nu_y, nu_s, N=Q0, n=20):
    a, b = axes(N)
    return np.array(fastsim_creep(nu_x, nu_y, nu_s, N, a, b, MU, G, C11, C22, C23, n))


def pol(nu_x, nu_y, nu_s, N=Q0):
    a, b = axes(N)
    return np.array(polach_creep(nu_x, nu_y, nu_s, N, a, b, MU, G, C11, C22, C23, K_S))


def kalker(nu_x, nu_y, nu_s, N=Q0):
    a, b = axes(N)
    return np.array([-G * a * b * C11 * nu_x, -G * a * b * C22 * nu_y - G * (a * b) ** 1.5 * C23 * nu_s])


# ------------------------------------------------------------------------------------------
# FASTSIM on its own


@pytest.mark.parametrize("n", [10, 20, 40])
def test_fastsim_linear_limit_is_kalker(n):
    """Translational creepage: error exactly 1/(2 n^2) (the strips' midpoint rule); spin: O(1/n^2)."""
    for nu, comp in (((1e-8, 0, 0), 0), ((0, 1e-8, 0), 1), ((0, -1e-8, 0), 1)):
        got, exp = fs(*nu, n=n)[comp], kalker(*nu)[comp]
        assert got / exp - 1 == pytest.approx(1 / (2 * n * n), rel=1e-6)
    got, exp = fs(0, 0, 1e-6, n=n), kalker(0, 0, 1e-6)
    assert abs(got[1] / exp[1] - 1) <= 1 / n**2
    assert abs(got[0]) <= 1e-12 * abs(exp[1])
    # superposition of all three in the adhesion range
    got, exp = fs(3e-8, -2e-8, 5e-6, n=n), kalker(3e-8, -2e-8, 5e-6)
    np.testing.assert_allclose(got, exp, rtol=1 / n**2)


def test_fastsim_converges_second_order():
    ref_lin = kalker(0, 1e-8, 1e-6)[1]
    err = [abs(fs(0, 1e-8, 1e-6, n=n)[1] / ref_lin - 1) for n in (10, 20, 40, 80)]
    ratios = np.array(err[:-1]) / np.array(err[1:])
    assert np.all((ratios > 3.3) & (ratios < 4.7)), ratios
    # nonlinear range (partial slip with spin): self-convergence, differences shrink
    vals = [fs(6e-4, 8e-4, 0.2, n=n) for n in (10, 20, 40, 80, 160)]
    d = [np.linalg.norm(vals[i] - vals[-1]) for i in range(4)]
    assert d[0] > d[1] > d[2] > d[3]
    assert d[1] <= 0.01 * np.linalg.norm(vals[-1])  # 20 x 20 is within 1 % of 160 x 160


@pytest.mark.parametrize("direction", [(1, 0), (0, 1), (0.6, -0.8), (-0.28, 0.96)])
@pytest.mark.parametrize("N", [0.3 * Q0, Q0, 2 * Q0])
def test_fastsim_full_sliding(direction, N):
    f = fs(0.5 * direction[0], 0.5 * direction[1], 0.0, N=N)
    assert np.linalg.norm(f) == pytest.approx(MU * N, rel=1e-12)
    assert f @ np.array(direction) < 0  # opposes the creepage


def test_fastsim_symmetries_and_bound(rng):
    for _ in range(200):
        nu_x, nu_y = rng.uniform(-5e-3, 5e-3, 2)
        nu_s = rng.uniform(-1, 1)
        N = rng.uniform(1e4, 1.5e5)
        f = fs(nu_x, nu_y, nu_s, N=N)
        np.testing.assert_allclose(fs(-nu_x, -nu_y, -nu_s, N=N), -f, rtol=1e-12, atol=1e-9)
        # mirror y -> -y: (nu_x, -nu_y, -nu_s) gives (T_x, -T_y)
        np.testing.assert_allclose(fs(nu_x, -nu_y, -nu_s, N=N), f * np.array([1, -1]), rtol=1e-9, atol=1e-9)
        assert np.linalg.norm(f) <= MU * N * (1 + 1e-12)
    assert tuple(fs(1e-3, 1e-3, 0.1, N=0.0)) == (0.0, 0.0)
    assert tuple(fs(0, 0, 0)) == (0.0, 0.0)


def test_fastsim_scene_key(make_scene, make_model):
    m = make_model({"contact.creep_law": "fastsim", "contact.fastsim_grid": 12})
    assert m.contact.fastsim_n == 12.0
    assert make_model({}).contact.fastsim_n == 0.0  # polach by default
    for bad in (3, 0, -1, 2.5, "x"):
        with pytest.raises(SceneError, match="contact.fastsim_grid"):
            make_scene({"contact.fastsim_grid": bad})


def test_fastsim_engine_run_close_to_polach(run):
    """The engine dispatches to FASTSIM: a short run differs from Polach's, but both laws share
    the linear range (the wheelset motion stays near it), so the responses stay close."""
    o = {"simulation.duration": 1.5, "simulation.transient": 0.5}
    rp, rf = run(o), run({**o, "contact.creep_law": "fastsim", "contact.fastsim_grid": 10})
    yp, yf = rp.channels["wheelset1/y"], rf.channels["wheelset1/y"]
    assert not np.array_equal(yp, yf)
    assert np.sqrt(np.mean((yp - yf) ** 2)) <= 0.25 * np.sqrt(np.mean(yp**2))
    assert np.corrcoef(yp, yf)[0, 1] > 0.97


# ------------------------------------------------------------------------------------------
# Polach against FASTSIM


def _angle(v):
    return math.atan2(v[1], v[0])


def _wrap(x):
    return (x + math.pi) % (2 * math.pi) - math.pi


def test_polach_vs_fastsim_without_spin():
    worst = 0.0
    for N in (0.5 * Q0, Q0, 1.5 * Q0):
        for s in np.geomspace(1e-6, 3e-2, 25):
            for th in np.linspace(0, 2 * np.pi, 17)[:-1]:
                nu = np.array([s * math.cos(th), s * math.sin(th)])
                F, P = fs(nu[0], nu[1], 0.0, N=N), pol(nu[0], nu[1], 0.0, N=N)
                gap = abs(np.linalg.norm(F) - np.linalg.norm(P))
                assert gap <= 0.05 * MU * N and gap <= 0.10 * np.linalg.norm(F), (N, s, th)
                worst = max(worst, gap / (MU * N))
                # Polach: parallel to the creepage; FASTSIM: between it and Kalker's direction
                assert abs(_wrap(_angle(-P) - _angle(nu))) <= 1e-9
                k_dir = np.array([C11 * nu[0], C22 * nu[1]])
                half = abs(_wrap(_angle(k_dir) - _angle(nu))) / 2
                mid = _angle(nu) + _wrap(_angle(k_dir) - _angle(nu)) / 2
                assert abs(_wrap(_angle(-F) - mid)) <= half + 1e-9
    assert worst > 0.01  # the comparison does reach the non-linear range


def test_polach_vs_fastsim_pure_spin():
    for nu_s in (0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5):
        for sg in (1, -1):
            F, P = fs(0, 0, sg * nu_s), pol(0, 0, sg * nu_s)
            assert P[1] == pytest.approx(F[1], rel=0.05), nu_s
            assert sg * P[1] < 0  # the spin force opposes the spin, as Kalker's -f23 nu_s
            assert abs(P[0]) == 0.0 and abs(F[0]) <= 1e-9 * MU * Q0


def test_polach_vs_fastsim_with_spin():
    for s in np.geomspace(1e-5, 1e-2, 13):
        for th in np.linspace(0, 2 * np.pi, 17)[:-1]:
            for nu_s in (-0.5, -0.2, -0.1, -0.05, 0.05, 0.1, 0.2, 0.5):
                nx, ny = s * math.cos(th), s * math.sin(th)
                F, P = fs(nx, ny, nu_s), pol(nx, ny, nu_s)
                assert np.linalg.norm(F - P) <= 0.25 * MU * Q0, (s, th, nu_s)
                for k in (0, 1):
                    if abs(F[k]) > 0.1 * MU * Q0:
                        assert np.sign(P[k]) == np.sign(F[k]), (s, th, nu_s, k)


# ------------------------------------------------------------------------------------------
# Polach: properties derived by hand from eqs 3.8, 3.11, 3.14-3.17 (E5-E7)


def f_creep(kappa):
    """(2/pi)(kappa/(1 + kappa^2) + arctan kappa) of eq. 3.8."""
    return 2 / math.pi * (kappa / (1 + kappa**2) + math.atan(kappa))


def k_m(kappa_s):
    """Eq. 3.16 as printed: |k|(d^3/3 - d^2/2 + 1/6) - (1/3) sqrt((1 - d^2)^3), d of eq. 3.17."""
    d = (kappa_s**2 - 1) / (kappa_s**2 + 1)
    return abs(kappa_s) * (d**3 / 3 - d**2 / 2 + 1 / 6) - math.sqrt((1 - d * d) ** 3) / 3


def kappa_s_of(nu_yc, N=Q0):
    """Eq. 3.17 with E7 (6.3)."""
    a, b = axes(N)
    return 8 * G * b * math.sqrt(a * b) * C23 * abs(nu_yc) / (3 * K_S * MU * N)


def polach_by_hand(nu_x, nu_y, nu_s, nu_yc, N=Q0):
    """Eqs 3.8 (E5), 3.14-3.17 for a given corrected lateral creepage nu_yc; C_ii from the
    uncorrected nu (3.15), nu_c from nu_yc (E6)."""
    a, b = axes(N)
    nu = math.hypot(nu_x, nu_y)
    c_ii = math.sqrt((C11 * nu_x) ** 2 + (C22 * nu_y) ** 2) / nu
    nu_c = math.hypot(nu_x, nu_yc)
    kappa = G * math.pi * a * b * c_ii * nu_c / (4 * MU * N)
    t_x = -MU * N * f_creep(kappa) * nu_x / nu_c
    t_y = -MU * N * f_creep(kappa) * nu_y / nu_c + 9 / 16 * a * K_S * k_m(kappa_s_of(nu_yc, N)) * MU * N * nu_s / nu_c
    return np.array([t_x, t_y])


def test_k_m_exact_values_sign_and_limits():
    """K_M from a pure-spin force: nu_y = 0, so nu_yc = a nu_s, nu_c = a |nu_s|, and 3.8 (E5) gives
    T_y = (9/16) K_S K_M mu N sgn(nu_s). Exact values of eq. 3.16: delta = 0 at kappa_s = 1
    (K_M = -1/6), delta = -1/2 at 1/sqrt(3) (-sqrt(3)/8), delta = 1/2 at sqrt(3) (-sqrt(3)/24);
    K_M -> -2 kappa_s/3 for small kappa_s (Kalker's f23) and -2/(3 kappa_s^3) for large."""
    a, _ = axes(Q0)
    unit = kappa_s_of(a * 1.0)  # kappa_s per unit spin
    expect = {1.0: -1 / 6, 1 / math.sqrt(3): -math.sqrt(3) / 8, math.sqrt(3): -math.sqrt(3) / 24}
    for ks, km in expect.items():
        for sg in (1, -1):
            t_y = pol(0, 0, sg * ks / unit)[1]
            assert t_y / (9 / 16 * K_S * MU * Q0 * sg) == pytest.approx(km, rel=1e-9), ks
    for ks in np.geomspace(1e-3, 1e3, 61):
        km = pol(0, 0, ks / unit)[1] / (9 / 16 * K_S * MU * Q0)
        assert km < 0
        if ks <= 1e-2:
            assert km == pytest.approx(-2 * ks / 3, rel=1e-3)
        if ks >= 30:
            assert km == pytest.approx(-2 / (3 * ks**3), rel=1e-2)


@pytest.mark.parametrize("nu_x", [0.0, 4e-4, -1e-3, 3e-3])
@pytest.mark.parametrize("ratio", [-0.3, -1.0, -1.7, -2.0])
def test_spin_opposing_nu_y_is_not_applied(nu_x, ratio):
    """3.11: if |nu_y + a nu_s| <= |nu_y| (spin opposing nu_y, a nu_s = ratio nu_y with
    -2 <= ratio <= 0), nu_yc = nu_y. Then nu_c, C_ii and kappa do not depend on the spin, so
    T_x equals the spin-free T_x exactly, and T_y is 3.8 with kappa_s from |nu_y|."""
    a, _ = axes(Q0)
    nu_y = 8e-4  # kappa ~ 0.3-1.5: the non-linear range
    nu_s = ratio * nu_y / a
    got = pol(nu_x, nu_y, nu_s)
    assert got[0] == pytest.approx(pol(nu_x, nu_y, 0.0)[0], rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(got, polach_by_hand(nu_x, nu_y, nu_s, nu_yc=nu_y), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("nu_x", [0.0, 4e-4, -1e-3])
@pytest.mark.parametrize("ratio", [0.5, 2.0, -2.5])
def test_spin_adding_to_nu_y_is_applied(nu_x, ratio):
    """3.11: if |nu_y + a nu_s| > |nu_y|, nu_yc = nu_y + a nu_s in nu_c (E6) and kappa_s."""
    a, _ = axes(Q0)
    nu_y = 8e-4
    nu_s = ratio * nu_y / a
    np.testing.assert_allclose(pol(nu_x, nu_y, nu_s), polach_by_hand(nu_x, nu_y, nu_s, nu_yc=nu_y + a * nu_s),
                               rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("spin_ratio", [0.5, 1.0, 3.0, -2.0])
def test_pure_longitudinal_creep_with_spin_uses_c11(spin_ratio):
    """3.15 with nu_y = 0: C_ii = C11 whatever the spin (nu_yc = a nu_s only enters nu_c and
    kappa_s, E6). Linear range: T_x = -f11 nu_x exactly as without spin; non-linear range:
    T_x = -mu N f(kappa) nu_x/nu_c with kappa from C11 and nu_c = sqrt(nu_x^2 + (a nu_s)^2)."""
    a, b = axes(Q0)
    f11 = G * a * b * C11
    for nu_x in (1e-7, -1e-7):
        nu_s = spin_ratio * abs(nu_x) / a
        assert pol(nu_x, 0.0, nu_s)[0] == pytest.approx(-f11 * nu_x, rel=1e-5)
    nu_x = 6e-4
    nu_s = spin_ratio * nu_x / a
    nu_c = math.hypot(nu_x, a * nu_s)
    kappa = G * math.pi * a * b * C11 * nu_c / (4 * MU * Q0)
    assert pol(nu_x, 0.0, nu_s)[0] == pytest.approx(-MU * Q0 * f_creep(kappa) * nu_x / nu_c, rel=1e-12)
