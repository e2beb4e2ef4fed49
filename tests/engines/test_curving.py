"""Curved track (issue 19): the quasi-static state against closed forms (CURVING.md sec. 3,
derived again in docs/guide/curves.md), the global force and roll-moment balances, mirror
symmetry, straight track bit for bit, and the time-domain steady state."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

import mbsrail
from mbsrail.analyses import curving as cv
from mbsrail.core.coordinates import LOAD, N_LOAD
from mbsrail.model import build_model
from mbsrail.model.rhs import curve_bodies, curve_geometry, rhs, system, work
from mbsrail.physics import route as rt
from mbsrail.physics.suspension import point_rows
from mbsrail.scene.schema import scene_from_dict

# linear creep without spin or gravitational stiffness (gamma_0 = 0, a nearly flat wheel:
# eps_r = 1e-3 1/m, 2 Q0 eps_r = 115 N/m), equivalent conicity given: the closed forms' contact
CLOSED_FORM_CONTACT = {"creep_law": "linear", "spin": False, "gamma_0": 0.0, "rho_w": 1000.0, "gamma_e": 0.1237,
                       "sigma": 1.0}
SOFT = 1.0  # N/m, N s/m: a "removed" element (keeps the bodies above the wheelsets restrained)
RIGID = 1e10  # N/m: a "rigid" element (the scene's upper bound)

def seed_vehicle_parameters() -> dict:
    """The default scene's vehicle parameters (the seed's Table 1)."""
    v = scene_from_dict({}).vehicle
    return {"a_c": v.a_c, "a_b": v.a_b, "k_zb": v.k_zb, "b_b": v.b_b}



def model(vehicle=None, contact=None, speed_kmh=160.0):
    data = {"track": {"speed_kmh": speed_kmh, "irregularity": {"spectrum": "none"}}}
    if vehicle:
        data["vehicle"] = vehicle
    if contact:
        data["contact"] = contact
    return build_model(scene_from_dict(data), alignment=False)


def balanced_cant(V, R, spacing=1.5, g=9.81):
    """The cant with V^2 cos(phi)/R = g sin(phi): no lateral force on any body."""
    return spacing * np.sin(np.arctan(V * V / (g * R)))


def half_wheelbase(m):
    com, lay = m.vehicle.com, m.layout
    return com[lay.bodies.index("wheelset1")][0] - com[lay.bodies.index("bogie1")][0]


def wheelset_values(m, st):
    lay = m.layout
    return st.q[list(lay.wheelset_y)], st.q[list(lay.wheelset_alpha)]


# ------------------------------------------------------------------------------------------
# closed forms (CURVING.md sec. 3)

def test_free_wheelset_rolls_on_the_pure_rolling_line():
    """No yaw or lateral restraint: y0 = -r0 e0 kappa / gamma_e, zero angle of attack."""
    m = model({"k_yb": SOFT, "c_yb": SOFT, "k_xb": SOFT, "c_xb": SOFT}, CLOSED_FORM_CONTACT, speed_kmh=80)
    V, R = 80 / 3.6, 3000.0
    st = cv.solve(m, R, balanced_cant(V, R), V)
    y, aoa = wheelset_values(m, st)
    cc = m.contact
    y0 = -cc.r0 * cc.e0 / (cc.gamma_e * R)
    assert y0 == pytest.approx(-0.934e-3, rel=1e-3)  # CURVING.md's number for the seed's r0, e0, gamma_e
    np.testing.assert_allclose(y, y0, rtol=2e-3)
    assert np.abs(aoa).max() < 1e-3 * 1.28 / R  # a thousandth of a rigid bogie's angle


def test_rigid_bogie_angle_of_attack_and_lateral_position():
    """k_xb, k_yb -> infinity: angle of attack -+a_b/R (leading wheelset nose outwards), mean
    lateral position y0 (1 + f22 a_b^2 / (f11 e0^2)); bogies free in yaw (no anti-yaw spring)."""
    m = model({"k_yb": RIGID, "k_xb": RIGID, "k_xc": 0.0, "c_xc": 0.0}, CLOSED_FORM_CONTACT, speed_kmh=80)
    V, R = 80 / 3.6, 3000.0
    st = cv.solve(m, R, balanced_cant(V, R), V)
    y, aoa = wheelset_values(m, st)
    cc, a_b = m.contact, half_wheelbase(m)
    ratio = m.derived["f22_N"] / m.derived["f11_N"]
    y_mean = -cc.r0 * cc.e0 / (cc.gamma_e * R) * (1 + ratio * a_b**2 / cc.e0**2)
    np.testing.assert_allclose(aoa, [-a_b / R, a_b / R, -a_b / R, a_b / R], rtol=2e-3)
    np.testing.assert_allclose(y, y_mean, rtol=2e-3)


@pytest.mark.parametrize("k_xb", [2e6, 5e6, 20e6])
def test_bogie_with_primary_yaw_stiffness(k_xb):
    """Primary yaw stiffness k_psi = 2 k_xb b_b^2 per wheelset, lateral primary rigid, bogie free
    in yaw: D = k_psi^2 + 4 f11 f22 a_b^2 e0 gamma / r0, angle of attack -+(a_b/R) k_psi^2/D,
    bogie yaw 2 f22 a_b^2 k_psi / (R D), bogie lateral = wheelsets' mean + the versine a_b^2/(2R)."""
    m = model({"k_yb": RIGID, "k_xb": k_xb, "k_xc": 0.0, "c_xc": 0.0}, CLOSED_FORM_CONTACT, speed_kmh=80)
    V, R = 80 / 3.6, 3000.0
    st = cv.solve(m, R, balanced_cant(V, R), V)
    y, aoa = wheelset_values(m, st)
    cc, a_b, b_b = m.contact, half_wheelbase(m), 1.0
    f11, f22 = m.derived["f11_N"], m.derived["f22_N"]
    kpsi = 2 * k_xb * b_b**2
    D = kpsi**2 + 4 * f11 * f22 * a_b**2 * cc.e0 * cc.gamma_e / cc.r0
    lead = -(a_b / R) * kpsi**2 / D
    np.testing.assert_allclose(aoa, [lead, -lead, lead, -lead], rtol=5e-3)
    lay = m.layout
    psi_b = st.q[lay.dof["bogie1/alpha"]]
    assert abs(psi_b) == pytest.approx(2 * f22 * a_b**2 * kpsi / (R * D), rel=5e-3)
    # the bogie frame at axle height (h_b1 below its CoM) against the wheelsets' mean
    com = m.vehicle.com
    h_b1 = com[lay.bodies.index("bogie1")][2] - com[lay.bodies.index("wheelset1")][2]
    y_axle = st.q[lay.dof["bogie1/y"]] + h_b1 * st.q[lay.dof["bogie1/phi"]]
    assert y_axle - y[:2].mean() == pytest.approx(a_b**2 / (2 * R), rel=5e-3)


# ------------------------------------------------------------------------------------------
# balances and symmetry on the seed's vehicle (Polach, spin, the circular contact)

CASES = [(160.0, 3000.0, 0.05), (160.0, 1200.0, 0.12), (80.0, 600.0, 0.10), (60.0, 300.0, 0.10)]


def _solve(m, speed_kmh, R, h):
    return cv.solve(m, R, h, speed_kmh / 3.6)


@pytest.fixture(scope="module")
def seed():
    return model()

def in_plane_acceleration(m, st) -> np.ndarray:
    """Each body's in-plane lateral acceleration (bodies,), outwards: a_nc less the centripetal
    acceleration it lacks by being y_i cos(phi_t) + z_i sin(phi_t) nearer the curve's centre than
    the centreline, (V kappa)^2 cos(phi_t) (y_i cos(phi_t) + z_i sin(phi_t)), y_i in its own frame."""
    lay, vd = m.layout, m.vehicle
    phi = math.asin(st.cant / m.route.spacing)
    kappa = 1.0 / st.radius if np.isfinite(st.radius) else 0.0
    y = np.array([st.q[lay.dof[f"{b}/y"]] for b in lay.bodies])
    z = np.array([c[2] for c in vd.com])
    sign = np.sign(st.radius) if kappa != 0.0 else 1.0
    return sign * st.a_nc - (st.speed * kappa) ** 2 * math.cos(phi) * (y * math.cos(phi) + z * math.sin(phi))



@pytest.mark.parametrize("case", CASES)
def test_global_lateral_balance(seed, case):
    """Sum of the wheel/rail lateral forces = sum m_i a_i (all bodies, :func:`in_plane_acceleration`),
    with and without flange contact, to the Newton tolerance. With a_nc alone for every body the
    300 m case is 0.4 % off: the carbody's CoM, 2.2 m up the canted normal and 0.12 m to the inside,
    runs on a radius 0.34 m smaller."""
    st = _solve(seed, *case)
    L = st.loads
    total = (L[:, LOAD["Y1"]] + L[:, LOAD["Y2"]] - L[:, LOAD["Y_sigma"]]).sum()
    assert total == pytest.approx((np.array(seed.vehicle.mass) * in_plane_acceleration(seed, st)).sum(), rel=1e-8)


def test_balance_cases_cover_flange_contact(seed):
    flange = [np.abs(_solve(seed, *c).loads[:, LOAD["Y_sigma"]]).max() for c in CASES]
    assert flange[0] == 0.0 and max(flange) > 10e3


@pytest.mark.parametrize("case", CASES + [(160.0, 1e9, 0.1)])
def test_global_roll_moment_balance(seed, case):
    """Moments about the frame body's (the carbody's) rail-level centreline: the wheel loads
    e0 (Q1 - Q2) and their points moving with the wheelsets 2 Q0 u balance the in-plane lateral
    forces m a_i at the CoM heights (:func:`in_plane_acceleration`), the weights at the CoMs' lateral positions (each body's y
    plus its versine), the couples P d_y of the preloaded elements sheared by d_y (forces at two
    points that the seed's Kelvin-Voigt elements apply without a reacting moment) and the
    wheelsets' gyroscopic moments J_yw (V/r0) V kappa cos(phi_t) (the frame's yaw rate about the
    track's normal). The last case is a canted straight."""
    st = _solve(seed, *case)
    m = cv.curve_model(seed, st.radius, st.cant, st.speed)
    lay, vd, cc = m.layout, m.vehicle, m.contact
    w = work(system(m))
    curve_geometry(0.0, st.speed, system(m), w)
    q = st.q + w.geo[:lay.n_dof]  # in the carbody's frame
    y = np.array([q[lay.dof[f"{b}/y"]] for b in lay.bodies])
    height = np.array([c[2] for c in vd.com])
    mass = np.array(vd.mass)
    a = in_plane_acceleration(m, st)
    L = st.loads
    wheel = (cc.e0 * (L[:, LOAD["Q1"]] - L[:, LOAD["Q2"]])).sum() + 2 * cc.Q0 * q[list(lay.wheelset_y)].sum()
    couples = sum(e.preload * (point_rows(e.b1, e.local1, lay) - point_rows(e.b0, e.local0, lay))[1] @ q
                  for e in vd.elements)
    cos_t = math.sqrt(1.0 - (st.cant / m.route.spacing) ** 2)
    gyro = lay.n_wheelsets * cc.J_yw * st.speed**2 * cos_t / (st.radius * cc.r0)
    # the primary springs' share of the second-order roll between two canted frames (docs/guide/
    # curves.md): the wheelset's frame, turned by dpsi = x/R about the vertical from its bogie's,
    # has its point at +b lowered by eps b, eps = sin phi_t (cos phi_t dpsi^2 / 2 + dpsi alpha_w);
    # the bogie takes the moment -2 k_zb b_b^2 eps, the wheelset (no roll coordinate) passes its
    # reaction to the rails past the wheel loads
    sin_t, v = st.cant / m.route.spacing, seed_vehicle_parameters()
    dpsi = np.array([lay.relative_x(w, lay.body[w].parent, v["a_c"], v["a_b"]) for w in lay.wheelsets]) / st.radius
    eps = sin_t * (cos_t * dpsi**2 / 2 + dpsi * st.q[list(lay.wheelset_alpha)])
    primary_roll = (-2.0 * v["k_zb"] * v["b_b"] ** 2 * eps).sum()
    other = (mass * a * height).sum() - (mass * vd.g * y).sum() + couples + gyro + primary_roll
    assert wheel + other == pytest.approx(0.0, abs=1e-5 * abs(wheel))  # the Newton tolerance
    assert abs(wheel) > 1e3  # a real load transfer


@pytest.mark.parametrize("case", CASES[:3])
def test_left_and_right_curves_are_mirrored(seed, case):
    speed, R, h = case
    left, right = _solve(seed, speed, R, h), _solve(seed, speed, -R, -h)
    np.testing.assert_allclose(right.q, -left.q, rtol=1e-7, atol=1e-12)
    L, Rl = left.loads, right.loads
    for a, b in (("Q1", "Q2"), ("Tgamma1", "Tgamma2"), ("N1", "N2")):
        np.testing.assert_allclose(Rl[:, LOAD[a]], L[:, LOAD[b]], rtol=1e-7)
    np.testing.assert_allclose(Rl[:, LOAD["Y1"]], -L[:, LOAD["Y2"]], rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(Rl[:, LOAD["Y_sigma"]], -L[:, LOAD["Y_sigma"]], rtol=1e-7, atol=1e-6)


def test_wear_number_is_the_creep_work_per_distance():
    """Linear creep without spin: T gamma = f11(N) nu_x^2 + f22(N) nu_y^2 per wheel, with the
    creepages of the steady state (seed eq. 3.9 plus the path difference e0 kappa cos(phi_t), the
    curvature in the track plane) and f ~ N^(2/3)."""
    m = model(contact={"creep_law": "linear", "spin": False})
    V, R = 160 / 3.6, 1200.0
    st = cv.solve(m, R, 0.12, V)
    cc = m.contact
    y, aoa = wheelset_values(m, st)
    f11, f22 = m.derived["f11_N"], m.derived["f22_N"]
    for j in range(4):
        roll = cc.gamma_e * y[j] / cc.r0
        spin = st.omega[j] * cc.r0 / V
        for k, sign in ((1, 1.0), (2, -1.0)):
            nu_x = -sign * (roll + cc.e0 * math.sqrt(1.0 - (0.12 / m.route.spacing) ** 2) / R) - spin
            nu_y = -aoa[j]
            f = (st.loads[j, LOAD[f"N{k}"]] / cc.Q0) ** (2 / 3)
            expected = f * (f11 * nu_x**2 + f22 * nu_y**2)
            assert st.loads[j, LOAD[f"Tgamma{k}"]] == pytest.approx(expected, rel=1e-6)


# ------------------------------------------------------------------------------------------
# the time domain

ROUTE = {"sections": [{"type": "straight", "length": 30}, {"type": "transition", "length": 120},
                      {"type": "curve", "length": 800, "radius": 1200, "cant": 0.12}]}


def test_zero_curvature_route_is_straight_track_bit_for_bit():
    sim = {"duration": 2.0, "transient": 0.5}
    straight = mbsrail.simulate(scene_from_dict({"track": {"speed_kmh": 200}, "simulation": sim}))
    routed = mbsrail.simulate(scene_from_dict(
        {"track": {"speed_kmh": 200, "route": {"sections": [{"type": "straight", "length": 500}]}},
         "simulation": sim}))
    assert straight.channels.keys() == routed.channels.keys()
    for k, v in straight.channels.items():
        assert np.array_equal(v, routed.channels[k], equal_nan=True), k


def _assert_shared_buffer_is_fresh(m, sy, shared, t, x):
    """The right-hand side at (t, x) through the work buffer ``shared`` equals, bit for bit, the
    same through a fresh buffer."""
    lay = m.layout
    out = []
    for w in (shared, work(sy)):
        xd, loads, zeta = np.empty(lay.n_state), np.empty((lay.n_wheelsets, N_LOAD)), np.empty(lay.n_wheelsets)
        rhs(t, x, sy, xd, loads, zeta, w)
        out.append((xd, loads, zeta))
    for a, b in zip(*out):
        assert np.array_equal(a, b), t


@pytest.mark.parametrize("law", [None, [[0, 120], [4, 200]]])
def test_curve_terms_kept_per_time_equal_a_fresh_evaluation(law):
    """The right-hand side keeps the curve terms of the last (X, V, A) it saw: the state-free
    ones and the coefficients of the two linear in the state (mbsrail.model.rhs.curve_forces).
    At constant speed and under a speed law (A != 0), in a canted clothoid (every curve term
    nonzero, the second-order frame roll included) with the inner-rail cant pivot, one work
    buffer reused over RK4-like stage times (each time at two states, times revisited out of
    order) gives bit for bit the derivatives and loads of a fresh buffer at every call."""
    track = {"speed_kmh": 160, "route": {**ROUTE, "cant_pivot": "inner_rail"}}
    if law:
        track["speed_law"] = law
    sc = scene_from_dict({"track": track, "simulation": {"engine": "reference", "duration": 4.0, "transient": 1.0}})
    m = build_model(sc)
    lay, sy = m.layout, system(m)
    rng = np.random.default_rng(19)
    times = [0.5, 0.5025, 0.5025, 0.505, 2.0, 2.0, 0.5025, 3.2575, 1.0, 2.0]
    shared = work(sy)
    for t in times:
        for _ in range(2):
            _assert_shared_buffer_is_fresh(m, sy, shared, t, m.x0 + 1e-3 * rng.standard_normal(lay.n_state))
    assert np.abs(shared.fc[:lay.n_dof]).max() > 0.0  # the curve terms are there
    assert np.abs(shared.lin[:, 0]).max() > 0.0 and np.abs(shared.lin[:, 1:]).max() > 0.0


def test_curve_terms_held_in_a_circular_curve_equal_a_fresh_evaluation():
    """Where every body is in one section of constant curvature and cant, at the speed and
    acceleration of the last evaluation, the right-hand side keeps the curve terms it has
    (mbsrail.model.rhs.curve_terms_held) instead of recomputing them: bit for bit what a fresh
    buffer computes, in the body of the curve and beyond the route's end, and after a time in
    the transition, where they are recomputed."""
    sc = scene_from_dict({"track": {"speed_kmh": 160, "route": ROUTE},
                          "simulation": {"engine": "reference", "duration": 40.0, "transient": 1.0}})
    m = build_model(sc)
    lay, sy = m.layout, system(m)
    rng = np.random.default_rng(7)
    V = 160 / 3.6
    # X = V t (the leading wheelset, the rear one 21.56 m behind): 2 s in the transition
    # (30-150 m), 8-12 s in the curve, 22 s the whole vehicle beyond the route's end (950 m)
    times = [2.0, 8.0, 8.0025, 9.0, 12.0, 2.0, 22.0, 22.0025]
    shared = work(sy)
    held = []
    for t in times:
        _assert_shared_buffer_is_fresh(m, sy, shared, t, m.x0 + 1e-3 * rng.standard_normal(lay.n_state))
        held.append(bool(np.isfinite(shared.last[3])))
    assert held == [False, True, True, True, True, False, True, True]
    assert V * times[6] + sy.bodies.xs.min() > 950 and np.abs(shared.fc[:lay.n_dof]).max() > 0.0  # the rear body too


@pytest.fixture(scope="module")
def curve_run():
    sc = scene_from_dict({"track": {"speed_kmh": 160, "irregularity": {"spectrum": "none"}, "route": ROUTE},
                          "simulation": {"duration": 16.0}})
    return sc, mbsrail.simulate(sc)


def test_time_domain_settles_on_the_quasi_static_state(curve_run):
    """In the body of the curve (the vehicle 600 m past the transition) every wheelset's lateral
    position, angle of attack, wheel loads and flange force equal the quasi-static state within
    0.5 %, as means over the last 2 s: the carbody's sway, set swinging by the clothoid's kinks,
    still moves the angles of attack by 2-3 % peak to peak (one period about 2 s)."""
    sc, run = curve_run
    m = build_model(sc, alignment=False)
    st = cv.solve(m, 1200.0, 0.12, 160 / 3.6)
    ch = run.channels
    last = run.t >= run.t[-1] - 2.0

    def mean(name):
        return ch[name][last].mean()

    for j, w in enumerate(m.layout.wheelsets):
        assert mean(f"{w}/y") == pytest.approx(st.q[m.layout.wheelset_y[j]], rel=5e-3)
        assert mean(f"{w}/alpha") == pytest.approx(st.q[m.layout.wheelset_alpha[j]], rel=5e-3)
        for k in (1, 2):
            assert mean(f"{w}/wheel{k}/Q") == pytest.approx(st.loads[j, LOAD[f"Q{k}"]], rel=5e-3)
        assert mean(f"{w}/Y_sigma") == pytest.approx(st.loads[j, LOAD["Y_sigma"]], rel=5e-3, abs=1.0)
    assert np.abs(st.loads[:, LOAD["Y_sigma"]]).max() > 1e3  # the case is in flange contact


def test_quasi_static_state_on_profiles_is_the_time_domain_steady_state(monkeypatch):
    """S1002 / 60E1 (scenes/curve_profiles.yaml) at 120 km/h in a 1200 m curve with 120 mm cant:
    Newton alone does not converge, also by continuation (its steps cycle where the two-point
    contact bends the forces), pseudo-transient continuation does; its state is the time-domain
    steady state in the body of the curve (the vehicle 700 m past the transition, means over the
    last 2 s) within 0.5 % for every wheelset's lateral position, angle of attack and wheel loads."""
    R, cant, kmh = 1200.0, 0.12, 120.0
    route = {"sections": [{"type": "straight", "length": 30}, {"type": "transition", "length": 120},
                          {"type": "curve", "length": 900, "radius": R, "cant": cant}]}
    sc = mbsrail.load_scene("scenes/curve_profiles.yaml", {
        "track.irregularity.spectrum": "none", "track.speed_kmh": kmh, "track.route": route,
        "simulation.duration": 24.0, "simulation.transient": 1.0, "output.mcap": False})
    m = build_model(sc, alignment=False)
    with monkeypatch.context() as mp:
        mp.setattr(cv, "PTC_ITER", 0)
        with pytest.raises(cv.CurvingError):
            cv.solve(m, R, cant, kmh / 3.6)
    st = cv.solve(m, R, cant, kmh / 3.6)
    run = mbsrail.simulate(sc)
    ch, last = run.channels, run.t >= run.t[-1] - 2.0
    lay = m.layout
    for j, w in enumerate(lay.wheelsets):
        assert ch[f"{w}/y"][last].mean() == pytest.approx(st.q[lay.wheelset_y[j]], rel=5e-3)
        assert ch[f"{w}/alpha"][last].mean() == pytest.approx(st.q[lay.wheelset_alpha[j]], rel=5e-3)
        for k in (1, 2):
            assert ch[f"{w}/wheel{k}/Q"][last].mean() == pytest.approx(st.loads[j, LOAD[f"Q{k}"]], rel=5e-3)


def test_forces_do_not_jump_through_the_transition():
    """Curvature and cant are continuous (clothoid and Bloss transitions into a curve without
    flange contact), so the wheel forces are too: no change between two output samples (5 ms)
    exceeds 1 % of the change over the transition on Bloss's shape, nor 2 % on the clothoid
    except in the samples where a body passes one of its ends. There the cant rate jumps, the
    frame's roll rate with it, and the bodies' rates relative to the frame are kicked
    (mbsrail.model.rhs.frame_kicks): the wheelsets slip laterally for an instant (their creep
    forces relax it within a few ms) and the dampers' forces step."""
    steps, kinks = {}, {}
    names = ("wheelset1/wheel1/Y", "wheelset1/wheel2/Q", "wheelset4/wheel2/Q", "carbody/phi", "bogie1/y")
    for shape in ("clothoid", "bloss"):
        route = {"sections": [{"type": "straight", "length": 20},
                              {"type": "transition", "length": 100, "shape": shape},
                              {"type": "curve", "length": 200, "radius": 3000, "cant": 0.05}]}
        sc = scene_from_dict({"track": {"speed_kmh": 160, "irregularity": {"spectrum": "none"}, "route": route},
                              "simulation": {"duration": 4.0, "transient": 0.5}})
        run = mbsrail.simulate(sc)
        ch = run.channels
        assert np.abs(ch["wheelset1/Y_sigma"]).max() == 0.0
        # the samples in the 20 ms after a body passes s = 20 or 120 m (a wheelset's lateral slip,
        # kicked there, relaxes through its creep forces in about m_w V / f22 = 7 ms)
        xs = curve_bodies(build_model(sc, alignment=False)).xs
        passing = np.array([(s_k - x) / (160 / 3.6) for s_k in (20.0, 120.0) for x in xs])
        after = run.t[1:, None] - passing[None, :]
        near = np.any((after >= -0.005) & (after <= 0.0201), axis=1)
        for name in names:
            x = ch[name]
            d = np.abs(np.diff(x)) / (x.max() - x.min())
            steps[shape, name] = d[~near].max()
            kinks[shape, name] = d[near].max()
    assert max(steps[("bloss", n)] for n in names) < 0.01
    assert max(kinks[("bloss", n)] for n in names) < 0.01
    assert max(steps[("clothoid", n)] for n in names) < 0.02  # the bodies ring for a while after each kick
    assert kinks["clothoid", "wheelset1/wheel1/Y"] > 0.05  # the kick is there, where the cant kinks


# ------------------------------------------------------------------------------------------
# stability in curves: the linearisation about the quasi-static state

def _growth(R, v, law):
    track = {"speed_kmh": v}
    if R is not None:
        cant = 1.5 * np.sin(np.arctan((v / 3.6) ** 2 / (9.81 * R)))  # balanced at this speed
        track["route"] = {"sections": [{"type": "straight", "length": 30}, {"type": "transition", "length": 100},
                                       {"type": "curve", "length": 500, "radius": R, "cant": float(cant)}]}
    sc = scene_from_dict({"track": track, "simulation": {"engine": "reference"}, "contact": {"creep_law": law}})
    return np.linalg.eigvals(mbsrail.linearize(sc).A).real.max()


def _critical_speed(R, law, lo=200.0, hi=300.0, steps=14):
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _growth(R, mid, law) > 0 else (mid, hi)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("law", ["linear", "fastsim"])
def test_critical_speed_in_a_balanced_curve_tends_to_the_straight_one(law):
    """Linearised about the steady state in the curve (cant balanced at each speed), the critical
    speed approaches the straight-track one as the radius grows: within 1 % at 5 km, 0.05 % at
    200 km. (Polach's law does not: its C_ii of eq. 3.15 depends on the creepage's direction,
    which the curve sets however large the radius; see docs/guide/curves.md.)"""
    v0 = _critical_speed(None, law)
    v = [_critical_speed(R, law) for R in (5000.0, 200000.0)]
    assert abs(v[0] / v0 - 1) < 1e-2
    assert abs(v[1] / v0 - 1) < 5e-4
    assert abs(v[1] / v0 - 1) <= abs(v[0] / v0 - 1) + 1e-4  # bisection resolution: 100/2^14 km/h



def offsets(s_ref, x, r):
    return rt.frame_offsets(s_ref, x, r, rt.plane_curvature(s_ref, r), rt.plane_curvature(s_ref + x, r))


@pytest.mark.parametrize("shape", ["clothoid", "bloss"])
def test_the_offsets_between_bodies_are_exact_through_a_transition(shape):
    """frame_offsets against quadrature through a 70 m transition into 300 m with 150 mm cant,
    the frame body moving across both of its ends: Y and Theta of the farthest wheelset (10.78 m
    from the carbody) and of a bogie (9.5 m), and so the wheelset seen from its bogie, within
    1e-8 m and 1e-9 rad (the Bloss cubic's cant: cos phi_t is no polynomial), and their rates as the
    frame moves (central differences). With kappa
    linear between the carbody and each body (the offsets until issue 19's tight curve) the
    wheelset was up to 1.2 mm and 0.29 mrad off its bogie on the clothoid, 3.8 mm off the carbody
    (tools/curving_numbers.py)."""
    kind = {"clothoid": rt.LINEAR, "bloss": rt.BLOSS}[shape]
    r = rt.from_sections(np.array([0.0, 100.0, 170.0, 1000.0]), [0, 0, 1 / 300], [0, 1 / 300, 1 / 300],
                         [0, 0, 0.15], [0, 0.15, 0.15], [0, kind, 0], 1.5)
    worst = np.zeros(4)
    for s_ref in np.linspace(85.0, 185.0, 101):
        for x in (10.78, 9.5, -9.5, -10.78):
            pts = [p - s_ref for p in (100.0, 170.0) if min(0.0, x) < p - s_ref < max(0.0, x)] or None
            Y = quad(lambda u, x=x, s=s_ref: (x - u) * rt.plane_curvature(s + u, r), 0.0, x, points=pts,
                     epsabs=1e-15)[0]
            Th = quad(lambda u, s=s_ref: rt.plane_curvature(s + u, r), 0.0, x, points=pts, epsabs=1e-15)[0]
            got = offsets(s_ref, x, r)
            h = 1e-4
            rate = (np.array(offsets(s_ref + h, x, r)[:2]) - offsets(s_ref - h, x, r)[:2]) / (2 * h)
            worst = np.maximum(worst, np.abs([got[0] - Y, got[1] - Th, *(np.array(got[2:]) - rate)]))
    assert worst[0] < 1e-8 and worst[1] < 1e-9
    assert worst[2] < 1e-6 and worst[3] < 1e-6  # the central differences' own error, across the kinks
