"""The Exudyn engine on curved track (issue 19 item 3): its bodies move along the route in
inertial coordinates (mbsrail/engines/_exudyn_route.py), so every curvature term is Exudyn's
own, independent of the reference engine's track-following frame. Checked against the
quasi-static solution (the reference model's steady state, a second method) and against the
reference engine through a transition (the cross-check's ``curve`` check)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import mbsrail
from mbsrail.analyses import curving as cv
from mbsrail.commands import crosscheck
from mbsrail.core.coordinates import LOAD_COLUMNS
from mbsrail.engines._exudyn_route import RouteTreeVehicle, exu
from mbsrail.model import build_model
from mbsrail.model.rhs import frame_kicks, system
from mbsrail.physics.route import evaluate, from_sections, pose_at, pose_table
from mbsrail.scene.schema import scene_from_dict

ROOT = Path(__file__).resolve().parents[2]
LOAD = {c: i for i, c in enumerate(LOAD_COLUMNS)}
R, CANT, SPEED = 1200.0, 0.12, 160.0


def test_the_pose_table_is_the_circle():
    """The plan view that drives the bodies along the route: on a 150 m circle (the sharpest
    radius a scene accepts) every point within 1e-9 m and the heading within 1e-12 rad."""
    r = from_sections(np.array([0.0, 400.0]), [1 / 150], [1 / 150], [0.0], [0.0], [0.0], 1.5)
    p = pose_table(r, -30.0, 400.0, 0.5)
    for s in np.linspace(-29.9, 399.9, 97):
        x, y, th = pose_at(s, p)
        a = (s + 30.0) / 150.0
        assert x == pytest.approx(150.0 * math.sin(a), abs=1e-9)
        assert y == pytest.approx(150.0 * (1.0 - math.cos(a)), abs=1e-9)
        assert th == pytest.approx(a, abs=1e-12)


def curve_scene(**changes):
    """The seed's vehicle at 160 km/h, in a 1200 m curve with 120 mm cant from the start (the
    route keeps its first section's values behind s = 0), no irregularity."""
    route = {"sections": [{"type": "curve", "length": 3000.0, "radius": R, "cant": CANT}], "allow_jumps": True}
    d = {"track": {"speed_kmh": SPEED, "irregularity": {"spectrum": "none"}, "route": route},
         "simulation": {"engine": "exudyn", "duration": 2.0, "transient": 0.0}}
    for key, value in changes.items():
        d[key] = {**d.get(key, {}), **value}
    return scene_from_dict(d)


def test_exudyn_holds_the_quasi_static_state():
    """Started at the quasi-static state (Newton on the reference model's right-hand side), the
    Exudyn vehicle, whose curve comes only from its bodies' inertial motion along the circle,
    stays there: after 2 s every wheelset's lateral position, angle of attack, wheel loads and
    the carbody's sway and roll within 0.5 % of the quasi-static values (the issue's tolerance).
    This test found that a canted frame turns about the track's normal by only cos(phi_t) of the
    heading change (mbsrail/model/rhs.py::curve_geometry): with kappa instead of kappa cos(phi_t)
    the leading wheelset's angle of attack settled 0.6 % off."""
    sc = curve_scene()
    m = build_model(sc, alignment=False)
    st = cv.solve(m, R, CANT, SPEED / 3.6)
    lay = m.layout
    initial = {name: float(st.q[i]) for i, name in enumerate(lay.dof_names)}
    initial.update({name: float(st.omega[j]) for j, name in enumerate(lay.spin_names)})
    run = mbsrail.simulate(curve_scene(simulation={"initial": initial}))
    assert run.ok, run.message
    ch = run.channels
    for j, w in enumerate(lay.wheelsets):
        assert ch[f"{w}/y"][-1] == pytest.approx(st.q[lay.wheelset_y[j]], rel=5e-3)
        assert ch[f"{w}/alpha"][-1] == pytest.approx(st.q[lay.wheelset_alpha[j]], rel=5e-3)
        for k in (1, 2):
            assert ch[f"{w}/wheel{k}/Q"][-1] == pytest.approx(st.loads[j, LOAD[f"Q{k}"]], rel=5e-3)
    for dof in ("carbody/y", "carbody/phi"):
        assert ch[dof][-1] == pytest.approx(st.q[lay.dof[dof]], rel=5e-3)
    assert abs(st.q[lay.dof["carbody/y"]]) > 0.03  # the case is far from centred running


def tight_scene(**changes):
    """As :func:`curve_scene` in tight_curve's 300 m curve with 150 mm cant at 70 km/h (a
    deficiency of 43 mm, the leading wheelsets in flange contact), 2.5 ms steps."""
    route = {"sections": [{"type": "curve", "length": 3000.0, "radius": 300.0, "cant": 0.15}], "allow_jumps": True}
    d = {"track": {"speed_kmh": 70.0, "irregularity": {"spectrum": "none"}, "route": route},
         "simulation": {"engine": "exudyn", "duration": 2.0, "transient": 0.0, "step": 0.0025}}
    for key, value in changes.items():
        d[key] = {**d.get(key, {}), **value}
    return scene_from_dict(d)


def test_exudyn_holds_the_quasi_static_state_in_a_tight_curve():
    """As test_exudyn_holds_the_quasi_static_state in the 300 m curve, where the second-order
    terms are 16 times those of 1200 m: over two periods of the carbody's lower sway (0.45 Hz,
    damped 5 %, which the start sets swinging by 0.15 % in roll) the carbody's mean roll within
    0.1 % and its sway within 0.2 %, the bogies' roll within 0.5 %, every wheelset's y and angle of
    attack and the wheel loads within 0.2 % of their quantity's largest value (measured 0.03 %,
    0.05 %, 0.3 % and 0.02 %). Before issue 19's fixes the
    carbody settled 1.75 % off in roll: Exudyn held its bodies' heights (a 15 mm heave of the
    vertical springs that turned with the carbody's roll, +2.7 %), and the reference engine lacked
    the centripetal acceleration the CoM loses by running nearer the curve's centre (-0.5 %) and
    the second-order roll between two canted frames (-0.5 %; docs/guide/curves.md)."""
    sc = tight_scene()
    m = build_model(sc, alignment=False)
    st = cv.solve(m, 300.0, 0.15, 70.0 / 3.6)
    lay = m.layout
    initial = {name: float(st.q[i]) for i, name in enumerate(lay.dof_names)}
    initial.update({name: float(st.omega[j]) for j, name in enumerate(lay.spin_names)})
    run = mbsrail.simulate(tight_scene(simulation={"initial": initial, "duration": 6.6}))
    assert run.ok, run.message
    window = run.t >= 6.6 - 2 / 0.45
    ch = {k: v[window].mean() for k, v in run.channels.items()}
    for dof, tol in (("carbody/phi", 1e-3), ("carbody/y", 2e-3), ("bogie1/phi", 5e-3), ("bogie2/phi", 5e-3)):
        assert ch[dof] == pytest.approx(st.q[lay.dof[dof]], rel=tol), dof
    for idx in (lay.wheelset_y, lay.wheelset_alpha):
        scale = np.abs(st.q[list(idx)]).max()
        for i in idx:
            assert abs(ch[lay.dof_names[i]] - st.q[i]) < 2e-3 * scale, lay.dof_names[i]
    for j, w in enumerate(lay.wheelsets):
        for k in (1, 2):
            assert ch[f"{w}/wheel{k}/Q"] == pytest.approx(st.loads[j, LOAD[f"Q{k}"]], rel=2e-3)
    assert st.loads[0, LOAD["Y_sigma"]] != 0.0  # in flange contact


def test_the_route_tree_heaves_and_turns_its_frames_as_the_closed_forms():
    """The route tree's exact geometry (Exudyn's own kinematics, in inertial coordinates) on the
    300 m / 150 mm circle against the closed forms the reference engine's model uses:

    - the heave: settled, a bogie stands (1 - cos kappa a_b) sin(phi_t) / kappa above its track
      frame, the versine of its wheelsets seen from it times sin(phi_t) (0.27 mm), and the carbody
      its own bogies' versine times sin(phi_t) above that (15.3 mm in all): the vertical springs
      carry nothing more (measured within 0.1 % and 0.02 %);
    - the second-order roll between the carbody's and a bogie's canted frames: the secondary
      spring at lateral +b on the bogie is eps b lower than its twin at -b is higher, seen in the
      carbody's axes, eps = sin(phi_t) (cos(phi_t) dpsi^2 / 2 + dpsi alpha_b)
      (:func:`mbsrail.model.rhs.pair_roll_forces`), dpsi = a_c kappa the frames' heading
      difference; with the bogies unyawed and with bogie 1 yawed 5 mrad in its frame (measured
      within 0.01 %)."""
    kappa, phi = 1 / 300.0, math.asin(0.15 / 1.5)
    s, c = math.sin(phi), math.cos(phi)
    for alpha in (0.0, 0.005):
        m = build_model(tight_scene(simulation={"initial": {"bogie1/alpha": alpha}}), alignment=False)
        veh = RouteTreeVehicle(m)
        v = m.vehicle
        lay = m.layout
        x = {b: v.com[i][0] for i, b in enumerate(lay.bodies)}
        a_c, a_b = x["bogie1"] - x["carbody"], x["wheelset1"] - x["bogie1"]

        def versine(a):
            return (1.0 - math.cos(kappa * a)) / kappa

        q = np.array(veh.mbs.systemData.GetODE2Coordinates(exu.ConfigurationType.Current))
        heave = {b: q[veh.names.index(f"{b}/heave")] for b in ("carbody", "bogie1", "bogie2")}
        for b in ("bogie1", "bogie2"):
            assert heave[b] == pytest.approx(versine(a_b) * s, rel=3e-3), b
        assert heave["carbody"] == pytest.approx((versine(a_c) + versine(a_b)) * s, rel=1e-3)
        connectors = [i for i in range(veh.mbs.systemData.NumberOfObjects())
                      if veh.mbs.GetObject(i)["objectType"] == "ConnectorRigidBodySpringDamper"]
        disp, b_c = {}, 0.0
        for k, e in enumerate(v.elements):
            if lay.bodies[e.b1] == "carbody" and e.k[2] > 0.0:
                d = veh.mbs.GetObjectOutput(connectors[k], exu.OutputVariableType.DisplacementLocal)
                disp[(lay.bodies[e.b0], np.sign(e.local0[1]))] = d[2]  # the bogie's point from the carbody's
                b_c = abs(e.local0[1])
        for b, sign in (("bogie1", 1.0), ("bogie2", -1.0)):
            dpsi = sign * a_c * kappa
            eps = s * (c * dpsi**2 / 2 + dpsi * (alpha if b == "bogie1" else 0.0))
            half = (disp[(b, 1.0)] - disp[(b, -1.0)]) / 2
            assert half == pytest.approx(-eps * b_c, rel=1e-3), (b, alpha)


@pytest.mark.parametrize("shape", ["bloss", "clothoid"])
def test_engines_agree_through_a_transition(shape):
    """The cross-check's curve check on an 80 m transition into the curve (cant rising at
    1.5 mm/m): the two engines, one in the track-following frame and one in inertial
    coordinates, agree on every curving channel's mean in the curve within 1 % and on its
    history within 5 % r.m.s., each relative to its quantity's scale (measured at this 2.5 ms step
    0.35 % and 1.6 % on Bloss, 0.52 % and 3.2 % on the clothoid; at 1 ms 0.34 % and 0.46 %: the
    kicks are applied at the end of a step, first order in it). The clothoid checks the kicks at
    its ends (mbsrail.model.rhs.frame_kicks), which the Exudyn vehicle's driven bases produce by
    themselves."""
    route = {"sections": [{"type": "straight", "length": 10.0},
                          {"type": "transition", "length": 80.0, "shape": shape},
                          {"type": "curve", "length": 1000.0, "radius": R, "cant": CANT}]}
    sc = scene_from_dict({"track": {"speed_kmh": SPEED, "irregularity": {"spectrum": "none"}, "route": route},
                          "simulation": {"duration": 4.0, "transient": 0.0, "step": 0.0025}})
    res = crosscheck.curve_check(sc)
    assert res["ok"], res
    worst_mean = max(v[2] for v in res["channels"].values())
    worst_rms = max(v[3] for v in res["channels"].values())
    assert worst_mean < crosscheck.CURVE_MEAN_TOL and worst_rms < crosscheck.CURVE_RMS_TOL
    # the transition moved the vehicle: the carbody sways by centimetres
    assert abs(res["channels"]["carbody/y"][0]) > 0.02


def test_a_kink_in_the_cant_kicks_the_relative_rates_only():
    """frame_kicks across a clothoid's start: the frame's roll rate jumps by -V dphi, with dphi
    the jump of dphi_t/ds taken here from the route's own slopes on either side (finite
    differences of phi_t); each body's roll rate relative to the frame jumps by +V dphi and its
    lateral rate by -z V dphi, so that its absolute velocity (frame plus relative) does not."""
    route = {"sections": [{"type": "straight", "length": 30.0}, {"type": "transition", "length": 60.0},
                          {"type": "curve", "length": 200.0, "radius": 600.0, "cant": 0.15}]}
    m = build_model(scene_from_dict({"track": {"speed_kmh": 100.0, "route": route}}), alignment=False)
    sy = system(m)
    lay, V, eps = m.layout, 100 / 3.6, 1e-4
    phi = evaluate(m.route, np.array([30.0 - 2 * eps, 30.0 - eps, 30.0 + eps, 30.0 + 2 * eps]))["phi_t"]
    dphi = (phi[3] - phi[2]) / eps - (phi[1] - phi[0]) / eps
    assert dphi == pytest.approx(0.15 / 1.5 / 60.0, rel=1e-3)  # dh/ds over 2 l_r at h = 0
    b = sy.bodies
    lead = lay.bodies.index(lay.wheelsets[0])
    X0 = 30.0 - b.xs[lead] - 0.01  # the leading wheelset passes s = 30 m, nobody else
    x = np.zeros(lay.n_state)
    frame_kicks(X0, X0 + 0.02, V, sy, x)
    n = lay.n_dof
    for i in range(len(lay.bodies)):
        passed = X0 + b.xs[i] < 30.0 <= X0 + 0.02 + b.xs[i]
        if b.iy[i] >= 0:
            assert x[n + b.iy[i]] == pytest.approx(-b.z[i] * V * dphi if passed else 0.0, rel=1e-6, abs=1e-15)
        if b.iphi[i] >= 0:
            assert x[n + b.iphi[i]] == pytest.approx(V * dphi if passed else 0.0, rel=1e-6, abs=1e-15)
    assert np.count_nonzero(x) == 1  # the leading wheelset's lateral rate only (it has no roll DOF)


def test_the_two_axle_vehicle_curves_alike_on_both_engines():
    """The second vehicle from the same element types (issue 18) on a Bloss transition into a
    1000 m curve in flange contact: the route tree is built from the body table, so the two
    engines' curving maxima (angle of attack, wear number, flange force) agree within 1 %
    (measured 0.5 % at most)."""
    route = {"sections": [{"type": "straight", "length": 20.0},
                          {"type": "transition", "length": 60.0, "shape": "bloss"},
                          {"type": "curve", "length": 400.0, "radius": 1000.0, "cant": 0.08}]}
    sc = mbsrail.load_scene(ROOT / "scenes" / "two_axle.yaml", {
        "track.route": route, "track.irregularity.spectrum": "none", "simulation.duration": 5.0,
        "simulation.transient": 1.0})
    assert sc.vehicle.type == "two_axle"
    runs = {e: mbsrail.simulate(sc, engine=e) for e in ("reference", "exudyn")}
    assert all(r.ok for r in runs.values())
    ref, exu = (runs[e].summary.to_dict()["curving"]["wheelsets"] for e in ("reference", "exudyn"))
    for w in ref:
        for key in ("max_abs_aoa_rad", "max_tgamma_N", "max_flange_force_N"):
            assert exu[w][key] == pytest.approx(ref[w][key], rel=1e-2), (w, key)
    assert ref["wheelset1"]["max_flange_force_N"] > 1e4  # in flange contact
