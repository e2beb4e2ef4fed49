"""Second method: the fixed-step RK4 in numba against scipy's adaptive LSODA on the same RHS."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mbsrail.analyses.metrics import statistics
from mbsrail.core.coordinates import N_LOAD
from mbsrail.engines import reference
from mbsrail.engines.base import derail_bound, steps_of
from mbsrail.model import build_model
from mbsrail.model.rhs import system
from mbsrail.scene.schema import apply_overrides, load_scene, scene_dict, scene_from_dict

REF = Path(__file__).resolve().parents[2] / "scenes" / "ref.yaml"


def _scene(**over):
    base = scene_dict(load_scene(REF))
    return scene_from_dict(apply_overrides(base, {"simulation.duration": 4.0, "simulation.transient": 1.0,
                                              "simulation.engine": "reference", **over}))


def test_rk4_agrees_with_lsoda():
    rk = reference.simulate(build_model(_scene()))
    ls = reference.simulate(build_model(_scene(**{"simulation.integrator": "LSODA", "simulation.rtol": 1e-8,
                                                   "simulation.atol": 1e-11})))
    assert rk.ok and ls.ok
    assert np.array_equal(rk.t, ls.t)
    r1 = statistics(rk, 1.0)["rms_lateral_acceleration"]
    r2 = statistics(ls, 1.0)["rms_lateral_acceleration"]
    for p in r1:
        assert abs(r1[p] / r2[p] - 1) < 1e-4, (p, r1[p], r2[p])
    y1, y2 = rk.channels["carbody/y"], ls.channels["carbody/y"]
    assert np.max(np.abs(y1 - y2)) < 5e-4 * np.max(np.abs(y2))  # measured 1.1e-4 at ref.yaml's step


def test_the_straight_track_kernels_are_the_general_ones_without_their_zero_terms():
    """The RK4 and Jacobian kernels are compiled for straight and for curved track (the curve
    terms' code, even where it never ran, cost straight track 15 % of the kernel). On straight
    track the curved-track kernel evaluates every curve term, each zero there: it must give what
    the straight-track kernel gives, which therefore leaves out nothing else. The RK4 states
    agree to round-off (the curved kernel takes its fourth stage at t0 + (s + 1) h, not t + h),
    the Jacobians bit for bit."""
    model = build_model(_scene(**{"simulation.duration": 2.0}))
    sy, lay = system(model), model.layout
    assert sy.route.curved == 0.0
    h, every, n_steps = steps_of(model)
    runs = []
    for kernel in reference._RK4:
        x = model.x0.copy()
        rows = n_steps // every + 2
        out = (np.zeros((rows, lay.n_state)), np.zeros((rows, lay.n_state)),
               np.zeros((rows, lay.n_wheelsets, N_LOAD)), np.zeros((rows, lay.n_wheelsets)))
        status, steps, _ = kernel(x, 0.0, h, n_steps, every, sy, derail_bound(model), *out, 0)
        assert (status, steps) == (reference.STATUS_OK, n_steps)
        runs.append((out[0], out[1]))
    for a, b in zip(*runs):  # the sampled states, then their rates, each column against its own largest value
        assert np.max(np.abs(b - a) / np.maximum(np.max(np.abs(a), axis=0), 1e-30)) < 1e-10  # measured 6e-15, 2e-13
    J = [np.empty((lay.n_state, lay.n_state)) for _ in range(2)]
    x = np.linspace(-1e-3, 1e-3, lay.n_state)
    for kernel, out_J in zip(reference._JACOBIAN, J):
        kernel(0.3, x, 1e-7, sy, out_J)
    assert np.array_equal(J[0], J[1])
    assert np.array_equal(J[0], reference.jacobian(model, x, t=0.3))


# ------------------------------------------------------------------------------------------
# RK4 stability limit and the studies' step rule against known eigenvalues


def _rk4_amplification(z):
    return 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24


def _rk4_decays(lam: complex, h: float, steps: int = 4000) -> bool:
    """Integrate y' = lam y by classical RK4 steps written out here; True if |y| does not grow."""
    y = 1.0 + 0j
    for _ in range(steps):
        k1 = lam * y
        k2 = lam * (y + 0.5 * h * k1)
        k3 = lam * (y + 0.5 * h * k2)
        k4 = lam * (y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return abs(y) <= 1.0 + 1e-9


def test_rk4_stability_limit_known_eigenvalues():
    """Real eigenvalue -lam: h_max = 2.7853/lam, the root of |R(-x)| = 1 (found here by brentq);
    imaginary pair +-i w: |R(iy)|^2 = 1 - y^6/72 + y^8/576, so h_max = 2 sqrt(2)/w exactly."""
    from scipy.optimize import brentq

    from mbsrail.runs.driver import rk4_stability_limit

    x_real = brentq(lambda x: abs(_rk4_amplification(-x)) - 1.0, 2.0, 3.0, xtol=1e-14)
    assert x_real == pytest.approx(2.785293563, abs=1e-8)
    for lam in (1.0, 213.0, 5e4):
        assert rk4_stability_limit(np.array([-lam])) == pytest.approx(x_real / lam, rel=1e-9)
    for w in (1.0, 276.0):
        assert rk4_stability_limit(np.array([1j * w, -1j * w])) == pytest.approx(2 * np.sqrt(2) / w, rel=1e-9)
    # several modes: the most restrictive one sets the limit
    eig = np.array([-100.0, 50j, -50j, -3 + 20j, -3 - 20j])
    h = rk4_stability_limit(eig)
    assert h == pytest.approx(min(x_real / 100, 2 * np.sqrt(2) / 50), rel=1e-6)
    # and an actual RK4 integration decays just below the limit and grows just above it
    assert _rk4_decays(-213.0, 0.999 * x_real / 213.0) and not _rk4_decays(-213.0, 1.01 * x_real / 213.0)
    assert _rk4_decays(276j, 0.99 * 2 * np.sqrt(2) / 276) and not _rk4_decays(276j, 1.01 * 2 * np.sqrt(2) / 276)


@pytest.mark.parametrize("lam, rate, rule, n_expect", [
    (1000.0, 200.0, {"max": 0.01, "safety": 0.8}, 3),  # 0.8 x 2.785 ms = 2.23 ms -> 5 ms / 3
    (1000.0, 200.0, {"max": 0.001, "safety": 0.8}, 5),  # the rule's max binds -> 1 ms
    (100.0, 200.0, {"max": 0.01, "safety": 0.8}, 1),  # limit 27.9 ms: one step per output interval
    (3000.0, 100.0, {"max": 0.01, "safety": 0.5}, 22),  # 0.5 x 0.928 ms -> 10 ms / 22
])
def test_auto_step_against_a_known_eigenvalue(lam, rate, rule, n_expect):
    """auto_step: the largest h = T_out/n within min(max, safety x 2.7853/lam); n worked out by hand."""
    from types import SimpleNamespace

    from mbsrail.runs.driver import rk4_stability_limit
    from mbsrail.studies.worker import auto_step

    scene = SimpleNamespace(simulation=SimpleNamespace(output_rate=rate))
    info = {"rk4_step_limit_s": rk4_stability_limit(np.array([-lam]))}
    h = auto_step(scene, rule, info)
    t_out = 1.0 / rate
    assert h == pytest.approx(t_out / n_expect, rel=1e-12)
    bound = min(rule["max"], rule["safety"] * 2.785293563 / lam)
    assert h <= bound * (1 + 1e-12)
    assert n_expect == 1 or t_out / (n_expect - 1) > bound  # the next larger divisor would not fit


def test_first_failure_finds_the_first_bad_sample_and_passes_huge_finite_ones():
    """The driver's check of every chunk (what catches Exudyn's derailments and non-finite
    samples): the first row that is non-finite (state, spin or a floor channel) or has a wheelset
    beyond the derailment bound; none in a chunk whose values are finite but whose sum overflows
    (the check's quick path sums them)."""
    from mbsrail.core.results import Status
    from mbsrail.engines.base import Failure, Samples, first_failure

    model = build_model(_scene())
    lay = model.layout
    n, nw = 12, lay.n_wheelsets
    bound = derail_bound(model)

    def samples():
        rng = np.random.default_rng(3)
        return Samples(t=np.arange(n) * 0.01, q=rng.normal(0.0, 1e-3, (n, lay.n_dof)), omega=np.zeros((n, nw)),
                       floor={"floor/centre/a_y": rng.normal(0.0, 0.1, n)}, loads=np.zeros((n, nw, N_LOAD)),
                       zeta=np.zeros((n, nw)), layout=lay)

    assert first_failure(model, samples()) == (-1, None)
    s = samples()
    s.q[5, 0] = np.nan
    assert first_failure(model, s) == (5, Failure(Status.DIVERGED, float(s.t[5])))
    s = samples()
    s.floor["floor/centre/a_y"][3] = np.inf
    assert first_failure(model, s)[0] == 3
    s = samples()
    s.q[9, 0] = np.nan
    s.q[7, lay.wheelset_y[2]] = 1.01 * bound  # wheelset 3 first, the non-finite row after it
    row, failure = first_failure(model, s)
    assert (row, failure.kind, failure.wheelset) == (7, Status.DERAILED, 3)
    s = samples()
    s.omega[:, :] = 1e308  # finite, their sum is not
    assert first_failure(model, s) == (-1, None)
