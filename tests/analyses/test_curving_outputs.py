"""Curving outputs of every run (issue 19 item 4; mbsrail/analyses/curving_outputs.py): the RCF index against
the cited WLRM coefficients, the arc length, curvature, cant and a_nc channels against the
scene's own numbers, and the lateral balance of a steady curve (sum of the track-shift forces
= total mass x a_nc), which ties a_nc and Sigma Y to the model's physics."""
from __future__ import annotations

import math

import numpy as np
import pytest

import mbsrail
from mbsrail.analyses.curving_outputs import design_geometry, rcf_index
from mbsrail.physics.route import evaluate
from mbsrail.scene.schema import Curving, SceneError, read_yaml, scene_from_dict

R, CANT, V_KMH = 1200.0, 0.12, 160.0
STRAIGHT, TRANSITION, CURVE = 20.0, 250.0, 500.0


def cited_wlrm(t: np.ndarray) -> np.ndarray:
    """The function as aliSaleh123/railway_project crack_initiation/create_di_df.py gives it (CURVING.md sec. 4)."""
    return np.select([t < 20, t <= 65, t <= 175], [0.0, 2.22e-7 * t - 4.44e-6, -9.09e-8 * t + 1.59e-5], 0.0)


def test_rcf_index_defaults_are_the_cited_wlrm_function():
    c = Curving()
    t = np.linspace(-10.0, 300.0, 3101)
    got = rcf_index(t, c.rcf_onset_N, c.rcf_peak_N, c.rcf_wear_N, c.rcf_peak_index)
    # the cited coefficients are rounded to three digits: 1e-8 is 0.1 % of the peak
    np.testing.assert_allclose(got, cited_wlrm(t), rtol=0, atol=1.2e-8)
    assert got.max() == pytest.approx(1.0e-5) and got[t >= 175].max() == 0.0 and got[t <= 20].max() == 0.0


def test_rcf_thresholds_out_of_order_are_refused_naming_the_key():
    data = read_yaml("scenes/curve.yaml")
    data["output"]["curving"] = {"rcf_onset_N": 70.0}
    with pytest.raises(SceneError, match="output.curving"):
        scene_from_dict(data)


@pytest.fixture(scope="module")
def steady_curve():
    """The curve scene without irregularity, entered through a Bloss transition (the gentlest: the
    flange contact still excites a slow carbody sway, decaying over the 500 m of curve)."""
    data = read_yaml("scenes/curve.yaml")
    data["track"]["irregularity"] = {"spectrum": "none"}
    data["track"]["route"]["sections"] = [
        {"type": "straight", "length": STRAIGHT}, {"type": "transition", "length": TRANSITION, "shape": "bloss"},
        {"type": "curve", "length": CURVE, "radius": R, "cant": CANT, "direction": "left"}]
    V = V_KMH / 3.6
    data["simulation"].update(duration=(STRAIGHT + TRANSITION + CURVE) / V, transient=1.0)
    data["output"].update(mcap=False, figure=False)
    scene = scene_from_dict(data)
    run = mbsrail.simulate(scene)
    model, result, summary = run.model, run.result, run.summary
    assert result.status == "ok"
    return scene, model, result, summary


def test_compiled_design_geometry_is_the_routes_own(steady_curve):
    route = steady_curve[1].route
    s = np.linspace(-30.0, 900.0, 9301)
    got, want = design_geometry(route, s), evaluate(route, s)
    assert np.array_equal(got["kappa"], want["kappa"]) and np.array_equal(got["cant"], want["cant"])
    np.testing.assert_allclose(got["phi_t"], want["phi_t"], rtol=0, atol=1e-16)  # asin: numba's and numpy's


def test_arc_length_curvature_and_cant_under_each_wheelset(steady_curve):
    scene, model, result, _ = steady_curve
    ch, t, V = result.channels, result.t, V_KMH / 3.6
    v = scene.vehicle
    behind = {1: 0.0, 2: 2 * v.a_b, 3: 2 * v.a_c, 4: 2 * v.a_c + 2 * v.a_b}  # seed eqs 2.3-2.4 (E2)
    for j, d in behind.items():
        s = ch[f"wheelset{j}/s"]
        np.testing.assert_allclose(s, V * t - d, rtol=0, atol=1e-9)
        # Bloss's transition and the curve by hand: 3 xi^2 - 2 xi^3 of the curve's values
        xi = np.clip((s - STRAIGHT) / TRANSITION, 0.0, 1.0)
        f = xi * xi * (3.0 - 2.0 * xi)
        np.testing.assert_allclose(ch[f"wheelset{j}/kappa"], f / R, rtol=0, atol=1e-15)
        np.testing.assert_allclose(ch[f"wheelset{j}/cant"], f * CANT, rtol=0, atol=1e-15)


def test_uncompensated_acceleration_on_the_curve(steady_curve):
    _, _, result, summary = steady_curve
    ch, V = result.channels, V_KMH / 3.6
    phi = math.asin(CANT / 1.5)
    a_nc = V * V / R * math.cos(phi) - 9.81 * math.sin(phi)  # CURVING.md sec. 2
    on = ch["wheelset4/s"] > STRAIGHT + TRANSITION + 1.0  # the whole vehicle in the circular curve
    assert on.sum() > 100
    np.testing.assert_allclose(ch["carbody/a_nc"][on], a_nc, rtol=1e-12)
    assert np.all(ch["carbody/a_nc"][ch["wheelset1/s"] < STRAIGHT - 1.0] == 0.0)
    assert summary["curving"]["max_abs_a_nc_ms2"] == pytest.approx(a_nc, rel=1e-12)


def test_steady_curve_lateral_balance_and_summary_maxima(steady_curve):
    """On the circle: the rails carry the whole vehicle's m a_nc (CURVING.md sec. 3). What the
    carbody's decaying sway (about 0.5 Hz, +-1.5 % here) adds averages out over its periods."""
    scene, model, result, summary = steady_curve
    ch, v = result.channels, scene.vehicle
    settled = ch["wheelset4/s"] > STRAIGHT + TRANSITION + 100.0  # 9 s, four periods of the sway
    assert settled.sum() > 1500
    total = sum(ch[f"wheelset{j}/wheel1/Y"] + ch[f"wheelset{j}/wheel2/Y"] - ch[f"wheelset{j}/Y_sigma"]
                for j in range(1, 5))[settled]
    mass = v.m_c + 2 * v.m_b + 4 * v.m_w
    expected = mass * ch["carbody/a_nc"][settled]
    np.testing.assert_allclose(total, expected, rtol=0.03)
    assert total.mean() == pytest.approx(expected.mean(), rel=2e-3)
    per = summary["curving"]["wheelsets"]
    assert set(per) == {f"wheelset{j}" for j in range(1, 5)}
    after = result.t >= scene.simulation.transient - 1e-12
    for j in range(1, 5):
        w = per[f"wheelset{j}"]
        assert w["max_abs_aoa_rad"] == float(np.max(np.abs(ch[f"wheelset{j}/alpha"][after])))
        assert 0.0 <= w["max_rcf_index"] <= 1.0e-5 and w["max_tgamma_N"] > 0.0
    assert max(w["max_flange_force_N"] for w in per.values()) == summary["max_flange_force_N"]
    # the leading wheelset of each bogie steers the bogie round: the larger angle of attack
    assert per["wheelset1"]["max_abs_aoa_rad"] > per["wheelset2"]["max_abs_aoa_rad"]
