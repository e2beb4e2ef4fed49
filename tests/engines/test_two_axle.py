"""The two-axle vehicle (scenes/two_axle.yaml, issue 18 item 2): the model as data.

Its K and C are assembled from the same element types as the seed's; here they are checked
against matrices derived by hand for a carbody (CoM h above the axles) on two wheelsets at
+-a through four axle boxes at +-b (per box k_x, k_y, k_z, c_x, c_y, c_z, weight P = m_c g / 4):
the lateral deflection of a box is y_c + h phi_c + x alpha_c - y_w, the longitudinal one
-(+-b)(alpha_c - alpha_w), the vertical one (+-b) phi_c, and the carried weight turns with the
carbody's roll (-m_c g h). Independently of the hand matrices: rigid-body motions of the whole
vehicle (a lateral shift, a yaw about the centre) load no spring.
"""
from __future__ import annotations

import numpy as np
import pytest
from _pulse import pulse_file, pulse_spectrum

from mbsrail.core.coordinates import TWO_AXLE_LAYOUT
from mbsrail.model import build_model
from mbsrail.physics import suspension
from mbsrail.physics.contact_constants import static_wheel_load
from mbsrail.scene.schema import load_scene

SCENE = "scenes/two_axle.yaml"


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENE)


def _hand_matrices(v) -> tuple[np.ndarray, np.ndarray]:
    """K and C of the two-axle vehicle written out entry by entry (q: y_c, phi_c, alpha_c,
    y_1, alpha_1, y_2, alpha_2; wheelset 1 at x = +a)."""
    a, b, h = v.a_c, v.b_b, v.h_c

    def mat(kx, ky, kz, gravity):
        M = np.zeros((7, 7))
        M[0, 0] = 4 * ky
        M[0, 1] = M[1, 0] = 4 * ky * h
        M[1, 1] = 4 * ky * h**2 + 4 * kz * b**2 - gravity
        M[2, 2] = 4 * ky * a**2 + 4 * kx * b**2
        for iy, ia, x in ((3, 4, a), (5, 6, -a)):
            M[iy, iy] = 2 * ky
            M[ia, ia] = 2 * kx * b**2
            M[iy, 0] = M[0, iy] = -2 * ky
            M[iy, 1] = M[1, iy] = -2 * ky * h
            M[iy, 2] = M[2, iy] = -2 * ky * x
            M[ia, 2] = M[2, ia] = -2 * kx * b**2
        return M

    return mat(v.k_xb, v.k_yb, v.k_zb, v.m_c * v.g * h), mat(v.c_xb, v.c_yb, v.c_zb, 0.0)


def test_layout_is_the_two_axle_table(scene):
    model = build_model(scene, alignment=False)
    assert model.layout == TWO_AXLE_LAYOUT
    assert model.layout.dof_names == ("carbody/y", "carbody/phi", "carbody/alpha", "wheelset1/y",
                                      "wheelset1/alpha", "wheelset2/y", "wheelset2/alpha")
    assert model.layout.n_state == 2 * 7 + 2
    # wheelset 2 runs 2a (the wheelbase) behind wheelset 1; both hang from the carbody
    assert np.array_equal(model.offsets, [0.0, 2 * scene.vehicle.a_c])
    assert [model.layout.parent_of(j) for j in range(2)] == ["carbody", "carbody"]


def test_K_C_match_the_hand_derivation(scene):
    v = scene.vehicle
    K, C = suspension.assemble(suspension.two_axle_vehicle(v))
    K_hand, C_hand = _hand_matrices(v)
    np.testing.assert_allclose(K, K_hand, rtol=1e-13, atol=1e-6)
    np.testing.assert_allclose(C, C_hand, rtol=1e-13, atol=1e-9)


def test_rigid_body_motions_load_no_spring(scene):
    v = scene.vehicle
    K, C = suspension.assemble(suspension.two_axle_vehicle(v))
    shift = np.array([1.0, 0, 0, 1.0, 0, 1.0, 0])  # every body 1 m to the side
    yaw = np.array([0, 0, 1.0, v.a_c, 1.0, -v.a_c, 1.0])  # the whole vehicle yawed about its centre
    for u in (shift, yaw):
        assert np.abs(K @ u).max() < 1e-6 * np.abs(K).max()
        assert np.abs(C @ u).max() < 1e-9 * np.abs(C).max()


def test_carbody_frequencies_on_the_primaries(scene):
    """Wheelsets held: the carbody's yaw frequency sqrt((4 k_y a^2 + 4 k_x b^2) / J_z) / 2 pi and
    its two sways (lower and upper), the roots of det(K_cc - w^2 M_cc) = 0 written in closed form."""
    v = scene.vehicle
    model = build_model(scene, alignment=False)
    Kc, m = model.K[:3, :3], model.mass[:3]
    w2 = np.sort(np.linalg.eigvals(Kc / m[:, None]).real)
    a, b, h = v.a_c, v.b_b, v.h_c
    yaw = (4 * v.k_yb * a**2 + 4 * v.k_xb * b**2) / v.J_zc
    k11, k12, k22 = 4 * v.k_yb, 4 * v.k_yb * h, 4 * v.k_yb * h**2 + 4 * v.k_zb * b**2 - v.m_c * v.g * h
    tr, det = k11 / v.m_c + k22 / v.J_xc, (k11 * k22 - k12**2) / (v.m_c * v.J_xc)
    sways = ((tr - np.sqrt(tr**2 - 4 * det)) / 2, (tr + np.sqrt(tr**2 - 4 * det)) / 2)
    np.testing.assert_allclose(w2, np.sort([yaw, *sways]), rtol=1e-12)


def test_weight_and_wheel_load(scene):
    v = scene.vehicle
    vd = suspension.two_axle_vehicle(v)
    assert sum(e.preload for e in vd.elements) == pytest.approx(v.m_c * v.g, rel=1e-15)
    # the scene's m_c makes the static wheel load the seed's (DOMAIN.md sec. 7: 57.63 kN)
    assert static_wheel_load(v) == pytest.approx(57.63e3, abs=5.0)
    assert build_model(scene, alignment=False).derived["Q_0_N"] == static_wheel_load(v)


# --- the reference engine, the linearisation, the modes and the critical speed --------------------

FREE = ["vehicle.k_xb=0", "vehicle.k_yb=0", "vehicle.k_zb=0", "vehicle.c_xb=0", "vehicle.c_yb=0", "vehicle.c_zb=0"]
RIGID = ["vehicle.k_xb=1e10", "vehicle.k_yb=1e10"]


def _kinematic_hz(model, V: float) -> float:
    """The lowest oscillating eigenfrequency of the reference engine's Jacobian at V [Hz]."""
    from mbsrail.engines import reference

    ev = np.linalg.eigvals(reference.jacobian(model.at_speed(V)))
    return float(min(e.imag for e in ev if e.imag > 1e-6) / (2 * np.pi))


@pytest.mark.parametrize("V", [1.0, 5.0])
def test_free_wheelsets_have_the_kinematic_frequency(V):
    """Primaries removed: each wheelset rolls free, and at low speed (creep forces >> inertia) it
    oscillates at Klingel's f = V/(2 pi) sqrt(gamma_e / (r0 e0 (1 + lambda))): the pure-rolling
    conditions nu_x = 0, nu_y = (1 + lambda) y'/V - alpha = 0 with lambda of seed eq. 3.9."""
    model = build_model(load_scene(SCENE, FREE), alignment=False)
    c = model.contact
    f = V / (2 * np.pi) * np.sqrt(c.gamma_e / (c.r0 * c.e0 * (1 + c.lam)))
    assert _kinematic_hz(model, V) == pytest.approx(f, rel=1e-4)


@pytest.mark.parametrize("V", [1.0, 5.0])
def test_rigid_two_axle_vehicle_has_the_rigid_truck_frequency(V):
    """Primaries made rigid: the vehicle is a rigid two-axle truck of wheelbase 2a, whose
    pure-rolling kinematic frequency (force and yaw-moment balance of the creep forces, f11 =
    G ab C11, f22 = G ab C22) is f_ws / sqrt(1 + (1 + lambda) (C22/C11) (a/e0)^2), f_ws the free
    wheelset's. The closed form leaves out the spin creepage and the contact-angle (gravitational)
    terms the model has; they shift it by 0.5 % here, so 1 % is the tolerance."""
    scene = load_scene(SCENE, RIGID)
    model = build_model(scene, alignment=False)
    c, a = model.contact, scene.vehicle.a_c
    f_ws = V / (2 * np.pi) * np.sqrt(c.gamma_e / (c.r0 * c.e0 * (1 + c.lam)))
    f = f_ws / np.sqrt(1 + (1 + c.lam) * c.C22 / c.C11 * (a / c.e0) ** 2)
    assert _kinematic_hz(model, V) == pytest.approx(f, rel=1e-2)
    # and it is far from the free wheelset's: the test tells the two apart
    assert abs(_kinematic_hz(model, V) - f_ws) > 0.5 * f_ws


def test_mirrored_alignment_mirrors_the_run():
    """The vehicle and the contact are symmetric about the track's centre line: a mirrored
    alignment (track.irregularity.scale = -1) gives every lateral channel with its sign flipped."""
    from mbsrail.engines import reference

    over = ["simulation.duration=3", "simulation.transient=1"]
    runs = [reference.simulate(build_model(load_scene(SCENE, over + [f"track.irregularity.scale={s}"])))
            for s in (1, -1)]
    for r in runs:
        assert r.status == "ok"
    a, b = (r.channels for r in runs)
    assert "bogie1/y" not in a and "wheelset3/y" not in a
    for name in ("carbody/y", "carbody/phi", "carbody/alpha", "wheelset1/y", "wheelset2/alpha", "floor/front/a_y",
                 "wheelset2/y_rel"):
        scale = np.sqrt(np.mean(a[name] ** 2))
        assert scale > 0
        np.testing.assert_allclose(b[name], -a[name], rtol=0, atol=1e-9 * scale)
    # wheel 1 of one run is wheel 2 of the other
    np.testing.assert_allclose(b["wheelset1/wheel1/Q"], a["wheelset1/wheel2/Q"], rtol=1e-9)


def test_floor_points_are_the_centre_and_above_the_axles(scene):
    model = build_model(scene, alignment=False)
    assert model.floor == {"centre": 0.0, "front": scene.vehicle.a_c, "rear": -scene.vehicle.a_c}


def test_modes_and_linear_critical_speed(scene):
    """The linearisation's modes are named from the two-axle table, and the critical speed the
    speed family finds is where the directly linearised vehicle's largest real part crosses zero."""
    import mbsrail
    from mbsrail.analyses.modes import mode_table
    from mbsrail.stability.locus import SpeedFamily, critical_speed

    lin = mbsrail.linearize(scene, engine="reference", speed_kmh=100.0)
    assert lin.A.shape == (16, 16) and lin.M.shape == (9, 9)
    names = [m.name for m in mode_table(lin)]
    assert {"carbody yaw", "carbody upper sway", "wheelset 1 spin", "wheelset 2 spin"} <= set(names)
    assert not any("bogie" in n for n in names)
    fam = SpeedFamily(scene, engine="reference")
    assert fam.fitted
    res = critical_speed(fam, 20.0, 600.0, 10.0)
    assert res["state"] == "critical speed found"
    vc = res["critical_speed_kmh"]
    below = mbsrail.linearize(scene, engine="reference", speed_kmh=vc - 2.0).eigen().eigenvalues.real.max()
    above = mbsrail.linearize(scene, engine="reference", speed_kmh=vc + 2.0).eigen().eigenvalues.real.max()
    assert below < 0 < above


# --- the frequency engine ---------------------------------------------------------------------------


def test_frequency_engine_transfer_matches_the_reference_engines_pulse_response(tmp_path):
    """A smooth 10-micrometre pulse in a measured alignment, run by the (non-linear) reference
    engine with linear creep and the flange out of reach: |FT(response)| / |FT(pulse)| of the
    carbody and of the rear wheelset against |H| of the frequency engine's outputs (which carry
    the rear wheelset's delay 2a/V)."""
    import mbsrail
    from mbsrail.engines import _linearised as fl
    from mbsrail.engines import frequency as fr

    V_kmh, T = 100.0, 30.0
    V = V_kmh / 3.6
    f_csv = pulse_file(tmp_path / "pulse.csv", V, T)
    linear = {"contact.creep_law": "linear", "contact.sigma": 1.0, "track.speed_kmh": V_kmh}
    td = load_scene(SCENE, {**linear, "track.irregularity.file": str(f_csv), "simulation.duration": T,
                            "simulation.transient": 1.0, "simulation.output_rate": 1000.0,
                            "simulation.step": 0.001, "output.mcap": False})
    run = mbsrail.simulate(td)
    assert run.ok, run.message
    m = fr.model_of(load_scene(SCENE, linear))
    J, LJ, NJ = fl.jacobians(m)
    A, E = fl.input_matrices_of(J)
    out = fl.output_matrices(m, LJ, NJ)
    f = np.linspace(0.5, 15.0, 60)
    w = 2 * np.pi * f
    Hs = fl.responses(A, E, out, w, m.offsets, m.V)
    t = run.t
    dt = t[1] - t[0]
    Z = pulse_spectrum(w, V)  # |FT| of zeta(V t) at wheelset 1
    for name in ("wheelset2/y", "carbody/y", "carbody/alpha"):
        Y = np.exp(-1j * np.outer(w, t)) @ run[name] * dt
        H = Hs[:, out.index(name)]
        err = np.abs(np.abs(Y) / Z / np.abs(H) - 1)
        assert err.max() < 1e-3, (name, f[np.argmax(err)], err.max())  # 2e-5 measured


def test_frequency_engine_runs_the_two_axle_scene():
    """The stationary response has the two-axle outputs only, and its floor r.m.s. is the
    integral of its PSD; the run's summary keys name the two wheelsets."""
    import mbsrail

    run = mbsrail.simulate(load_scene(SCENE, ["simulation.engine=frequency", "output.mcap=false"]))
    assert run.ok, run.message
    resp = run.response
    assert resp.wheelsets == ["wheelset1", "wheelset2"]
    assert not any(n.startswith("bogie") for n in resp.names)
    for p in ("centre", "front", "rear"):
        var = float(resp.weights @ resp.psd[f"floor/{p}/a_y"])
        assert np.sqrt(var) == pytest.approx(run.summary.rms_lateral_acceleration[p], rel=1e-12)
    assert set(run.summary.to_dict()["max_abs_y_rel"]) == {"wheelset1", "wheelset2"}


# --- the Exudyn engine: its bodies and connectors from the same element list -----------------------

EXUDYN = ("tree", "rigid")


@pytest.mark.parametrize("formulation", EXUDYN)
def test_exudyn_state_matrix_equals_the_reference_jacobian(formulation):
    """Exudyn's own linearisation (its bodies, the connectors built from the two-axle elements,
    gravity, the wheel/rail user function) against the reference engine's Jacobian."""
    from mbsrail.engines import exudyn_engine as ee
    from mbsrail.engines import reference

    m = build_model(load_scene(SCENE), alignment=False)
    A = ee.state_matrix(m, formulation)
    J = reference.jacobian(m)
    assert A.shape == J.shape == (16, 16)
    assert np.max(np.abs(A - J)) <= 1e-6 * np.max(np.abs(J))


@pytest.mark.parametrize("formulation", EXUDYN)
def test_exudyn_run_crosschecks_the_reference_engine(formulation):
    """The same 3 s on both engines: the same channels and times, floor r.m.s. within 1e-5 and the
    carbody's lateral motion within 1e-5 of its largest value (RK44 at the same step on the same
    equations; the tree formulation's wheelsets really spin, 5e-6 is measured)."""
    from mbsrail.engines import exudyn_engine as ee
    from mbsrail.engines import reference

    s = load_scene(SCENE, ["simulation.duration=3", "simulation.transient=1",
                           f"simulation.exudyn_formulation={formulation}"])
    r = reference.simulate(build_model(s))
    e = ee.simulate(build_model(s))
    assert r.status == e.status == "ok"
    assert e.info["formulation"].startswith(formulation)
    assert sorted(e.channels) == sorted(r.channels)
    np.testing.assert_allclose(e.t, r.t, atol=1e-9)
    y = r.channels["carbody/y"]
    np.testing.assert_allclose(e.channels["carbody/y"], y, rtol=0, atol=1e-5 * np.abs(y).max())
    for p in ("centre", "front", "rear"):
        a, b = r.channels[f"floor/{p}/a_y"], e.channels[f"floor/{p}/a_y"]
        assert np.sqrt(np.mean(b**2)) == pytest.approx(np.sqrt(np.mean(a**2)), rel=1e-5)


def test_exudyn_rigid_formulation_has_two_axle_bodies():
    from mbsrail.engines import exudyn_engine as ee

    veh = ee.build_vehicle(build_model(load_scene(SCENE), alignment=False), "rigid")
    # carbody (3D, 3 locked) and two planar wheelsets (1 locked each): 5 constraints
    assert veh.description.startswith("1 ObjectRigidBody (Rxyz) + 2 ObjectRigidBody2D")
    assert "5 force-free" in veh.description
    assert veh.tree_index.size == 3 * 3  # y, alpha and roll/spin of three bodies


@pytest.mark.slow
def test_exudyn_hunting_limit_cycle_above_the_linear_critical_speed():
    """Above the two-axle's linear critical speed (415 km/h, test_modes_and_linear_critical_speed)
    both engines reach the same hunting limit cycle from wheelset1/y = 3 mm."""
    from mbsrail.commands import crosscheck

    res = crosscheck.hunting_check(load_scene(SCENE), 450.0, duration=6.0, window=3.0)
    assert res["ok"], res
    assert res["amp"][0] > 1e-3


# --- the viewer: the run log, the replay and the modes draw the two-axle table -----------------------


@pytest.fixture(scope="module")
def two_axle_run(tmp_path_factory):
    from mbsrail.run import main as run_main

    run_dir = tmp_path_factory.mktemp("run") / "two_axle"
    assert run_main([SCENE, "--set", "simulation.engine=reference", "--set", "simulation.duration=2",
                     "--set", "simulation.transient=0.5", "--set", "output.figure=false",
                     "--out", str(run_dir), "--quiet"]) == 0
    return run_dir


def test_run_log_holds_the_two_axle_bodies_and_poses(two_axle_run):
    """The MCAP log: one topic per body of the table (no bogie), its channels equal to the run's
    arrays, and the body poses at the table's positions: the carbody h_c above the axles, the
    wheelsets at +-a_c, the carbody's lateral translation its y."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    from mbsrail.outputs.run_folder import read_timeseries
    from mbsrail.outputs.sinks import MCAP_NAME

    t_run, ch = read_timeseries(two_axle_run / "timeseries.parquet")
    decoded: dict[str, list] = {}
    times: dict[str, list] = {}
    with open(two_axle_run / MCAP_NAME, "rb") as f:
        for _schema, channel, message, proto in make_reader(f, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages(log_time_order=True):
            decoded.setdefault(channel.topic, []).append(proto)
            times.setdefault(channel.topic, []).append(message.log_time)
    assert set(decoded) == {"/carbody", "/wheelset1", "/wheelset2", "/floor", "/tf"}
    rows = np.searchsorted(t_run, np.array(times["/floor"]) / 1e9)
    np.testing.assert_array_equal([m.y for m in decoded["/carbody"]], ch["carbody/y"][rows])
    np.testing.assert_array_equal([m.wheel2_Q for m in decoded["/wheelset2"]], ch["wheelset2/wheel2/Q"][rows])
    scene = load_scene(two_axle_run / "scene.yaml")
    v, c = scene.vehicle, scene.contact
    frames = decoded["/tf"]
    assert [tr.child_frame_id for tr in frames[0].transforms] == ["carbody", "wheelset1", "wheelset2"]
    k = len(frames) // 2
    tr = {t.child_frame_id: t for t in frames[k].transforms}
    assert tr["carbody"].translation.z == pytest.approx(c.r_0 + v.h_c, rel=1e-15)
    assert tr["carbody"].translation.y == ch["carbody/y"][rows[k]]
    assert (tr["wheelset1"].translation.x, tr["wheelset2"].translation.x) == (v.a_c, -v.a_c)
    assert tr["wheelset1"].translation.z == c.r_0


def test_replay_draws_the_two_axle_bodies_and_plots(two_axle_run, tmp_path):
    from rerun.chunk import RrdReader

    from mbsrail.commands.replay import main as replay_main
    from mbsrail.outputs.sinks import MCAP_NAME
    from mbsrail.recording.blueprint import plot_entities

    rrd = tmp_path / "run.rrd"
    assert replay_main([str(two_axle_run / MCAP_NAME), "--rrd", str(rrd)]) == 0
    entities = {chunk.entity_path for chunk in RrdReader(rrd).stream()}
    bodies = {e.split("/")[2] for e in entities if e.startswith("/scene3d/") and e.count("/") == 2}
    assert {"carbody", "wheelset1", "wheelset2", "rails"} <= bodies
    assert not any(b.startswith("bogie") or b in ("wheelset3", "wheelset4") for b in bodies)
    plotted = [e for e, *_ in plot_entities(TWO_AXLE_LAYOUT)]
    assert "/plots/y_rel/wheelset2" in plotted and "/plots/y_rel/wheelset3" not in plotted
    assert set(plotted) <= entities


def test_modes_rrd_animates_the_two_axle_bodies(tmp_path):
    from rerun.chunk import RrdReader

    import mbsrail
    from mbsrail.analyses.modes import mode_table
    from mbsrail.stability.recording import shown_modes, write_modes_rrd

    scene = load_scene(SCENE)
    lin = mbsrail.linearize(scene, engine="reference", speed_kmh=100.0)
    modes = lin.eigen()
    table = mode_table(lin, modes)
    path = write_modes_rrd(tmp_path / "modes.rrd", scene, modes, table, 100.0, "reference")
    entities = {chunk.entity_path for chunk in RrdReader(path).stream()}
    shown = shown_modes(table)
    assert shown and any("carbody yaw" in m.name for m in shown)
    per_mode = [e for e in entities if e.startswith("/modes/00_") and e.count("/") == 3]
    assert {e.rsplit("/", 1)[1] for e in per_mode} >= {"carbody", "wheelset1", "wheelset2"}
    assert not any("bogie" in e for e in entities)


def test_ramp_down_limit_cycle_dies_at_the_linear_critical_speed():
    """A second method for the critical speed: decelerating from a hunting limit cycle above it
    (the non-linear reference engine), the cycle dies where the linearised vehicle's hunting
    mode turns stable. Tolerance 10 km/h: the envelope's half-second window at 20 km/h/s."""
    from mbsrail.stability.locus import SpeedFamily, critical_speed
    from mbsrail.stability.nonlinear import ramp_down

    scene = load_scene(SCENE)
    vc = critical_speed(SpeedFamily(scene, engine="reference"), 20.0, 600.0, 10.0)["critical_speed_kmh"]
    res = ramp_down(scene, 470.0, 350.0, 20.0)
    assert res["state"] == "limit cycle dies", res
    assert res["limit_cycle_amplitude_at_start_mm"] > 1.0
    assert abs(res["critical_speed_kmh"] - vc) <= 10.0, (res["critical_speed_kmh"], vc)


def test_design_packaging_refuses_a_vehicle_without_secondary_suspension(scene):
    from mbsrail.design.evaluate import secondary_deflection

    with pytest.raises(ValueError, match="packaging.enabled: false"):
        secondary_deflection(scene.vehicle, 1.0)
