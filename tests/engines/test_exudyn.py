"""Exudyn engine (issue 3): structure, linearisation and time-history cross-checks, failures,
for both formulations ('rigid': rigid bodies, the default; 'tree': one kinematic tree, the exact reference).

Tolerances are the issue's: eigenvalues within 1 % in frequency and 0.01 in damping ratio at
100 and 200 km/h; floor RMS within 1 %, carbody/y correlation > 0.999 over >= 5 s; hunting
limit cycle amplitude within 3 %, frequency within 1 %.
"""
from __future__ import annotations

import exudyn  # noqa: F401  (a pinned hard dependency: a broken install must fail, not skip)
import numpy as np
import pytest

from mbsrail.commands import crosscheck  # noqa: E402
from mbsrail.engines import exudyn_engine as ee  # noqa: E402
from mbsrail.engines import get_engine, reference  # noqa: E402
from mbsrail.model import build_model  # noqa: E402
from mbsrail.scene.schema import Scene, scene_from_dict  # noqa: E402

pytestmark = pytest.mark.exudyn

EXUDYN_STEP = 0.005  # the step at which the cross-check tolerances are met (and measured), both formulations
FORMULATIONS = ("tree", "rigid")


def _scene(formulation: str = "rigid", **sim) -> Scene:
    return scene_from_dict({"simulation": {"duration": 5.0, "transient": 1.0, "exudyn_formulation": formulation,
                                           **sim}})


def _formulation_scene(formulation: str) -> Scene:
    return scene_from_dict({"simulation": {"exudyn_formulation": formulation}})


def test_engine_registered():
    assert get_engine("exudyn") is ee.ENGINE and ee.ENGINE.name == "exudyn"
    assert set(ee.FORMULATIONS) == set(FORMULATIONS)


def test_scene_selects_formulation():
    for f in FORMULATIONS:
        assert ee.build_vehicle(build_model(_formulation_scene(f))).formulation == f


def test_tree_21_minimal_coordinates_no_constraints():
    veh = ee.TreeVehicle(build_model(Scene()))
    assert veh.formulation == "tree"
    assert veh.mbs.systemData.ODE2Size() == 21
    assert veh.mbs.systemData.AEsize() == 0


def test_rigid_21_free_coordinates_and_force_free_constraints():
    """3 Rxyz bodies (18) + 4 planar wheelsets (12) + 4 spin coordinates = 34, 13 locked: 21 DOFs.
    In the static state no locked coordinate carries a force (gravity against the preloads), which
    keeps Exudyn's constraint elimination from costing RK44 its order."""
    veh = ee.build_vehicle(build_model(Scene()), "rigid")
    sd = veh.mbs.systemData
    assert (sd.ODE2Size(), sd.AEsize()) == (34, 13)
    assert len(set(veh.tree_index)) == veh.tree_index.size == 21
    solver = veh.explicit_solver()
    veh.t_shift = -100.0  # design alignment: centred running
    solver.ComputeODE2RHS(veh.mbs)
    f = np.array(solver.GetSystemResidual())[:sd.ODE2Size()]
    locked = np.setdiff1d(np.arange(f.size), veh.tree_index)
    assert locked.size == 13
    assert np.max(np.abs(f[locked])) <= 1e-6 * Scene().vehicle.m_c * Scene().vehicle.g


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_gravity_roll_stiffness_from_preloaded_springs(formulation):
    """Independent analytic case: carbody roll stiffness of the element model, by hand,
    2 (k_phic + 2 k_zc b_c^2) + 4 k_yc h_c^2 - m_c g h_c (the last term from the preloads)."""
    v = Scene().vehicle
    m = build_model(Scene())
    M, K, D = ee.linearize_tree(m, formulation=formulation)
    expected = 2 * (v.k_phic + 2 * v.k_zc * v.b_c**2) + 4 * v.k_yc * v.h_c**2 - v.m_c * v.g * v.h_c
    assert K[2, 2] == pytest.approx(expected, rel=1e-6)
    h12 = v.h_b1 + v.h_b2
    bogie = (v.k_phic + 2 * v.k_zc * v.b_c**2 + 2 * v.k_yc * v.h_b2**2 + 4 * v.k_yb * v.h_b1**2
             + 4 * v.k_zb * v.b_b**2 - v.g * (h12 * v.m_c / 2 + v.h_b1 * v.m_b))
    assert K[5, 5] == pytest.approx(bogie, rel=1e-6)
    assert M[0, 0] == pytest.approx(v.m_c)
    assert M[20, 20] == pytest.approx(v.J_yw)


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_state_matrix_equals_reference_jacobian(formulation):
    m = build_model(Scene())
    A = ee.state_matrix(m, formulation)
    J = reference.jacobian(m)
    assert np.max(np.abs(A - J)) <= 1e-6 * np.max(np.abs(J))


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("speed", [100.0, 200.0])
def test_eigenvalues(speed, formulation):
    res = crosscheck.eigen_check(_formulation_scene(formulation), speed)
    assert res["formulation"] == formulation
    assert np.all(res["df"] <= 0.01), res["df"].max()
    assert np.all(res["dzeta"] <= 0.01), res["dzeta"].max()


@pytest.mark.slow
@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_time_history_crosscheck(formulation):
    res = crosscheck.time_history_check(_scene(formulation), exudyn_step=EXUDYN_STEP)
    assert res["status"] == ("ok", "ok") and res["formulation"] == formulation
    for p, (a, b, rel) in res["rms"].items():
        assert rel <= 0.01, (p, a, b)
    assert res["corr"] > 0.999


@pytest.mark.slow
@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_hunting_limit_cycle(formulation):
    res = crosscheck.hunting_check(_formulation_scene(formulation), 300.0, duration=6.0, window=3.0,
                                   exudyn_step=EXUDYN_STEP)
    assert res["ok"], res


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_same_channels_and_times_as_reference(formulation):
    s = scene_from_dict({"simulation": {"duration": 0.2, "transient": 0.1, "exudyn_formulation": formulation}})
    r = reference.simulate(build_model(s))
    e = ee.simulate(build_model(s))
    assert e.status == "ok" and e.engine == "exudyn" and e.info["formulation"].startswith(formulation)
    assert sorted(e.channels) == sorted(r.channels)
    np.testing.assert_allclose(e.t, r.t, atol=1e-9)
    np.testing.assert_allclose(e.channels["carbody/y"], r.channels["carbody/y"], atol=1e-8)


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_progress_and_chunks(formulation):
    s = scene_from_dict({"simulation": {"duration": 0.3, "transient": 0.1, "exudyn_formulation": formulation}})
    seen, rows = [], []
    res = ee.simulate(build_model(s), progress=seen.append, on_chunk=lambda t, ch: rows.append(t.size),
                      chunk_seconds=0.1)
    assert seen == pytest.approx([0.1, 0.2, 0.3])
    assert sum(rows) == res.t.size == 61


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_diverging_run_ends_like_reference(formulation):
    s = scene_from_dict({"simulation": {"duration": 2.0, "transient": 0.5, "step": 0.02, "output_rate": 50,
                                        "exudyn_formulation": formulation}})
    r = reference.simulate(build_model(s))
    e = ee.simulate(build_model(s))
    assert r.status != "ok"
    assert (e.status, e.message) == (r.status, r.message)
    assert e.t.size == r.t.size > 0  # partial results kept


def test_unsupported_integrator_is_a_clear_input_error():
    import mbsrail
    from mbsrail.scene.schema import SceneError

    s = scene_from_dict({"simulation": {"duration": 1.0, "transient": 0.5, "integrator": "LSODA"}})
    with pytest.raises(SceneError, match="integrator.*Exudyn"):
        mbsrail.simulate(s, engine="exudyn")
