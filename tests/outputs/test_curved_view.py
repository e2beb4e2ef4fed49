"""The viewer on a curved route (issue 19 item 3; mbsrail/recording/shapes.py): the centreline's
plan view against closed forms (a circle, a clothoid's Fresnel integrals), the bodies placed on
a circle, straight routes unchanged, and a curve run's MCAP log and .rrd read back: the frame
``vehicle`` turns by delta s / R, the bodies with it, and the drawn rails lie on the circle."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import fresnel

from mbsrail.physics import route as rt
from mbsrail.recording.mcap_log import read_log
from mbsrail.recording.shapes import pose_matrix, reference_positions
from mbsrail.run import main as run_main
from mbsrail.scene.schema import read_yaml, scene_from_dict

R = 600.0


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_plan_view_of_a_constant_curvature_route_is_a_circle(sign):
    r = rt.from_sections(np.array([0.0, 2500.0]), [sign / R], [sign / R], [0.0], [0.0], [rt.LINEAR], 1.5)
    p = rt.plan_view(r, 0.0, 2500.0, 1.0)  # more than half a turn
    centre_y = sign * R  # left: the centre on +y
    np.testing.assert_allclose(np.hypot(p["x"], p["y"] - centre_y) / R, 1.0, rtol=0, atol=1e-6)
    np.testing.assert_allclose(p["theta"], sign * p["s"] / R, rtol=1e-12, atol=1e-12)
    assert p["s"][0] == 0.0 and p["s"][-1] == 2500.0 and np.all(np.diff(p["s"]) <= 1.0 + 1e-12)


def test_plan_view_of_a_clothoid_is_the_fresnel_spiral():
    """kappa = s / (R L): theta = s^2 / (2 R L), x + i y = sqrt(pi R L) (C(u) + i S(u)), u = s / sqrt(pi R L)."""
    L = 200.0
    r = rt.from_sections(np.array([0.0, L]), [0.0], [1.0 / R], [0.0], [0.0], [rt.LINEAR], 1.5)
    p = rt.plan_view(r, 0.0, L, 2.0)
    a = math.sqrt(math.pi * R * L)
    S, C = fresnel(p["s"] / a)
    np.testing.assert_allclose(p["theta"], p["s"] ** 2 / (2 * R * L), rtol=0, atol=1e-14)
    np.testing.assert_allclose(p["x"], a * C, rtol=0, atol=1e-9)
    np.testing.assert_allclose(p["y"], a * S, rtol=0, atol=1e-9)


def curve_scene(cant: float = 0.0, **route):
    data = read_yaml("scenes/curve.yaml")
    data["track"]["route"] = {"sections": [{"type": "curve", "length": 3000.0, "radius": R, "cant": cant}],
                              "allow_jumps": True, **route}
    return scene_from_dict(data)


def _at_rest_channels(scene, s_lead: np.ndarray) -> dict:
    """Every body at its place by the geometry alone: wheelsets on the centreline, each bogie and
    the carbody on the chord of its supports at arc lengths -+a (R (1 - cos(a/R)) towards the centre)."""
    v, n = scene.vehicle, s_lead.size
    z = np.zeros(n)
    ch = {"wheelset1/s": s_lead}
    for b, a in (("carbody", v.a_c), ("bogie1", v.a_b), ("bogie2", v.a_b)):
        ch.update({f"{b}/y": z + R * (1.0 - math.cos(a / R)), f"{b}/phi": z, f"{b}/alpha": z})
    for j in range(1, 5):
        ch.update({f"wheelset{j}/y": z, f"wheelset{j}/alpha": z, f"wheelset{j}/zeta": z})
    return ch


@pytest.mark.parametrize("magnify", [1.0, 50.0])
def test_bodies_at_rest_stand_on_the_circle_turned_by_their_arc(magnify):
    scene = curve_scene()
    bodies = ("carbody", "bogie1", "bogie2", "wheelset1", "wheelset2", "wheelset3", "wheelset4")
    pose = pose_matrix(scene, _at_rest_channels(scene, np.array([300.0, 1000.0])), magnify).reshape(2, 7, 7)
    ref, v = reference_positions(scene), scene.vehicle
    for i, b in enumerate(bodies):
        x, y = pose[:, i, 0], pose[:, i, 1]
        a = {"carbody": v.a_c, "bogie1": v.a_b, "bogie2": v.a_b}.get(b, 0.0)
        # the frame 'vehicle' is the tangent frame at the carbody: the circle's centre at (0, R)
        np.testing.assert_allclose(np.hypot(x, y - R), R * math.cos(a / R), rtol=0, atol=1e-9, err_msg=b)
        yaw = 2 * np.arctan2(pose[:, i, 5], pose[:, i, 6])
        np.testing.assert_allclose(yaw, ref[b][0] / R, rtol=0, atol=1e-9, err_msg=b)
        np.testing.assert_allclose(pose[:, i, 2], ref[b][1], rtol=0, atol=1e-12, err_msg=b)


def test_cant_banks_the_bodies_towards_the_centre():
    cant = 0.15
    scene = curve_scene(cant)
    phi = math.asin(cant / 1.5)
    pose = pose_matrix(scene, _at_rest_channels(scene, np.array([500.0])), 50.0).reshape(7, 7)
    ref = reference_positions(scene)
    for i, b in enumerate(("wheelset1", "wheelset2", "wheelset3", "wheelset4"), start=3):
        up = ref[b][1]
        x, y, zc = pose[i, :3]
        np.testing.assert_allclose(math.hypot(x, y - R), R - up * math.sin(phi), rtol=0, atol=1e-9)
        assert zc == pytest.approx(up * math.cos(phi), abs=1e-12)
    c = pose[0]  # the carbody: yaw 0, so its quaternion is the cant's roll alone
    assert 2 * math.atan2(c[3], c[6]) == pytest.approx(-phi, abs=1e-12)


def test_straight_route_poses_are_those_of_no_route():
    data = read_yaml("scenes/ref.yaml")
    straight = scene_from_dict({**data, "track": {**data["track"], "route": {
        "sections": [{"type": "straight", "length": 100.0}]}}})
    plain = scene_from_dict(data)
    rng = np.random.default_rng(3)
    ch = {f"{b}/{q}": rng.normal(0, 1e-3, 50) for b in ("carbody", "bogie1", "bogie2") for q in ("y", "phi", "alpha")}
    ch.update({f"wheelset{j}/{q}": rng.normal(0, 1e-3, 50) for j in range(1, 5) for q in ("y", "alpha", "zeta")})
    ch["wheelset1/s"] = np.linspace(0, 50, 50)
    assert np.array_equal(pose_matrix(straight, ch, 50.0), pose_matrix(plain, ch, 50.0))


@pytest.fixture(scope="module")
def curve_run(tmp_path_factory):
    data = read_yaml("scenes/curve.yaml")
    data["track"].update(speed_kmh=100.0, irregularity={"spectrum": "none"}, route={"sections": [
        {"type": "straight", "length": 20.0}, {"type": "transition", "length": 40.0},
        {"type": "curve", "length": 400.0, "radius": R, "cant": 0.1}]})
    data["simulation"].update(duration=14.5, transient=1.0)
    data["output"].update(figure=False)
    path = tmp_path_factory.mktemp("curve") / "scene.yaml"
    import yaml

    path.write_text(yaml.safe_dump(data))
    run_dir = path.parent / "run"
    assert run_main([str(path), "--out", str(run_dir), "--quiet"]) == 0
    return run_dir


def test_mcap_poses_turn_by_the_arc_over_the_radius(curve_run):
    log = read_log(curve_run / "run.mcap")
    p, ch = log.poses, log.channels
    s_c = ch["wheelset1/s"] - (9.5 + 1.28)  # the carbody centre
    on = (s_c > 60.0 + 12.0) & (s_c < 460.0 - 12.0)  # the whole vehicle on the circle
    assert on.sum() > 500
    i, k = np.flatnonzero(on)[[0, -1]]
    ds = s_c[k] - s_c[i]
    heading = 2 * np.arctan2(p[("vehicle", "qz")], p[("vehicle", "qw")])
    assert heading[k] - heading[i] == pytest.approx(ds / R, rel=1e-9)
    # on the circle the frame 'vehicle' runs along it: distance R from one fixed centre
    cx = p[("vehicle", "tx")][on] - R * np.sin(heading[on])
    cy = p[("vehicle", "ty")][on] + R * np.cos(heading[on])
    assert np.ptp(cx) < 1e-6 and np.ptp(cy) < 1e-6
    for body in ("carbody", "bogie1", "wheelset1", "wheelset4"):
        # heading in the frame 'track' = the frame's + the body's own in it; the body's yaw in its
        # local frame (alpha, logged unmagnified) is what remains besides delta s / R
        own = 2 * np.arctan2(p[(body, "qz")], p[(body, "qw")])  # small roll: yaw to O(phi^2)
        world = heading + own
        turn = world[k] - world[i] - (ch[f"{body}/alpha"][k] - ch[f"{body}/alpha"][i])
        assert turn == pytest.approx(ds / R, abs=2e-5), body


def test_replayed_rails_lie_on_the_canted_circle(curve_run, tmp_path):
    from rerun.chunk import RrdReader

    from mbsrail.commands.replay import main as replay_main
    from mbsrail.recording.blueprint import TIMELINE

    rrd = tmp_path / "curve.rrd"
    assert replay_main([str(curve_run / "run.mcap"), "--rrd", str(rrd)]) == 0
    log = read_log(curve_run / "run.mcap")
    s_lead = log.channels["wheelset1/s"]
    phi, e0 = math.asin(0.1 / 1.5), 0.754
    checked = 0
    for chunk in RrdReader(rrd).stream():
        rb = chunk.to_record_batch()
        if chunk.entity_path != "/scene3d/rails" or "LineStrips3D:strips" not in rb.schema.names:
            continue
        for t, strips in zip(rb.column(TIMELINE).cast("int64").to_numpy(), rb.column("LineStrips3D:strips").to_pylist()):
            s_c = float(np.interp(t / 1e9, log.t, s_lead)) - (9.5 + 1.28)
            if not 60.0 + 75.0 < s_c < 460.0 - 75.0:  # the drawn stretch all on the circle
                continue
            for strip, side in zip(strips, (1.0, -1.0)):
                pts = np.array(strip)
                np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1] - R), R - side * e0 * math.cos(phi),
                                           rtol=0, atol=2e-4)  # float32 in the .rrd
                np.testing.assert_allclose(pts[:, 2], -side * e0 * math.sin(phi), rtol=0, atol=1e-5)
            checked += 1
    assert checked > 100
