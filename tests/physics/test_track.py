"""Track alignment: ORE B176 PSD, band variances, synthesis (seed eq. 2.1 with E1), lookup and
the per-wheelset delays (eqs 2.2-2.4 with E2).

Every reference is either a published value (DOMAIN.md sec. 1: constants, GENSYS table, band rms
table) or computed here independently: the PSD integral by scipy.integrate.quad, the alignment
by summing the cosines directly, band energies by an FFT of the realisation.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from mbsrail.model import build_model
from mbsrail.physics import track

OMEGA_C, OMEGA_R = 0.8246, 0.0206  # rad/m (DOMAIN sec. 1.1)
A_LAT = {"low": 2.119e-7, "high": 6.125e-7}  # m rad
A_VERT = {"low": 4.032e-7, "high": 1.080e-6}


def psd(omega, A):
    """ORE B176 one-sided PSD written out here (DOMAIN sec. 1.1)."""
    return A * OMEGA_C**2 / ((omega**2 + OMEGA_R**2) * (omega**2 + OMEGA_C**2))


def band_var_quad(A, lam_min, lam_max):
    return quad(psd, 2 * math.pi / lam_max, 2 * math.pi / lam_min, args=(A,), epsabs=0, epsrel=1e-12, limit=200)[0]


def cosine_sum(h: track.Harmonics, x: np.ndarray):
    """zeta, zeta', zeta'' by direct summation of eq. 2.1 (E1)."""
    arg = np.outer(x, h.omega) + h.phase
    z0 = np.cos(arg) @ h.amplitude
    z1 = -np.sin(arg) @ (h.amplitude * h.omega)
    z2 = -np.cos(arg) @ (h.amplitude * h.omega**2)
    return z0, z1, z2


def test_constants():
    assert track.OMEGA_C == OMEGA_C and track.OMEGA_R == OMEGA_R
    assert track.SPECTRUM_LEVELS == {"ore_b176_low": A_LAT["low"], "ore_b176_high": A_LAT["high"]}


def test_psd_against_gensys_table():
    """DOMAIN sec. 1.1: GENSYS tabulates 2 pi S(2 pi f) for 'ORE B176 high'."""
    for wavelength, lateral, vertical in ((50.0, 2.3194e-4, 4.0897e-4), (10.0, 6.1608e-6, 1.0863e-5),
                                          (5.0, 7.3333e-7, 1.2931e-6)):
        om = 2 * math.pi / wavelength
        assert 2 * math.pi * track.ore_b176_psd(om, A_LAT["high"]) == pytest.approx(lateral, rel=1e-4)
        assert 2 * math.pi * track.ore_b176_psd(om, A_VERT["high"]) == pytest.approx(vertical, rel=1e-4)
    om = np.geomspace(1e-3, 10, 50)
    np.testing.assert_allclose(track.ore_b176_psd(om, 3e-7), psd(om, 3e-7), rtol=1e-14)


# DOMAIN sec. 1.2: sigma [mm] per band (3-25, 25-70, 3-70, 1-150 m)
BANDS = ((3, 25), (25, 70), (3, 70), (1, 150))
RMS_TABLE = {
    ("lat", "low"): (0.714, 1.197, 1.393, 2.077),
    ("lat", "high"): (1.213, 2.035, 2.369, 3.531),
    ("vert", "low"): (0.984, 1.651, 1.922, 2.865),
    ("vert", "high"): (1.611, 2.702, 3.145, 4.689),
}


@pytest.mark.parametrize("key", sorted(RMS_TABLE))
def test_band_rms_table(key):
    A = (A_LAT if key[0] == "lat" else A_VERT)[key[1]]
    for (lo, hi), sigma_mm in zip(BANDS, RMS_TABLE[key]):
        var = band_var_quad(A, lo, hi)
        assert math.sqrt(var) * 1e3 == pytest.approx(sigma_mm, abs=6e-4)
        assert track.band_variance(A, lo, hi) == pytest.approx(var, rel=1e-9)


@pytest.fixture(scope="module")
def realisation():
    """Lateral low, 3-70 m, N = 1000, seed 7, over 20 km (DOMAIN sec. 1.4 check)."""
    h = track.harmonics(A_LAT["low"], 3.0, 70.0, 1000, seed=7)
    grid = track.grid_from_harmonics(h, 20000.0, 0.1)
    return h, grid


def test_amplitudes_are_one_sided(realisation):
    """Each cosine carries S dOmega: sum Z_k^2 / 2 is the midpoint rule of the PSD integral."""
    h, _ = realisation
    assert np.sum(h.amplitude**2) / 2 == pytest.approx(band_var_quad(A_LAT["low"], 3.0, 70.0), rel=2e-3)
    assert np.all((h.omega > 2 * math.pi / 70) & (h.omega < 2 * math.pi / 3))
    assert np.all((h.phase >= 0) & (h.phase < 2 * math.pi))


def test_generated_variance_matches_psd_integral(realisation):
    h, grid = realisation
    var_target = band_var_quad(A_LAT["low"], 3.0, 70.0)
    z = grid.z0[: int(20000 / grid.dx) + 1]
    var = float(np.mean(z**2))
    assert var == pytest.approx(var_target, rel=0.03)
    assert math.sqrt(var_target) * 1e3 == pytest.approx(1.393, abs=6e-4)


def test_generated_spectrum_shape(realisation):
    """Band energies of the realisation (FFT, Parseval) follow the PSD in four sub-bands."""
    _, grid = realisation
    n = int(20000 / grid.dx)
    z = grid.z0[:n]
    spec = np.abs(np.fft.rfft(z)) ** 2 * 2 / n**2  # variance per bin (one-sided)
    om = 2 * math.pi * np.fft.rfftfreq(n, grid.dx)
    for lo, hi in ((3, 6), (6, 15), (15, 35), (35, 70)):
        m = (om >= 2 * math.pi / hi) & (om < 2 * math.pi / lo)
        assert spec[m].sum() == pytest.approx(band_var_quad(A_LAT["low"], lo, hi), rel=0.03), (lo, hi)


def test_grid_matches_direct_cosine_sum(realisation, rng):
    """The grid (FFT synthesis) and its Hermite lookup against eq. 2.1 summed directly."""
    h, grid = realisation
    x = rng.uniform(0.05, 19990.0, 300)
    z0, z1, z2 = cosine_sum(h, x)
    look = np.array([track.alignment_at(xi, grid.z0, grid.z1, grid.z2, grid.dx) for xi in x])
    s0, s1, s2 = (np.sqrt(np.mean(v**2)) for v in (z0, z1, z2))
    assert np.max(np.abs(look[:, 0] - z0)) < 1e-5 * s0
    assert np.max(np.abs(look[:, 1] - z1)) < 1e-3 * s1
    assert np.max(np.abs(look[:, 2] - z2)) < 2e-2 * s2
    # on the grid nodes the stored values are the exact sums (up to rounding of Omega x ~ 1e4 rad)
    nodes = np.array([0, 1, 511, 512, 513, 100000, 199999])
    e0, e1, e2 = cosine_sum(h, nodes * grid.dx)
    np.testing.assert_allclose(grid.z0[nodes], e0, rtol=0, atol=1e-10 * s0)
    np.testing.assert_allclose(grid.z1[nodes], e1, rtol=0, atol=1e-10 * s1)
    np.testing.assert_allclose(grid.z2[nodes], e2, rtol=0, atol=1e-10 * s2)


def test_zero_before_track_start(realisation):
    _, grid = realisation
    for x in (-5.0, -1e-9, 0.0):
        assert track.alignment_at(x, grid.z0, grid.z1, grid.z2, grid.dx) == (0.0, 0.0, 0.0)


def test_seed_reproducibility():
    a = track.harmonics(A_LAT["low"], 3.0, 150.0, 1000, seed=1)
    b = track.harmonics(A_LAT["low"], 3.0, 150.0, 1000, seed=1)
    c = track.harmonics(A_LAT["low"], 3.0, 150.0, 1000, seed=2)
    ga, gb, gc = (track.grid_from_harmonics(h, 500.0, 0.1) for h in (a, b, c))
    for u, v in zip(ga[:3], gb[:3]):
        assert np.array_equal(u, v)
    assert not np.array_equal(a.phase, c.phase)
    assert np.max(np.abs(ga.z0 - gc.z0)) > 0.1 * np.std(ga.z0)


def test_scene_seed_reproducibility(make_model):
    base = {"simulation.duration": 2.0, "simulation.transient": 0.5}
    m1, m2 = make_model(base), make_model(base)
    m3 = make_model({**base, "track.irregularity.seed": 2})
    assert np.array_equal(m1.track.z0, m2.track.z0) and np.array_equal(m1.track.z2, m2.track.z2)
    assert not np.array_equal(m1.track.z0, m3.track.z0)


def test_mirror_scale_negates_alignment(make_model):
    base = {"simulation.duration": 2.0, "simulation.transient": 0.5}
    m1, m2 = make_model(base), make_model({**base, "track.irregularity.scale": -1.0})
    for u, v in zip(m1.track[:3], m2.track[:3]):
        assert np.array_equal(u, -v)


def test_no_irregularity_is_zero(make_model):
    m = make_model({"track.irregularity.spectrum": "none", "simulation.duration": 2.0, "simulation.transient": 0.5})
    assert not np.any(m.track.z0) and not np.any(m.track.z1) and not np.any(m.track.z2)


def test_wheelset_delays_in_run(make_scene):
    """Wheelset j sees zeta(V t - d_j), d = 0, 2a_b, 2a_c, 2a_c + 2a_b = 0, 2.56, 19, 21.56 m
    (Table 1 with erratum E2), and zeta = 0 before the track starts (eq. 2.2)."""
    from mbsrail.engines import reference

    sc = {"simulation.duration": 1.0, "simulation.transient": 0.5, "track.speed_kmh": 100.0}
    scene = make_scene(sc)
    model = build_model(scene)
    irr = scene.track.irregularity
    h = track.harmonics(track.A_LOW, irr.wavelength_min, irr.wavelength_max, irr.harmonics, irr.seed)
    res = reference.simulate(model)
    V = 100 / 3.6
    for j, d in enumerate((0.0, 2.56, 19.0, 21.56), start=1):
        x = V * res.t - d
        expect = np.where(x > 0, cosine_sum(h, np.maximum(x, 0.0))[0], 0.0)
        got = res.channels[f"wheelset{j}/zeta"]
        np.testing.assert_allclose(got, expect, rtol=0, atol=1e-8)


def test_constant_speed_law_is_exactly_v_t():
    """Constant speed is the one-point speed law: its look-up returns (V t, V, 0) to the bit, so
    the constant-speed runs keep their arithmetic; before t = 0 every law holds its first speed."""
    from mbsrail.physics.speed import constant_speed, evaluate, speed_law

    rng = np.random.default_rng(7)
    t = np.concatenate([rng.uniform(0.0, 100.0, 1000), [0.0, 0.005, 25.0]])
    for V in (200 / 3.6, 1.0 / 3.0, 83.33):
        X, Vt, A = evaluate(constant_speed(V), t)
        assert np.array_equal(X, V * t) and np.all(Vt == V) and np.all(A == 0.0)
    X, Vt, A = evaluate(speed_law([[0, 100], [10, 200]]), np.array([-2.0, 5.0, 10.0, 20.0]))
    v0, v1 = 100 / 3.6, 200 / 3.6
    np.testing.assert_allclose(X, [-2 * v0, 5 * v0 + 0.5 * (v1 - v0) / 10 * 25, 10 * (v0 + v1) / 2,
                                   10 * (v0 + v1) / 2 + 10 * v1], rtol=1e-14)
    np.testing.assert_allclose(Vt, [v0, (v0 + v1) / 2, v1, v1], rtol=1e-14)
    np.testing.assert_allclose(A, [0.0, (v1 - v0) / 10, 0.0, 0.0], atol=1e-15)
