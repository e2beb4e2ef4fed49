"""Both engines on the contact-geometry table (issue 13, item 3 and its dynamics verification).

Independent references: the seed's circular linearisation (the circle-on-circle table must
reproduce it, DOMAIN.md sec. 7), Klingel's kinematic wavelength at the EN 15302 conicity of the
motion's amplitude, the ordering of critical speeds with conicity, and the two engines against
each other.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import mbsrail
from mbsrail.engines import reference
from mbsrail.model import build_model
from mbsrail.physics.profile_contact import ProfileContact, contact_from_table, equivalent_table
from mbsrail.profiles import make_profile
from mbsrail.profiles.conicity import conicity_en15302
from mbsrail.profiles.contact_table import Side, contact_table, geometry_table, setup_from_scene
from mbsrail.scene.schema import SceneError

R0, E0, G0, RW, RR = 0.4598, 0.754, 0.0495, 0.5, 0.3
NO_TRACK = {"track.irregularity.spectrum": "none"}


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    # one table cache for the module (the tables build in about 1 s each)
    monkeypatch.setenv("MBSRAIL_CACHE", str(tmp_path_factory.getbasetemp() / "profile-cache"))


@pytest.fixture(scope="module")
def circle_table():
    """Circular wheel rho_w = 0.5 (concave) on rail rho_r = 0.3, placed for r0, e0, gamma0 of
    the seed (as tests/physics/test_geometry.py)."""
    s = np.linspace(-0.06, 0.06, 2401)
    F = RW * math.cos(G0) - np.sqrt(RW**2 - (s - RW * math.sin(G0)) ** 2)
    D = RR * math.cos(G0) - np.sqrt(RR**2 - (s - RR * math.sin(G0)) ** 2)
    side = Side(make_profile(s, F, "wheel", "circle wheel"), make_profile(s, D, "rail", "circle rail"),
                b_w=E0, y_r=E0, z_r=0.0, r0=R0)
    return contact_table(side, side, y_max=0.012, dy=5e-5)


def _pair(make_scene, circle_table, overrides):
    """The seed's circular model (gamma_e from eq. 3.10 with E3, as the exact geometry has it)
    and the same model on the circle-on-circle table."""
    sc = make_scene({"contact.gamma_e": "derived", "simulation.engine": "reference"} | overrides)
    m = build_model(sc)
    pc, _ = contact_from_table(m.contact, circle_table, sc.contact.E, sc.contact.nu)
    return m, dataclasses.replace(m, contact=pc)


def _upper_eigs(model):
    lam = np.linalg.eigvals(reference.jacobian(model))
    lam = lam[(lam.imag >= 0) & (np.abs(lam) > 1e-6)]
    return lam[np.lexsort((lam.imag, lam.real))]


@pytest.mark.parametrize("speed", [100.0, 250.0])
def test_circle_table_reproduces_the_circular_eigenvalues(make_scene, circle_table, speed):
    circ, prof = _pair(make_scene, circle_table, {"track.speed_kmh": speed})
    assert isinstance(prof.contact, ProfileContact) and not isinstance(circ.contact, ProfileContact)
    a, b = _upper_eigs(circ), _upper_eigs(prof)
    assert a.size == b.size
    rel = np.abs(b - a) / np.abs(a)
    # the seed's linear formulas against the exact circle geometry: roll 0.0677 vs 0.06775 per m,
    # eps_r 5.325 vs 5.331, the e phi' sin(gamma) part of the lateral creepage (0.25 %)
    assert rel.max() < 0.01, (a[rel.argmax()], b[rel.argmax()])
    # the oscillatory modes (suspension, hunting) much closer
    osc = np.abs(a.imag) > 1.0
    assert rel[osc].max() < 2e-3


def test_circle_table_reproduces_a_short_run(make_scene, circle_table):
    circ, prof = _pair(make_scene, circle_table, {"simulation.duration": 3.0, "simulation.transient": 1.0})
    rc, rp = reference.simulate(circ), reference.simulate(prof)
    assert rc.ok and rp.ok
    for p in ("centre", "front", "rear"):
        m = rc.t >= 1.0
        a = np.sqrt(np.mean(rc.channels[f"floor/{p}/a_y"][m] ** 2))
        b = np.sqrt(np.mean(rp.channels[f"floor/{p}/a_y"][m] ** 2))
        assert b == pytest.approx(a, rel=0.01)
    # the wheelsets' lateral motion too. (Not the wheel loads: the exact geometry's load transfer
    # includes the lateral shift of the contact points, 2.5 u on this conformal pair, which the
    # seed's e0 in eq. 3.5 leaves out: about 1 kN per wheel at u = 2 mm.)
    for j in (1, 3):
        x, y = rc.channels[f"wheelset{j}/y"], rp.channels[f"wheelset{j}/y"]
        assert np.sqrt(np.mean((x - y) ** 2)) < 0.02 * np.sqrt(np.mean(x**2))
    total = rp.channels["wheelset1/wheel1/Q"] + rp.channels["wheelset1/wheel2/Q"]
    assert np.allclose(total, 2 * prof.contact.Q0, rtol=1e-6)  # eq. 3.4 at every sample


def _crossings(x, y):
    k = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    return x[k] - y[k] * (x[k + 1] - x[k]) / (y[k + 1] - y[k])


def test_kinematic_wavelength_of_a_free_wheelset_is_klingels_at_the_en15302_conicity():
    """A nearly free wheelset (primary suspension 1 N/m, 1 N s/m) at 36 km/h, started 3 mm off
    centre on S1002 / 60E1 1:40: each cycle's wavelength against Klingel's 2 pi sqrt(r0 e0 /
    tan gamma_e) at the EN 15302 conicity of that cycle's amplitude (the motion decays slowly,
    so the cycles sweep 1.5-2.8 mm, where tan gamma_e changes by half)."""
    V = 36.0
    soft = {"vehicle.k_yb": 1.0, "vehicle.k_xb": 1.0, "vehicle.c_yb": 1.0, "vehicle.c_xb": 1.0}
    sc = mbsrail.load_scene("scenes/ref_profiles.yaml", NO_TRACK | soft | {
        "simulation.engine": "reference", "track.speed_kmh": V, "simulation.duration": 6.0,
        "simulation.transient": 0.0, "simulation.step": 2e-4, "simulation.output_rate": 1000.0,
        "simulation.initial": {"wheelset1/y": 0.003}})
    run = mbsrail.simulate(sc)
    assert run.status == "ok", run.message
    x, y = run.t * V / 3.6, run["wheelset1/y"]
    zc = _crossings(x, y)
    assert zc.size >= 5
    df, _ = geometry_table(setup_from_scene(sc))
    i0 = int(np.argmin(np.abs(df["y"].to_numpy())))
    r0 = float(df["r_L"].iloc[i0])
    e0 = float(df["Yc_L"].iloc[i0])
    # the seed's creepage (and the table's roll) lengthen the wavelength by sqrt(1 + lambda)
    lam = r0 * float(np.polyfit(df["y"][np.abs(df["y"]) < 2e-4], df["phi"][np.abs(df["y"]) < 2e-4], 1)[0])
    for a, b in zip(zc[:-1], zc[1:]):
        amp = float(np.max(np.abs(y[(x >= a) & (x < b)])))
        g = conicity_en15302(df["y"] * 1e3, df["dr"] * 1e3, [amp * 1e3])[0]
        klingel = 2 * math.pi * math.sqrt(r0 * e0 / g)
        assert b - a == pytest.approx(klingel, rel=0.03), (amp, g)
        assert b - a == pytest.approx(klingel * math.sqrt(1 + lam), rel=0.01)


def _growth(scene, speed):
    return float(np.max(mbsrail.linearize(scene, engine="reference", speed_kmh=speed).eigen().eigenvalues.real))


def _critical_speed(scene, lo=40.0, hi=600.0, tol=1.0):
    """The lowest speed [km/h] with a growing mode of the linearised vehicle (bisection)."""
    if _growth(scene, hi) <= 0:
        return math.inf
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _growth(scene, mid) <= 0 else (lo, mid)
    return 0.5 * (lo + hi)


def test_linear_critical_speed_falls_with_conicity_across_a_gauge_sweep():
    """Gauge 1432-1437 mm, the table equivalently linearised at 3 mm (contact.equivalent_amplitude):
    narrower gauge, higher EN 15302 conicity, lower critical speed, monotonically."""
    rows = []
    for gauge in (1.432, 1.433, 1.434, 1.435, 1.436, 1.437):
        sc = mbsrail.load_scene("scenes/ref_profiles.yaml", NO_TRACK | {
            "track.gauge": gauge, "contact.equivalent_amplitude": 0.003})
        rows.append((build_model(sc).derived["tan_gamma_e_3mm"], _critical_speed(sc)))
    con, vc = np.array(rows).T
    order = np.argsort(con)
    assert np.all(np.diff(con) < 0)  # conicity falls with widening gauge (PROFILES.md)
    assert np.all(np.diff(vc[order]) < 0), rows
    # and the speeds are physical: a passenger coach, 150-450 km/h
    assert 150 < vc.min() and vc.max() < 450


def test_equivalent_table_linearises_delta_r_to_the_harmonic_conicity():
    """The first-harmonic linearisation of the table at 3 mm: Delta r becomes a straight line of
    slope 2 tan(gamma_e), tan(gamma_e) by the harmonic method (an independent integration)."""
    from mbsrail.profiles.conicity import conicity_harmonic

    sc = mbsrail.load_scene("scenes/ref_profiles.yaml")
    df, _ = geometry_table(setup_from_scene(sc))
    eq = equivalent_table(df, 0.003)
    slope = np.polyfit(eq["y"], eq["dr"], 1)[0]
    assert slope / 2 == pytest.approx(conicity_harmonic(df["y"] * 1e3, df["dr"] * 1e3, [3.0])[0], rel=2e-3)
    assert np.all(eq["n_L"] == 1) and np.all(np.isnan(eq["gap2_L"]))


def test_derived_has_the_en15302_conicity():
    sc = mbsrail.load_scene("scenes/ref_profiles.yaml", NO_TRACK)
    d = build_model(sc).derived
    df, _ = geometry_table(setup_from_scene(sc))
    ref = conicity_en15302(df["y"] * 1e3, df["dr"] * 1e3, [1, 3, 7])
    assert d["tan_gamma_e_en15302"]["1mm"] == pytest.approx(ref[0], rel=1e-9)
    assert d["tan_gamma_e_3mm"] == pytest.approx(ref[1], rel=1e-9) == d["tan_gamma_e_en15302"]["3mm"]
    assert d["tan_gamma_e_en15302"]["7mm"] == pytest.approx(ref[2], rel=1e-9)
    assert 0.17 < d["tan_gamma_e_3mm"] < 0.20  # PROFILES.md: about 0.18 for S1002/60E1 1:40 at 1435
    # the 1:20 rail: much lower (README: 0.009)
    d20 = build_model(mbsrail.load_scene("scenes/ref_profiles_1in20.yaml", NO_TRACK)).derived
    assert d20["tan_gamma_e_3mm"] < 0.3 * d["tan_gamma_e_3mm"]


def test_static_balance_on_profiles():
    """Centred and at rest on S1002/60E1: the wheel loads add up to 2 Q0 (3.4), no lateral force
    and no yaw moment by symmetry (the two wheels' longitudinal forces are equal, not zero: each
    wheel touches at two points 8 um apart in height with different radii); off centre the lateral
    force pulls back toward the centre (gravitational stiffness)."""
    sc = mbsrail.load_scene("scenes/ref_profiles.yaml", NO_TRACK)
    m = build_model(sc)
    c = m.contact
    from mbsrail.physics.profile_contact import profile_wheelset_loads

    r = profile_wheelset_loads(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, m.V, c)
    assert r[7] + r[8] == pytest.approx(2 * c.Q0, rel=1e-6)
    assert abs(r[0]) < 1e-6 * c.Q0 and abs(r[1]) < 1e-6 * c.Q0
    assert r[3] == pytest.approx(r[4], rel=1e-9) and r[7] == pytest.approx(r[8], rel=1e-9)
    for u in (0.002, 0.004):
        rp = profile_wheelset_loads(u, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, m.V, c)
        rm = profile_wheelset_loads(-u, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, m.V, c)
        assert rp[7] + rp[8] == pytest.approx(2 * c.Q0, rel=1e-6)
        assert rp[0] < 0 and rm[0] == pytest.approx(-rp[0], rel=1e-6)  # mirror symmetry


def test_flange_contact_is_a_contact_point_not_a_spring():
    """Beyond the flange jump the left wheel runs on its flange: the lateral force is N sin(gamma)
    of a steep contact (reported as Y_sigma), the vertical balance still holds, and Y/Q of the
    flanging wheel is that of the flange angle (Nadal's limit at mu = 0 is tan(gamma))."""
    sc = mbsrail.load_scene("scenes/ref_profiles.yaml", NO_TRACK)
    m = build_model(sc)
    c = m.contact
    from mbsrail.physics.profile_contact import profile_wheelset_loads

    u = c.half_sigma + 1e-3
    r = profile_wheelset_loads(u, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, m.V, c)
    F_y, Y1, Y2, Q1, Q2, y_sig = r[0], r[5], r[6], r[7], r[8], r[11]
    assert Q1 + Q2 == pytest.approx(2 * c.Q0, rel=1e-6)
    assert y_sig > 0.2 * c.Q0 and F_y == pytest.approx(Y1 + Y2 - y_sig)
    df, _ = geometry_table(setup_from_scene(sc))
    g = float(np.interp(u, df["y"], df["gamma_L"]))
    assert g > 0.8
    # no creep at rest, so the flanging wheel's Y/Q is -tan(gamma) of its flange point, less the
    # tread's share of Q (the tread carries the rest of the load)
    assert (Y1 - y_sig) / Q1 < 0 and abs((Y1 - y_sig) / Q1) <= math.tan(g) * 1.0001


def test_wheel_rail_forces_do_not_jump_where_a_second_contact_point_vanishes():
    """New S1002 on 60E1: near |y| = 0.4 mm the hump of the gap between a wheel's contact and its
    second candidate sinks to nothing, 7 um above the rail, well within the elastic approach.
    Dropping the candidate there made F_y jump by 700 N within one 5 um cell of the table, some
    130 times the steps beside it; the candidate now fades out with its hump
    (mbsrail.physics.profile_contact.faded_gap). Across the tread and the flange's onset (to 6.2
    mm, with the creepage of rolling at V) no 5 um step of F_y, Q1 or Q2 is more than 10 times
    the larger of its neighbours."""
    sc = mbsrail.load_scene("scenes/ref_profiles.yaml", NO_TRACK)
    m = build_model(sc)
    c = m.contact
    from mbsrail.physics.profile_contact import profile_wheelset_loads

    k0, k1 = (int(round((u - c.u0) / c.du)) for u in (-6.2e-3, 6.2e-3))
    rows = [profile_wheelset_loads(c.u0 + k * c.du, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, m.V, c)
            for k in range(k0, k1 + 1)]
    F = np.array([[r[0], r[7], r[8]] for r in rows])
    d = np.abs(np.diff(F, axis=0))
    beside = np.maximum(np.vstack([d[1:], d[-1:]]), np.vstack([d[:1], d[:-1]]))
    assert (d / (beside + 1e-9)).max() < 10.0
    tread = np.abs(c.u0 + np.arange(k0, k1) * c.du) < 1e-3
    assert d[tread, 0].max() < 350.0  # N per 5 um on the tread (the dropped candidate: 700 N in one)


def test_wheel_rail_forces_do_not_step_at_the_table_rows_in_flange_contact():
    """In flange contact (S1002/60E1 beyond |y| = 6.45 mm, the geometry rows 50 um apart) the
    roll's slope dphi/du falls from 17 to 5 rad/m, and the J_xw phi'' term of eq. 3.19 carries it
    into the normal forces. Taken as the slope of the linearly interpolated roll, dphi/du was
    constant between rows and jumped at each: F_y stepped by 3.7 kN at a row, Q by 1.6 kN. From
    the rows' piecewise cubic (mbsrail.physics.profile_contact.row_slope) it is continuous: no 5 um
    step of F_y, Q1 or Q2 differs from the step before by more than 2 % of the quantity's range
    over the flange (it was 10 %), on either side."""
    m = build_model(mbsrail.load_scene("scenes/ref_profiles.yaml", NO_TRACK))
    c = m.contact
    from mbsrail.physics.profile_contact import profile_wheelset_loads

    for lo, hi in ((6.45e-3, 7.2e-3), (-7.2e-3, -6.45e-3)):
        k0, k1 = (int(round((u - c.u0) / c.du)) for u in (lo, hi))
        rows = [profile_wheelset_loads(c.u0 + k * c.du, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, m.V, c)
                for k in range(k0, k1 + 1)]
        F = np.array([[r[0], r[7], r[8]] for r in rows])
        kink = np.abs(np.diff(F, 2, axis=0)).max(axis=0)
        assert np.all(kink <= 0.02 * np.ptp(F, axis=0)), (lo, kink, np.ptp(F, axis=0))


@pytest.mark.parametrize("formulation", ["rigid"])
def test_exudyn_and_reference_agree_on_profiles(formulation):
    pytest.importorskip("exudyn")
    short = {"simulation.duration": 3.0, "simulation.transient": 1.0, "simulation.exudyn_formulation": formulation}
    sc = mbsrail.load_scene("scenes/ref_profiles.yaml", short)
    ex = mbsrail.simulate(sc, engine="exudyn")
    rf = mbsrail.simulate(sc, engine="reference")
    assert ex.status == "ok" and rf.status == "ok"
    a = ex.summary.to_dict()["rms_lateral_acceleration"]
    b = rf.summary.to_dict()["rms_lateral_acceleration"]
    for p in ("centre", "front", "rear"):
        assert a[p] == pytest.approx(b[p], rel=0.01)
    # and the motion itself, sample by sample (the same contact code, two integrations; the wheel
    # load least closely: the first flange impacts at 2.5 ms, 1e-4 at 1 ms)
    for ch, tol in (("wheelset1/y", 0.01), ("wheelset4/y", 0.01), ("wheelset1/wheel1/Q", 0.03)):
        x, y = ex[ch], rf[ch]
        assert np.sqrt(np.mean((x - y) ** 2)) < tol * np.sqrt(np.mean((y - np.mean(y)) ** 2))


@pytest.mark.parametrize("formulation", ["rigid", "tree"])
def test_exudyn_under_a_speed_law_uses_the_profile_contact(formulation):
    """Issue 18: under track.speed_law the Exudyn kernel called the circular wheelset_loads
    on a profiles scene (the reference engine the table): after 1 s accelerating 120 -> 220 km/h
    the engines differed by 50 % of the wheelset's peak displacement. Both now share one
    wheel/rail kernel; they must agree as closely as at constant speed (1e-4 of the peak)."""
    pytest.importorskip("exudyn")
    sc = mbsrail.load_scene("scenes/ref_profiles.yaml", {
        "simulation.duration": 1.0, "simulation.transient": 0.0, "simulation.exudyn_formulation": formulation,
        "track.speed_law": [[0, 120], [1, 220]]})
    rf = mbsrail.simulate(sc, engine="reference")
    ex = mbsrail.simulate(sc, engine="exudyn")
    assert rf.ok and ex.ok
    for ch, tol in (("wheelset1/y", 1e-3), ("bogie1/alpha", 1e-3), ("floor/front/a_y", 1e-3),
                    ("wheelset1/wheel1/Q", 1e-3), ("wheelset1/wheel1/Y", 1e-2)):
        assert np.max(np.abs(ex[ch] - rf[ch])) < tol * np.max(np.abs(rf[ch])), ch


@pytest.mark.parametrize("overrides, key", [
    ({"track.gauge": 1.47, "vehicle.flangeback": 1.42}, "track.gauge"),
    ({"contact.wheel": "no_such_wheel.csv"}, "no_such_wheel.csv"),
    ({"contact.equivalent_amplitude": 0.003, "contact.geometry": "circular"}, "contact.equivalent_amplitude"),
])
def test_bad_profile_input_is_a_scene_error_naming_the_key(overrides, key, tmp_path, capsys):
    from mbsrail import run as run_cli

    with pytest.raises(SceneError, match=key.replace(".", r"\.")):
        build_model(mbsrail.load_scene("scenes/ref_profiles.yaml", overrides))
    argv = ["scenes/ref_profiles.yaml", "--out", str(tmp_path / "x"), "--quiet"]
    for k, v in overrides.items():
        argv += ["--set", f"{k}={v}"]
    try:
        code = run_cli.main(argv)
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    assert key in capsys.readouterr().err


def test_vectorised_hertz_matches_the_scalar_solution_and_the_sphere_approach():
    """The per-row Hertz of the table (an inverse on a grid of m = e^2) against the exact scalar
    solution of mbsrail.physics.hertz, and the approach delta against Hertz's sphere result
    delta = a^2 / R (A = B = 1 / 2R)."""
    from mbsrail.physics.hertz import hertz_coefficients
    from mbsrail.physics.profile_contact import _hertz_inverse

    E, nu = 2.1e11, 0.3
    solve = _hertz_inverse(nu, E)
    for r0, rw, rr in ((0.46, 0.5, 0.3), (0.43, 0.35, 0.3), (0.46, 0.5, 0.45), (0.46, 1e6, 0.3), (0.46, 0.31, 0.3)):
        A = 0.5 / r0
        B = 0.5 * (1 / rr - 1 / rw)
        ca, cb, cd, ab, clamped = solve(np.array([A]), np.array([B]))
        ref = hertz_coefficients(r0, rw, rr, E, nu)
        assert (ca[0], cb[0]) == pytest.approx((ref.ca, ref.cb), rel=1e-6)
        assert not clamped[0]
    # beyond Kalker's table (a/b > 10, a flange on a sharp gauge corner): held at a/b = 10, flagged
    ca, cb, cd, ab, clamped = solve(np.array([0.5 / 0.46]), np.array([0.5 * (1 / 0.012 + 1 / 0.02)]))
    assert clamped[0] and min(ab[0], 1 / ab[0]) == pytest.approx(0.1, rel=1e-6)
    R = 0.3
    ca, cb, cd, ab, _ = solve(np.array([0.5 / R]), np.array([0.5 / R]))
    assert ca[0] == pytest.approx(cb[0], rel=1e-6)
    assert cd[0] == pytest.approx(ca[0] ** 2 / R, rel=1e-5)  # delta = a^2 / R, both ~ N^(2/3)


@pytest.mark.parametrize("law", ["linear", "fastsim"])
def test_other_creep_laws_run_on_profiles(law):
    sc = mbsrail.load_scene("scenes/ref_profiles.yaml", {
        "contact.creep_law": law, "simulation.engine": "reference", "simulation.duration": 0.5,
        "simulation.transient": 0.1, "contact.fastsim_grid": 6})
    run = mbsrail.simulate(sc)
    assert run.status == "ok"
    q = run["wheelset1/wheel1/Q"] + run["wheelset1/wheel2/Q"]
    assert np.allclose(q, 2 * build_model(sc).contact.Q0, rtol=1e-6)


def test_viewer_draws_profiles_and_contact_points_on_them(tmp_path):
    """The 3D view on profiles: wheel profiles on each wheelset, rail profiles under it, and the
    contact points (read back from the .rrd) lie on the wheel profile of the wheelset frame: at the
    contact's lateral position the drawn wheel is at the contact's height (to 0.1 mm, the drawing
    being decimated), and the wheelset roll is the table's."""
    rr = pytest.importorskip("rerun")
    from rerun.chunk import RrdReader

    from mbsrail.recording.blueprint import log_motion, log_static
    from mbsrail.recording.shapes import body_angles

    sc = mbsrail.load_scene("scenes/ref_profiles.yaml", {
        "simulation.engine": "reference", "simulation.duration": 1.0, "simulation.transient": 0.2})
    run = mbsrail.simulate(sc)
    path = tmp_path / "view.rrd"
    rec = rr.RecordingStream("mbsrail-test")
    rec.save(str(path))
    log_static(rec, sc)
    log_motion(rec, sc, run.t, run.channels)
    rec.flush()
    del rec
    got: dict[str, list] = {}
    for chunk in RrdReader(path).stream():
        rb = chunk.to_record_batch()
        for col in ("Points3D:positions", "LineStrips3D:strips"):
            if col in rb.schema.names and ("contacts" in chunk.entity_path or "profile" in chunk.entity_path):
                got.setdefault(chunk.entity_path, []).extend(rb.column(col).to_pylist())
    assert {f"/scene3d/wheelset{j}/{k}" for j in range(1, 5) for k in ("profiles", "contacts")} <= set(got)
    assert {f"/scene3d/rail_profiles/wheelset{j}" for j in range(1, 5)} <= set(got)
    wheel = [np.array(s) for s in got["/scene3d/wheelset1/profiles"][0]]
    for pts in got["/scene3d/wheelset1/contacts"][::20]:
        for p in pts:
            strip = wheel[0] if p[1] > 0 else wheel[1]
            order = np.argsort(strip[:, 1])
            assert np.interp(p[1], strip[order, 1], strip[order, 2]) == pytest.approx(p[2], abs=1e-4)
    df, _ = geometry_table(setup_from_scene(sc))
    _, phi, _ = body_angles(sc, run.channels, "wheelset1")
    u = run["wheelset1/y_rel"]
    assert np.allclose(phi, np.interp(u, df["y"], df["phi"]))
