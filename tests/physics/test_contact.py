"""Wheel/rail contact: Hertz ellipse, Kalker's coefficients and Polach's creep law.

References: DOMAIN.md sec. 2 (Kalker's table, nu = 0.3 interpolation), sec. 3 (Hertz m, n table
and the worked example), sec. 4 (Polach, the small-creep check), sec. 7 (constants). The Hertz
semi-axes are also recomputed here by a second method (the potential-theory integrals, solved
numerically), independent of the elliptic-integral closed form the code uses.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.optimize import fsolve

from mbsrail.physics.hertz import curvatures, hertz_coefficients
from mbsrail.physics.kalker import kalker_coefficients
from mbsrail.physics.polach import linear_creep, polach_creep, polach_factors, polach_scaled

E, NU = 2.1e11, 0.3
G = E / (2 * (1 + NU))  # 8.08e10 Pa (DOMAIN sec. 7)
R0, RHO_W, RHO_R = 0.4598, 0.5, 0.3
Q0 = (34000 + 2 * 3200 + 4 * 1650) * 9.81 / 8  # (m_c + 2 m_b + 4 m_w) g / 8 = 57 634 N (DOMAIN 7)
MU = 0.36
# DOMAIN sec. 3 worked example at Q0 and the Kalker values at a/b = 0.722, nu = 0.3
A_EX, B_EX = 5.112e-3, 7.081e-3
C11_EX, C22_EX, C23_EX = 4.028, 3.349, 1.191
K_S_EX = 1 + 6.3 * (1 - math.exp(-A_EX / B_EX))


# ------------------------------------------------------------------------------------------
# Hertz


def hertz_by_integrals(A: float, B: float, N: float, E: float, nu: float) -> tuple[float, float]:
    """Semi-axes (a along the curvature A, b along B) from the potential-theory conditions
    A = 3N/(4 pi E*) I_a, B = 3N/(4 pi E*) I_b, I_s = int_0^inf dl / ((s^2 + l) D(l)),
    D = sqrt((a^2 + l)(b^2 + l) l), E* = E / (2 (1 - nu^2)); solved by fsolve. (For a = b it
    gives a^3 = 3 N R / (4 E*), R = 1/(2A), the circular Hertz contact.)"""
    e_star = E / (2 * (1 - nu**2))

    def integral(s2, a2, b2):  # l = t^2 removes the 1/sqrt(l) singularity
        f = lambda t: 2.0 / ((s2 + t * t) * math.sqrt((a2 + t * t) * (b2 + t * t)))
        return quad(f, 0.0, math.inf, epsabs=0, epsrel=1e-12, limit=200)[0]

    def residual(logs):
        a, b = np.exp(logs)
        k = 3 * N / (4 * math.pi * e_star)
        return [math.log(k * integral(a * a, a * a, b * b) / A), math.log(k * integral(b * b, a * a, b * b) / B)]

    guess = np.cbrt(3 * N / (8 * e_star * math.sqrt(A * B)))
    sol = fsolve(residual, [math.log(guess)] * 2, xtol=1e-13)
    return tuple(float(x) for x in np.exp(sol))


def test_curvatures_worked_example():
    A, B = curvatures(R0, RHO_W, RHO_R)
    assert A == pytest.approx(1.0874, abs=1e-4)
    assert B == pytest.approx(0.6667, abs=1e-4)
    assert abs(B - A) / (A + B) == pytest.approx(0.2399, abs=1e-4)


def test_hertz_worked_example():
    """DOMAIN sec. 3: a = 5.112 mm (longitudinal), b = 7.081 mm (lateral) at 57.63 kN."""
    a, b = hertz_coefficients(R0, RHO_W, RHO_R, E, NU).semi_axes(Q0)
    assert a == pytest.approx(A_EX, abs=1e-6)
    assert b == pytest.approx(B_EX, abs=1e-6)
    assert 3 * Q0 / (2 * math.pi * a * b) == pytest.approx(760e6, rel=1e-3)  # p0


def test_hertz_matches_second_method():
    A, B = curvatures(R0, RHO_W, RHO_R)
    for N in (1e3, Q0, 2e5):
        a_ref, b_ref = hertz_by_integrals(A, B, N, E, NU)
        a, b = hertz_coefficients(R0, RHO_W, RHO_R, E, NU).semi_axes(N)
        assert a == pytest.approx(a_ref, rel=1e-8)
        assert b == pytest.approx(b_ref, rel=1e-8)


def test_hertz_scales_with_cube_root_of_load():
    hz = hertz_coefficients(R0, RHO_W, RHO_R, E, NU)
    a1, b1 = hz.semi_axes(Q0)
    a8, b8 = hz.semi_axes(8 * Q0)
    assert (a8 / a1, b8 / b1) == pytest.approx((2.0, 2.0), rel=1e-12)


# DOMAIN sec. 3 table: theta [deg] -> (m, n)
HERTZ_TABLE = {10: (6.612, 0.311), 20: (3.816, 0.412), 30: (2.731, 0.493), 40: (2.136, 0.567),
               50: (1.754, 0.641), 60: (1.486, 0.717), 70: (1.285, 0.800), 80: (1.128, 0.893)}


@pytest.mark.parametrize("theta", sorted(HERTZ_TABLE))
@pytest.mark.parametrize("longer", ["longitudinal", "lateral"])
def test_hertz_m_n_table(theta, longer):
    """Semi-axes = {m, n} [3 N (1 - nu^2) / (2 E (A + B))]^(1/3), cos(theta) = |B - A|/(A + B),
    the larger one (m) along the direction of the smaller curvature."""
    m, n = HERTZ_TABLE[theta]
    cos_t = math.cos(math.radians(theta))
    r0 = 0.46
    A = 0.5 / r0
    B = A * (1 + cos_t) / (1 - cos_t) if longer == "longitudinal" else A * (1 - cos_t) / (1 + cos_t)
    rho_w = 2.0  # concave wheel: B = (1/rho_r - 1/rho_w)/2
    rho_r = 1.0 / (2 * B + 1 / rho_w)
    N = 5e4
    scale = (3 * N * (1 - NU**2) / (2 * E * (A + B))) ** (1 / 3)
    a, b = hertz_coefficients(r0, rho_w, rho_r, E, NU).semi_axes(N)
    major, minor = (a, b) if longer == "longitudinal" else (b, a)
    assert major >= minor
    assert major / scale == pytest.approx(m, rel=2e-3)
    assert minor / scale == pytest.approx(n, rel=2e-3)


def test_hertz_rejects_convex_reading():
    with pytest.raises(ValueError):
        curvatures(R0, 0.3, 0.5)


# ------------------------------------------------------------------------------------------
# Kalker


@pytest.mark.parametrize(
    "a_over_b, nu, expect",
    [
        (0.1, 0.0, (2.51, 2.51, 0.334)),
        (0.5, 0.25, (3.62, 3.01, 0.929)),
        (1.0, 0.5, (5.20, 3.98, 1.63)),
        (1 / 0.5, 0.25, (5.10, 4.90, 2.62)),  # b/a = 0.5
        (1 / 0.1, 0.5, (12.9, 16.0, 18.0)),  # b/a = 0.1
        (0.722, 0.25, (3.832, 3.309, 1.164)),
        (0.722, 0.3, (4.028, 3.349, 1.191)),
    ],
)
def test_kalker_table_nodes_and_interpolation(a_over_b, nu, expect):
    np.testing.assert_allclose(kalker_coefficients(a_over_b, nu), expect, rtol=1e-3)


@pytest.mark.parametrize(
    "a_over_b, expect",
    [(0.5, (3.824, 3.036, 0.954)), (0.7, (4.007, 3.319, 1.167)), (1.0, (4.307, 3.729, 1.500))],
)
def test_kalker_nu_03(a_over_b, expect):
    """DOMAIN sec. 2: quadratic in nu through 0, 0.25, 0.5 gives these nu = 0.3 values."""
    np.testing.assert_allclose(kalker_coefficients(a_over_b, 0.3), expect, atol=6e-4)


def test_kalker_out_of_table():
    for a_over_b, nu in ((0.05, 0.3), (20.0, 0.3), (1.0, 0.6)):
        with pytest.raises(ValueError):
            kalker_coefficients(a_over_b, nu)


def test_model_contact_constants(make_model):
    """The model's derived contact constants equal DOMAIN sec. 3/7 (f11, f22, f23, Q0)."""
    d = make_model().derived
    assert d["Q_0_N"] == pytest.approx(57634, abs=0.5)
    assert d["Q_0_N"] == pytest.approx(Q0, rel=1e-12)
    assert d["G_Pa"] == pytest.approx(8.08e10, rel=1e-3)
    assert d["a_over_b"] == pytest.approx(0.722, abs=5e-4)
    assert d["f11_N"] == pytest.approx(1.178e7, rel=1e-3)
    assert d["f22_N"] == pytest.approx(9.79e6, rel=1e-3)
    assert d["f23_Nm"] == pytest.approx(2.10e4, rel=3e-3)


def test_gamma_e_derived_is_e3(make_model):
    """`gamma_e: derived` is eq. 3.10 with erratum E3 (DOMAIN sec. 8): rho_w gamma_0/(rho_w - rho_r)
    (e_0 + rho_r gamma_0)/(e_0 - r_0 gamma_0) = 0.1301 with the seed's geometry (the printed 3.10,
    rho_r in the numerator, would give 0.0781); the default stays the seed's stated 0.1237."""
    e0, g0 = 0.754, 0.0495
    expect = RHO_W * g0 / (RHO_W - RHO_R) * (e0 + RHO_R * g0) / (e0 - R0 * g0)
    assert expect == pytest.approx(0.1301, abs=5e-5)
    assert RHO_R * g0 / (RHO_W - RHO_R) * (e0 + RHO_R * g0) / (e0 - R0 * g0) == pytest.approx(0.0781, abs=5e-5)
    m = make_model({"contact.gamma_e": "derived"})
    assert m.contact.gamma_e == pytest.approx(expect, rel=1e-12)
    assert m.derived["gamma_e"] == pytest.approx(expect, rel=1e-12)
    # Klingel wavelength 2 pi sqrt(r0 e0 / gamma_e) = 10.26 m (DOMAIN sec. 6.1)
    assert m.derived["klingel_wavelength_m"] == pytest.approx(10.26, abs=0.005)
    d = make_model()
    assert d.contact.gamma_e == 0.1237 and d.derived["gamma_e_derived_E3"] == pytest.approx(expect, rel=1e-12)


# ------------------------------------------------------------------------------------------
# Polach vs Kalker's linear theory


def _polach(nu_x, nu_y, nu_s, N=Q0, a=A_EX, b=B_EX):
    return polach_creep(nu_x, nu_y, nu_s, N, a, b, MU, G, C11_EX, C22_EX, C23_EX, K_S_EX)


F11 = G * A_EX * B_EX * C11_EX
F22 = G * A_EX * B_EX * C22_EX
F23 = G * (A_EX * B_EX) ** 1.5 * C23_EX


def test_small_creep_check_domain():
    """DOMAIN sec. 4: s_y = 1e-5, psi = 1e-3 1/m at N = Q0: Kalker F_y = -118.88 N, Polach
    (with the E5 spin sign) -118.87 N; the seed's printed sign would give -76.97 N."""
    fx_lin, fy_lin = linear_creep(0.0, 1e-5, 1e-3, Q0, A_EX, B_EX, G, C11_EX, C22_EX, C23_EX)
    assert fx_lin == 0.0
    assert fy_lin == pytest.approx(-118.88, abs=0.05)
    assert fy_lin == pytest.approx(-F22 * 1e-5 - F23 * 1e-3, rel=1e-12)
    fx, fy = _polach(0.0, 1e-5, 1e-3)
    assert fx == 0.0
    assert fy == pytest.approx(-118.87, abs=0.05)
    assert fy == pytest.approx(fy_lin, rel=2e-4)


small = st.floats(min_value=1e-7, max_value=2e-5)
sign = st.sampled_from([-1.0, 1.0])


@settings(max_examples=200, deadline=None)
@given(small, sign)
def test_polach_longitudinal_slope(s, sg):
    fx, fy = _polach(sg * s, 0.0, 0.0)
    assert fx == pytest.approx(-F11 * sg * s, rel=1e-4)
    assert fy == 0.0


@settings(max_examples=200, deadline=None)
@given(small, sign, st.floats(min_value=0.0, max_value=2e-3), sign)
def test_polach_lateral_and_spin_slope(s, sg, psi, sg_psi):
    """F_y = -f22 nu_y - f23 nu_s at small creepage, for spin adding to or opposing nu_y."""
    nu_y, nu_s = sg * s, sg_psi * psi
    _, fy = _polach(0.0, nu_y, nu_s)
    expect = -F22 * nu_y - F23 * nu_s
    assert abs(fy - expect) <= 1e-3 * (abs(F22 * nu_y) + abs(F23 * nu_s))


def test_polach_pure_spin_slope():
    fx, fy = _polach(0.0, 0.0, 1e-3)
    assert fx == 0.0
    assert fy == pytest.approx(-F23 * 1e-3, rel=1e-4)


@pytest.mark.parametrize("direction", [(1.0, 0.0), (0.0, 1.0), (0.6, -0.8), (-0.28, 0.96)])
@pytest.mark.parametrize("N", [0.3 * Q0, Q0, 2 * Q0])
def test_polach_saturates_at_mu_n(direction, N):
    for s in (0.5, 5.0):  # kappa > 40: |F| within (4/3 pi) kappa^-3 of mu N
        fx, fy = _polach(s * direction[0], s * direction[1], 0.0, N=N)
        assert math.hypot(fx, fy) == pytest.approx(MU * N, rel=1e-5)
        # the force opposes the creepage
        assert fx * direction[0] + fy * direction[1] < 0


def test_polach_approaches_saturation_monotonically():
    s = np.geomspace(1e-6, 1.0, 400)
    f = np.array([math.hypot(*_polach(0.6 * x, 0.8 * x, 0.0)) for x in s])
    assert np.all(np.diff(f) > 0)
    assert f[-1] < MU * Q0 * (1 + 1e-9)


creep = st.floats(min_value=-0.05, max_value=0.05, allow_subnormal=False)
spin = st.floats(min_value=-1.0, max_value=1.0, allow_subnormal=False)


@settings(max_examples=400, deadline=None)
@given(creep, creep, spin, st.floats(min_value=1e3, max_value=2e5))
def test_polach_is_odd(nu_x, nu_y, nu_s, N):
    fx, fy = _polach(nu_x, nu_y, nu_s, N=N)
    gx, gy = _polach(-nu_x, -nu_y, -nu_s, N=N)
    assert gx == pytest.approx(-fx, rel=1e-14, abs=1e-300)
    assert gy == pytest.approx(-fy, rel=1e-14, abs=1e-300)


@settings(max_examples=400, deadline=None)
@given(creep, creep, st.floats(min_value=1e3, max_value=2e5))
def test_polach_bounded_by_friction(nu_x, nu_y, N):
    fx, fy = _polach(nu_x, nu_y, 0.0, N=N)
    assert math.hypot(fx, fy) <= MU * N * (1 + 1e-12)


def test_polach_unloaded_wheel_carries_nothing():
    assert _polach(0.01, 0.01, 0.1, N=0.0) == (0.0, 0.0)
    assert _polach(0.0, 0.0, 0.0) == (0.0, 0.0)


@settings(max_examples=600, deadline=None)
@given(creep, creep, spin, st.floats(min_value=1e2, max_value=4e5), st.floats(min_value=0.3, max_value=3.0),
       st.sampled_from(["all", "pure_spin", "no_spin", "spin_opposes"]))
def test_polach_scaled_is_polach_creep_to_rounding(nu_x, nu_y, nu_s, N, ab, case):
    """The profile kernel's form (N-independent factors once, then each N by its cube root)
    gives polach_creep's forces to rounding: the identity N = (N^(1/3))^3 is all it uses."""
    if case == "pure_spin":
        nu_x = nu_y = 0.0
    elif case == "no_spin":
        nu_s = 0.0
    elif case == "spin_opposes":
        nu_s = -math.copysign(abs(nu_s), nu_y)
    ca, cb = A_EX / np.cbrt(Q0) * math.sqrt(ab), B_EX / np.cbrt(Q0) / math.sqrt(ab)
    n = float(np.cbrt(N))
    a, b = ca * n, cb * n
    ref = polach_creep(nu_x, nu_y, nu_s, N, a, b, MU, G, C11_EX, C22_EX, C23_EX, K_S_EX)
    f = polach_factors(nu_x, nu_y, nu_s, ca, cb, MU, G, C11_EX, C22_EX, C23_EX, K_S_EX)
    got = polach_scaled(f, N, n, 1.0 / n)
    for g, r in zip(got, ref):
        assert abs(g - r) <= 1e-13 * MU * N
    assert polach_scaled(f, 0.0, 0.0, 0.0) == (0.0, 0.0)


def test_profile_kernel_cube_root_from_a_nearby_estimate():
    """_cbrt_near: within 2 ulp of the cube root from any estimate within 1 % in N (one or two
    Halley steps), and the full cube root from a far, zero or missing estimate."""
    from mbsrail.physics.profile_contact import _cbrt_near
    from mbsrail.physics.wheelrail import _cbrt

    rng = np.random.default_rng(5)
    cq = float(np.cbrt(Q0))
    for N in np.concatenate([Q0 * 10 ** rng.uniform(-3, 1, 300), [1e-3, 1.0, 4.1 * Q0]]):
        exact = float(np.cbrt(N))
        for rel in np.concatenate([rng.uniform(-1e-2, 1e-2, 20), rng.uniform(-1e-5, 1e-5, 5), [0.0, 0.3, -0.5]]):
            y = float(np.cbrt(N * (1.0 + rel)))
            assert abs(_cbrt_near(N, y, cq, Q0) / exact - 1.0) <= 4.5e-16
        for y in (0.0, math.nan, 3.0 * exact):
            assert _cbrt_near(N, y, cq, Q0) == _cbrt(N, cq, Q0)
    assert _cbrt_near(0.0, cq, cq, Q0) == 0.0 and _cbrt_near(-1.0, cq, cq, Q0) == 0.0


def test_vectorised_elliptic_integrals_against_scipy():
    """physics.hertz.ellipke_array (the AGM, no scipy at import) against scipy.special."""
    from scipy.special import ellipe, ellipk

    from mbsrail.physics.hertz import ellipke, ellipke_array

    m = np.concatenate([np.linspace(0.0, 0.99, 200), 1.0 - np.logspace(-2, -9, 50)])
    K, E = ellipke_array(m)
    np.testing.assert_allclose(K, ellipk(m), rtol=2e-15)
    np.testing.assert_allclose(E, ellipe(m), rtol=2e-15)
    assert ellipke(0.3) == pytest.approx((ellipk(0.3), ellipe(0.3)), rel=1e-15)
