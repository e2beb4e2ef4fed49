"""The frequency engine on ``contact.geometry: profiles`` (issue 18): the contact-geometry table
linearised at the scene's amplitude, against the circular scene, the EN 15302 conicity and the
time domain (slow)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import mbsrail
from mbsrail.engines import frequency as fr
from mbsrail.engines._equivalent import equivalent_contact
from mbsrail.engines._linearised import jacobians
from mbsrail.physics.profile_contact import PT_C22, ProfileContact

ROOT = Path(__file__).resolve().parents[2]
PROFILES = ROOT / "scenes" / "ref_profiles.yaml"
REF = ROOT / "scenes" / "ref.yaml"


def freq(path, **ov):
    return mbsrail.load_scene(path, {"simulation.engine": "frequency", "output.mcap": False, **ov})


@pytest.fixture(scope="module")
def profiles_run():
    return mbsrail.simulate(freq(PROFILES))


def test_the_profile_scene_is_not_the_circular_scene(profiles_run):
    circ = mbsrail.simulate(freq(REF)).summary
    s = profiles_run.summary
    assert profiles_run.ok and circ.derived["gamma_e"] == pytest.approx(0.1237)
    # gamma_e of the table by EN 15302 at 3 mm (mbsrail.profiles.conicity), not the seed's 0.1237
    assert s.derived["gamma_e"] == pytest.approx(0.184, abs=5e-4)
    for p in ("front", "rear"):  # the table's higher conicity: a clearly larger response
        assert s.rms_lateral_acceleration[p] > 1.1 * circ.rms_lateral_acceleration[p]


def test_the_table_is_linearised_at_the_scene_amplitude(profiles_run):
    """Default 3 mm (EN 15302's reference amplitude): the linear vehicle's rolling-radius slope is
    the first-harmonic conicity at 3 mm, within 1.5 % of EN 15302 Annex B's (a different method,
    the same amplitude); a scene amplitude of 4 mm its own conicity (EN 15302: 0.165) and response."""
    fd = profiles_run.summary.extra["frequency_domain"]
    assert fd["equivalent_amplitude_m"] == fr.EQUIVALENT_AMPLITUDE_M == 0.003
    en = profiles_run.summary.derived["tan_gamma_e_en15302"]
    assert fd["tan_gamma_e_linearised"] == pytest.approx(en["3mm"], rel=0.015)
    r4 = mbsrail.simulate(freq(PROFILES, **{"contact.equivalent_amplitude": 0.004}))
    fd4 = r4.summary.extra["frequency_domain"]
    assert fd4["equivalent_amplitude_m"] == 0.004
    assert fd4["tan_gamma_e_linearised"] == pytest.approx(en["4mm"], rel=0.015)
    assert fd4["tan_gamma_e_linearised"] < 0.95 * fd["tan_gamma_e_linearised"]
    assert r4.summary.rms_lateral_acceleration["rear"] != pytest.approx(
        profiles_run.summary.rms_lateral_acceleration["rear"], rel=0.02)


def test_the_model_is_build_model_and_the_jacobian_is_the_reference_engines():
    sc = fr.linear_scene(freq(PROFILES))
    m = fr.model_of(freq(PROFILES))
    assert isinstance(m.contact, ProfileContact)
    lin = mbsrail.linearize(sc, engine="reference")
    A = jacobians(m)[0][:, :lin.A.shape[0]]
    assert np.allclose(A, lin.A, rtol=0, atol=1e-9 * np.abs(lin.A).max())


def test_equivalent_gains_scale_the_tables_own_creep_coefficients():
    """Linear creep on the table: unit gains are the model itself; the lateral creep force is
    linear in the table's C22, so halving C22 halves the creep share of the wheelset's lateral-force
    derivative with respect to its lateral velocity (the suspension's share cancels in the
    differences; the normal-force balance, which holds T_y, couples it back by ~1 %)."""
    m = fr.model_of(freq(PROFILES, **{"contact.creep_law": "linear"}))
    cc = m.contact
    one, half, zero = (equivalent_contact(cc, 1.0, g, 0.0) for g in (1.0, 0.5, 0.0))
    assert np.allclose(half.tab[:, PT_C22], 0.5 * cc.tab[:, PT_C22]) and not np.shares_memory(half.tab, cc.tab)
    assert np.array_equal(jacobians(m, cc=one)[0], jacobians(m)[0])
    col = row = 17 + 9  # y'_1 and y''_1: wheelset 1's lateral velocity and acceleration
    j1, jh, j0 = (jacobians(m, cc=c)[0][row, col] for c in (one, half, zero))
    assert (jh - j0) == pytest.approx(0.5 * (j1 - j0), rel=0.03) and abs(j1 - j0) > 10


def test_statistical_linearisation_on_profiles_converges():
    r = mbsrail.simulate(freq(PROFILES, **{"simulation.linearisation": "statistical"}))
    g = r.summary.extra["frequency_domain"]["equivalent_gains"]
    assert r.ok and g["converged"]
    for w in g["per_wheelset"].values():  # Polach saturates nu_x (g_x < 1); the table has no flange spring
        assert 0 < w["g_x"] < 1 and 0 < w["g_y"] and w["k_flange_eq_N_per_m"] == 0.0


@pytest.mark.slow
def test_profiles_match_the_time_domain_at_the_critical_points():
    """6 realisations x 65 s of the reference engine on the table (non-linear, two-point contact)
    against the frequency engine (tangent, the scene's method): at the front and rear floor points,
    which carry the largest r.m.s., within 9.4 %, the largest gap README's Verification states for
    the statistical linearisation (c_yb = 1e5). Measured (tools/verify_frequency.py profiles):
    -2.7 / -4.9 %; the centre (not asserted) is under-predicted by 16 %: README's Verification."""
    from mbsrail.commands.compare import time_domain

    td = time_domain(mbsrail.load_scene(PROFILES, {"simulation.engine": "reference", "output.mcap": False}), 6,
                     duration=65.0)
    fq = mbsrail.simulate(freq(PROFILES)).summary.rms_lateral_acceleration
    circ = mbsrail.simulate(freq(REF)).summary.rms_lateral_acceleration
    for p in ("front", "rear"):
        assert abs(fq[p] / td["mean"][p] - 1) < 0.094, (p, fq[p], td["mean"][p])
        assert abs(circ[p] / td["mean"][p] - 1) > 0.12  # the circular contact did not match


def test_a_table_without_an_amplitude_is_refused_by_the_engine():
    """respond() on build_model's own profile model (the table's local slope at u = 0, next to
    S1002/60E1's contact jump) names the key to set; model_of supplies the default."""
    from mbsrail.model import build_model
    from mbsrail.scene.schema import SceneError

    sc = freq(PROFILES)
    with pytest.raises(SceneError, match="contact.equivalent_amplitude"):
        fr.respond(build_model(sc, alignment=False))
    assert fr.linear_scene(freq(REF)) is not None and fr.linear_scene(freq(REF)).contact.equivalent_amplitude is None
