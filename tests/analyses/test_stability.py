"""Stability analyses (issue 10): modes, tracking, linear critical speed, EN 14363 criteria,
speed law, non-linear critical speed. Each test checks against something the code under
test does not compute itself: published values, a closed form, a direct linearisation, a second
engine, a simulated free response, or a direct computation."""
from __future__ import annotations

import math

import numpy as np
import pytest

import mbsrail
from mbsrail.engines import reference
from mbsrail.scene.schema import SceneError
from mbsrail.stability.locus import SpeedFamily, critical_speed, eig_all, first_critical_speed, track

REF = "scenes/ref.yaml"


@pytest.fixture(scope="module")
def ref_scene():
    return mbsrail.load_scene(REF, overrides={"simulation.engine": "reference"})


@pytest.fixture(scope="module")
def family(ref_scene):
    return SpeedFamily(ref_scene)


# --------------------------------------------------------------------------------------------
# modes


def test_mode_names_and_frequencies_match_the_published_body_modes(ref_scene):
    """DOMAIN.md sec. 6.2/6.3: carbody lower sway 0.459 Hz, yaw 0.782 Hz, upper sway 1.213 Hz
    (zeta 0.05, 0.11, 0.15); least damped bogie mode at 200 km/h 3.95 Hz, zeta 0.11."""
    from mbsrail.analyses.modes import mode_table

    table = mode_table(mbsrail.linearize(ref_scene, speed_kmh=200.0))
    by_name = {}
    for m in table:
        by_name.setdefault(m.name, m)
    for name, f, z in (("carbody lower sway", 0.459, 0.05), ("carbody yaw", 0.782, 0.11),
                       ("carbody upper sway", 1.213, 0.15)):
        assert name in by_name, [m.name for m in table]
        assert by_name[name].frequency_hz == pytest.approx(f, abs=0.02)
        assert by_name[name].damping_ratio == pytest.approx(z, abs=0.01)
    bogie = [m for m in table if m.name.startswith("bogie") and "(real)" not in m.name]
    least = min(bogie, key=lambda m: m.damping_ratio)
    assert "yaw/hunting" in least.name
    assert least.frequency_hz == pytest.approx(3.95, abs=0.1)
    assert least.damping_ratio == pytest.approx(0.11, abs=0.015)
    for m in table:  # kinetic-energy shares are fractions of one
        assert sum(m.dof_share.values()) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("path,speed", [(REF, 120.0), (REF, 200.0), (REF, 250.0), ("scenes/two_axle.yaml", 100.0)])
def test_hunting_frequency_is_the_least_damped_bogie_mode_of_the_mode_table(path, speed):
    """The EN 14363 band's f0 (:func:`hunting_frequency`, which names the modes from the least
    damped up and stops at the first bogie mode) is the least damping ratio over the whole mode
    table's oscillating bogie modes above 0.5 Hz (any oscillating mode without bogies), and the
    same from an eigen-decomposition already computed (:func:`mbsrail.model.linear.modes_of`)."""
    from mbsrail.analyses.modes import hunting_frequency, mode_table
    from mbsrail.model.linear import Modes, modes_of

    lin = mbsrail.linearize(mbsrail.load_scene(path), speed_kmh=speed)
    modes = lin.eigen()
    fast = modes.frequency_hz > 0.5
    table = [m for m in mode_table(lin, Modes(modes.eigenvalues[fast], modes.vectors[:, fast], modes.n_dof))
             if "(real)" not in m.name]
    bogie = [m for m in table if m.name.startswith("bogie")]
    assert bool(bogie) == (path == REF)  # the two-axle vehicle has no bogie modes
    expected = min(bogie or table, key=lambda m: m.damping_ratio).frequency_hz
    assert hunting_frequency(lin) == expected
    assert hunting_frequency(lin, modes_of(*np.linalg.eig(lin.A), lin.layout.n_dof)) == expected


def test_modes_rrd_has_one_entity_per_mode(ref_scene, tmp_path):
    from mbsrail.analyses.modes import mode_table
    from mbsrail.stability.recording import shown_modes, write_modes_rrd

    lin = mbsrail.linearize(ref_scene)
    modes = lin.eigen()
    table = mode_table(lin, modes)
    path = write_modes_rrd(tmp_path / "modes.rrd", ref_scene, modes, table, 200.0, "reference")
    from rerun.chunk import RrdReader

    entities = {str(c.entity_path) for c in RrdReader(str(path)).stream().to_chunks()}
    shown = shown_modes(table)
    roots = {e.split("/")[2] for e in entities if e.startswith("/modes/")}
    assert len(roots) == len(shown) == 9  # 3 carbody and 6 bogie modes below 30 Hz (wheelset modes: 36, 44 Hz)
    assert any("carbody_lower_sway" in r for r in roots)
    for body in ("carbody", "bogie1", "wheelset4"):  # every body of every mode is animated
        assert all(f"/modes/{r}/{body}" in entities for r in roots)


# --------------------------------------------------------------------------------------------
# speed structure, tracking, critical speed


def test_fitted_speed_family_equals_direct_linearisation(ref_scene, family):
    """A(V) = A0 + V A1 + A2/V from three linearisations, against a fourth at other speeds."""
    for v in (33.3, 133.0, 390.0):
        direct = mbsrail.linearize(ref_scene, speed_kmh=v).A
        assert np.linalg.norm(family.A(v) - direct) <= 1e-9 * np.linalg.norm(direct)


def test_tracking_follows_a_veering_pair_and_a_true_crossing():
    """2 DOF, M = I, K(p) = [[1 + p, c], [c, 3 - p]], light damping. With c > 0 the eigenvalues
    veer at p = 1 (never cross): the branch ordered by frequency is the continuous one, and the
    tracked branches must stay on it (no swap). With c = 0 they cross: the branches must keep
    their shapes (DOF 1 stays DOF 1), which frequency sorting would swap."""
    ps = np.linspace(0.0, 2.0, 201)

    def A(p, c):
        K = np.array([[1 + p, c], [c, 3 - p]])
        C = 0.01 * np.eye(2)
        return np.block([[np.zeros((2, 2)), np.eye(2)], [-K, -C]])

    lam, _ = track([eig_all(A(p, 0.05)) for p in ps])
    up = lam[:, lam[0].imag > 0]  # the two branches with Im > 0
    hi = np.argmax(up[0].imag)
    sorted_hi = np.max(np.stack([np.sort(u.imag) for u in up]), axis=1)
    assert np.allclose(up[:, hi].imag, sorted_hi, rtol=1e-9)  # stays on the upper (veering) branch
    assert np.all(np.abs(np.diff(up[:, hi].imag)) < 0.02)

    eigs = [eig_all(A(p, 0.0)) for p in ps]
    lam, _ = track(eigs)
    # branch that starts as DOF 1 (k = 1 + p, lower frequency at p = 0) must end at sqrt(3)
    start = np.flatnonzero((lam[0].imag > 0) & (np.abs(lam[0].imag - 1.0) < 1e-2))[0]
    assert lam[-1, start].imag == pytest.approx(math.sqrt(3.0), rel=1e-3)


def test_critical_speed_brackets_the_direct_linearisation(ref_scene, family):
    """The solved speed against the sign of the largest real part of direct linearisations
    0.1 km/h either side, and the README's ~255 km/h."""
    c = critical_speed(family)
    vc = c["critical_speed_kmh"]
    assert vc == pytest.approx(255.0, abs=2.0)
    below = np.linalg.eigvals(mbsrail.linearize(ref_scene, speed_kmh=vc - 0.1).A).real.max()
    above = np.linalg.eigvals(mbsrail.linearize(ref_scene, speed_kmh=vc + 0.1).A).real.max()
    assert below < 0 < above
    assert "hunting" in c["unstable_mode"]
    assert c["speed_at_5pct_damping_kmh"] < vc


def test_lowest_crossing_when_two_hunting_modes_cross_in_one_grid_interval(ref_scene):
    """k_yb = 1.48e6 N/m (a point of the k_yb study): the bogies' in-phase and antiphase hunting
    modes (0.03 rad/s apart) both go unstable between 200 and 210 km/h. Both the full report and
    the study's scan give the lowest crossing, checked against a brute-force 0.005 km/h scan of
    direct linearisations; no mode is unstable on a 2 km/h grid below it."""
    scene = mbsrail.load_scene(ref_scene, {"vehicle.k_yb": 1478757.63663})
    fam = SpeedFamily(scene)
    vc, state = first_critical_speed(fam, 20.0, 500.0, 10.0)
    full = critical_speed(fam, 20.0, 500.0, step=10.0)["critical_speed_kmh"]
    assert state == "critical speed found" and full == vc

    def top(v):
        return np.linalg.eigvals(mbsrail.linearize(scene, speed_kmh=v).A).real.max()

    fine = np.arange(vc - 0.05, vc + 0.05, 0.005)
    signs = np.array([top(v) >= 0 for v in fine])
    first = fine[np.argmax(signs)]
    assert signs.any() and not signs[0] and abs(first - vc) <= 0.01
    assert all(top(v) < 0 for v in np.arange(20.0, vc - 1.0, 2.0))
    lam = np.linalg.eigvals(fam.A(vc + 0.03))
    assert np.sum(lam.real > 0) == 2, "one pair just above the critical speed: the other crosses 0.06 km/h later"
    assert np.sum(np.linalg.eigvals(fam.A(vc + 0.5)).real > 0) == 4, "the second pair within 0.5 km/h"


def test_both_engines_agree_on_the_critical_speed(ref_scene, family):
    exu = critical_speed(SpeedFamily(ref_scene, engine="exudyn"))
    assert exu["critical_speed_kmh"] == pytest.approx(critical_speed(family)["critical_speed_kmh"], abs=0.5)


def test_single_wheelset_critical_speed_closed_form(ref_scene):
    """A wheelset held by a lateral spring k_y and a yaw spring k_psi to a fixed frame, Kalker's
    linear creep (f11, f22 of the scene's contact constants, mbsrail.model.contact_constants):

        m y'' + (2 f22 / V) y' + k_y y - 2 f22 psi = 0
        I psi'' + (2 f11 e0^2 / V) psi' + k_psi psi + (2 f11 e0 gamma_e / r0) y = 0

    (Wickens, Fundamentals of Rail Vehicle Dynamics, ch. 2: the wheelset on elastic restraints;
    Iwnicki (ed.), Handbook of Railway Vehicle Dynamics, ch. on stability). Its characteristic
    quartic a4 s^4 + ... + a0 has a3 = P/V, a1 = Q/V, a2 = R + S/V^2, so the Hurwitz boundary
    a1 a2 a3 = a4 a1^2 + a0 a3^2 is linear in 1/V^2: V_c^2 = P Q S / (a4 Q^2 + a0 P^2 - P Q R).
    The code's bracketing and Brent solve on the same 4-state model must give it."""
    from mbsrail.model import contact_constants

    _cc, derived = contact_constants(ref_scene)
    f11, f22 = derived["f11_N"], derived["f22_N"]
    c = ref_scene.contact
    m, J_z = ref_scene.vehicle.m_w, ref_scene.vehicle.J_zw
    e0, r0, ge = c.e_0, c.r_0, derived["gamma_e"]
    k_y, k_psi = 1.0e6, 2.0e6
    F, G, H = 2 * f22, 2 * f11 * e0**2, 2 * f11 * e0 * ge / r0
    P, Q, R, S = m * G + J_z * F, F * k_psi + G * k_y, m * k_psi + J_z * k_y, F * G
    a4, a0 = m * J_z, k_y * k_psi + F * H
    vc_closed = math.sqrt(P * Q * S / (a4 * Q**2 + a0 * P**2 - P * Q * R)) * 3.6

    class Wheelset:
        def A(self, v_kmh):
            V = v_kmh / 3.6
            M = np.diag([m, J_z])
            Cm = np.diag([F / V, G / V])
            K = np.array([[k_y, -F], [H, k_psi]])
            Mi = np.linalg.inv(M)
            return np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ K, -Mi @ Cm]])

    assert 20 < vc_closed < 2000
    res = critical_speed(Wheelset(), 10.0, 3000.0, step=10.0)
    assert res["critical_speed_kmh"] == pytest.approx(vc_closed, abs=0.05)


def test_whole_range_stable_or_unstable_is_reported_not_raised(family):
    lo = critical_speed(family, 20.0, 200.0)
    assert lo["critical_speed_kmh"] is None and "stable at every speed" in lo["state"]
    hi = critical_speed(family, 300.0, 400.0)
    assert hi["critical_speed_kmh"] is None and "unstable at every speed" in hi["state"]
    assert hi["least_damping_ratio"] < 0 < lo["least_damping_ratio"]


def test_least_damping_already_below_5pct_at_the_range_start_is_reported_there(ref_scene, family):
    """Started where some mode is already at or below 5 % (the carbody lower sway, 4.8-5.0 % from
    ~26 km/h), the least-damping speed is the range's start, not a later downward crossing. The
    premise is checked on a direct linearisation's oscillating eigenvalues at 100 km/h."""
    lam = np.linalg.eigvals(mbsrail.linearize(ref_scene, speed_kmh=100.0).A)
    osc = lam[np.abs(lam.imag) > 1e-3 * np.abs(lam)]
    assert np.min(-osc.real / np.abs(osc)) <= 0.05
    c = critical_speed(family, 100.0, 400.0)
    assert "note" in c
    assert c["speed_least_damping_all_modes_at_5pct_kmh"] == 100.0


@pytest.mark.parametrize("argv, key", [(["--from", "300", "--to", "100"], "--from"),
                                       (["--from", "100", "--to", "100"], "--from"),
                                       (["--step", "0"], "--step"),
                                       (["--ramp", "--ramp-from", "150", "--ramp-to", "300"], "--ramp-to")])
def test_bad_speed_ranges_exit_2_naming_the_option(argv, key, capsys, tmp_path):
    from mbsrail.commands.stability import main

    rc = main([REF, "--set", "simulation.engine=reference", "--locus", "--out", str(tmp_path), *argv])
    assert rc == 2
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err


def test_speed_law_validation():
    for bad, word in (([[0, 200], [10, 0]], "positive"), ([[0, 200], [5, 150], [5, 120]], "increase"),
                      ([[1, 200]], "first time")):
        with pytest.raises(SceneError, match="speed_law") as exc:
            mbsrail.load_scene(REF, overrides={"track.speed_law": bad})
        assert word in str(exc.value)


def test_step_check_covers_the_whole_speed_law():
    """The creep damping grows as 1/V, so the RK4 step limit falls with the speed (8.9 ms at
    200 km/h, 1.7 ms at 30 km/h): a profile braking 200 -> 30 km/h must be judged at 30 km/h,
    not at track.speed_kmh, and a failure is located at the distance travelled, not at V t."""
    from mbsrail.engines.base import Failure, failure_message
    from mbsrail.model import build_model

    const = mbsrail.load_scene(REF, {"simulation.engine": "reference", "track.speed_kmh": 30})
    slow = reference.stability(build_model(const))["rk4_step_limit_s"]
    sc = mbsrail.load_scene(REF, {"simulation.engine": "reference", "track.speed_law": [[0, 200], [5, 30]]})
    model = build_model(sc)
    info = reference.stability(model)
    assert info["rk4_step_limit_s"] == pytest.approx(slow, rel=1e-9) and info["at_speed_kmh"] == pytest.approx(30)
    at_8ms = {"simulation.step": 0.008, "simulation.output_rate": 125, "simulation.duration": 1.0,
              "simulation.transient": 0.0}
    assert mbsrail.simulate(mbsrail.load_scene(REF, {"simulation.engine": "reference"} | at_8ms)).ok
    with pytest.raises(SceneError, match="simulation.step"):
        mbsrail.simulate(mbsrail.load_scene(sc, at_8ms))
    # 5 s braking from 200 to 30 km/h covers (200 + 30) / 2 / 3.6 * 5 = 159.7 m, not 200 / 3.6 * 5
    msg = failure_message(model, Failure("derailed", 5.0, 1))
    assert "x = 159.7 m" in msg


def test_speed_law_under_solve_ivp_is_the_rk4_run():
    """One right-hand side holds the speed law, so an adaptive solve_ivp run follows it too: the
    alignment under the wheelsets is the RK4 run's to rounding, the motion agrees to the
    integrators' difference (LSODA at rtol 1e-6 against RK4 at 5 ms)."""
    sc = mbsrail.load_scene(REF, overrides={"track.speed_law": [[0, 200], [2, 150]],
                                             "simulation.duration": 2.0, "simulation.transient": 0.5})
    a = mbsrail.simulate(sc, engine="reference")
    b = mbsrail.simulate(mbsrail.load_scene(sc, {"simulation.integrator": "LSODA"}), engine="reference")
    assert a.ok and b.ok
    assert np.max(np.abs(a["wheelset3/zeta"] - b["wheelset3/zeta"])) < 1e-12 * np.max(np.abs(a["wheelset3/zeta"]))
    for k in ("wheelset1/y", "bogie2/alpha", "floor/front/a_y"):
        assert np.max(np.abs(a[k] - b[k])) < 1e-2 * np.max(np.abs(a[k])), k


def test_cli_writes_summary_and_figures(tmp_path):
    import json

    from mbsrail.commands.stability import main

    rc = main([REF, "--set", "simulation.engine=reference", "--step", "5", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["linear"]["critical_speed_kmh"] == pytest.approx(255.35, abs=0.5)
    assert {"modes_rrd", "root_locus_png"} <= set(s["files"])
    assert (tmp_path / "root_locus.png").stat().st_size > 10_000
    lam = np.linalg.eigvals(mbsrail.linearize(REF, engine="reference").A)
    assert len(s["modes"]["list"]) == int(np.sum(lam.imag >= -1e-9 * np.abs(lam)))  # one per conjugate pair


@pytest.mark.slow
def test_cli_ramp_writes_its_time_history_and_figure(tmp_path):
    """stability --ramp writes ramp_down.parquet and ramp_down.png, listed in summary.json; the
    speed at the first sample where the stored envelope falls below half its value at the ramp's
    start is the summary's non-linear critical speed (recomputed from the file, not taken from it)."""
    import json

    import pyarrow.parquet as pq

    from mbsrail.commands.stability import main
    from mbsrail.stability.nonlinear import HOLD_S

    rc = main([REF, "--set", "simulation.engine=reference", "--ramp", "--ramp-from", "290", "--ramp-to", "230",
               "--ramp-rate", "4", "--from", "240", "--to", "270", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert {"ramp_down_png", "ramp_down_parquet"} <= set(s["files"])
    assert (tmp_path / "ramp_down.png").read_bytes()[:4] == b"\x89PNG"
    tab = pq.read_table(tmp_path / "ramp_down.parquet").to_pydict()
    t, v, env = (np.asarray(tab[k]) for k in ("t_s", "speed_kmh", "envelope_m"))
    assert {f"wheelset{j}/y_rel_m" for j in range(1, 5)} <= set(tab)
    y = np.max(np.abs(np.stack([tab[f"wheelset{j}/y_rel_m"] for j in range(1, 5)])), axis=0)
    assert np.all(env >= y) and env.max() == pytest.approx(y.max(), rel=1e-9)  # a running maximum of |y - zeta|
    a0 = env[np.searchsorted(t, HOLD_S)]
    k = np.flatnonzero((t >= HOLD_S - 1.0) & (env < 0.5 * a0))[0]
    assert s["ramp_down"]["critical_speed_kmh"] == pytest.approx(v[k], abs=1e-9)


# --------------------------------------------------------------------------------------------
# speed law in the reference engine


def test_constant_speed_law_equals_constant_speed(ref_scene):
    """A profile holding 200 km/h runs through the separate kernel; it must reproduce the
    constant-speed kernel (same arithmetic up to how V t is formed)."""
    short = mbsrail.load_scene(ref_scene, {"simulation.duration": 3.0, "simulation.transient": 1.0})
    a = mbsrail.simulate(short)
    b = mbsrail.simulate(mbsrail.load_scene(short, {"track.speed_law": [[0.0, 200.0]]}))
    for k in ("wheelset1/y", "bogie2/alpha", "floor/front/a_y", "wheelset3/zeta"):
        assert np.allclose(a[k], b[k], rtol=1e-9, atol=1e-12 * np.max(np.abs(a[k]))), k


def test_speed_law_distance_drives_the_alignment(ref_scene):
    """Under a deceleration the alignment seen by wheelset 1 is the design alignment at the
    integrated distance: compare with a direct trapezoidal integration of V(t)."""
    from mbsrail.model import build_model
    from mbsrail.physics.speed import SpeedFunction
    from mbsrail.physics.track import alignment_at

    prof = [[0.0, 200.0], [1.0, 200.0], [3.0, 120.0]]
    sc = mbsrail.load_scene(ref_scene, {"simulation.duration": 3.0, "simulation.transient": 1.0,
                                        "track.speed_law": prof})
    run = mbsrail.simulate(sc)
    t = run.t
    v = SpeedFunction(prof).speed(t)
    x = np.concatenate([[0.0], np.cumsum(np.diff(t) * 0.5 * (v[1:] + v[:-1]))])
    g = build_model(sc).track
    z = np.array([alignment_at(xi, g.z0, g.z1, g.z2, g.dx)[0] for xi in x])
    assert np.max(np.abs(run["wheelset1/zeta"] - z)) < 1e-6 * np.max(np.abs(z)) + 1e-12


@pytest.mark.slow
@pytest.mark.parametrize("formulation", ["rigid", "tree"])
def test_both_engines_agree_under_a_speed_law(formulation):
    """A deceleration 260 -> 200 km/h on the reference track: the Exudyn engine (its own
    kernel, braking torque on the spin coordinates) against the reference engine. The spin-rate
    perturbation, and with it the creep forces, differ for ~20 ms after the profile's corner (RK44
    applies the new braking torque in the last stage of the step that ends on it), so those are
    compared away from it."""
    sc = mbsrail.load_scene(REF, overrides={"simulation.duration": 4.0, "simulation.transient": 1.0,
                                            "simulation.exudyn_formulation": formulation,
                                            "track.speed_law": [[0, 260], [1, 260], [4, 200]]})
    a = mbsrail.simulate(sc, engine="reference")
    b = mbsrail.simulate(sc, engine="exudyn")
    assert a.ok and b.ok
    for k in ("wheelset1/y", "bogie2/alpha", "floor/rear/a_y", "wheelset4/zeta"):
        assert np.max(np.abs(a[k] - b[k])) <= 2e-3 * np.max(np.abs(a[k])), k
    away = np.abs(a.t - 1.0) > 0.1
    # the engines differ by 3e-3 of the peak in the wheel forces at a constant 260 km/h already
    # (5 ms step, close to the critical speed): the profile must not add to that
    for k in ("wheelset2/omega", "wheelset3/wheel2/Y", "wheelset1/wheel1/X"):
        assert np.max(np.abs(a[k] - b[k])[away]) <= 5e-3 * np.max(np.abs(a[k])), k


# --------------------------------------------------------------------------------------------
# EN 14363 criteria


def test_sliding_rms_of_a_known_sine():
    """A sine of amplitude A at f0 in the pass band: band-passed sliding r.m.s. = A/sqrt(2),
    and every window equals a direct loop over its samples."""
    from mbsrail.analyses.criteria import band_pass, sliding_rms

    fs, V, A, f0 = 200.0, 50.0, 20e3, 4.0
    t = np.arange(0, 30, 1 / fs)
    x = A * np.sin(2 * np.pi * f0 * t + 0.3)
    s = V * t
    starts, r = sliding_rms(band_pass(x, fs, f0), s, 100.0, 10.0)
    assert starts.size == int((s[-1] - 100) // 10) + 1
    inner = (starts > 100) & (starts < s[-1] - 200)  # away from the filter's edge transients
    assert np.allclose(r[inner], A / math.sqrt(2), rtol=5e-3)
    raw_starts, raw = sliding_rms(x, s, 100.0, 10.0)
    for k in (0, 7, len(raw) - 1):
        m = (s >= raw_starts[k]) & (s < raw_starts[k] + 100.0)
        assert raw[k] == pytest.approx(math.sqrt(np.mean(x[m] ** 2)), rel=1e-12)


def test_limits_and_sum_y_sign():
    from mbsrail.analyses.criteria import bogie_acc_rms_limit, prudhomme_rms_limit_N, sum_y

    assert prudhomme_rms_limit_N(57634.0) == pytest.approx(24.21e3, rel=1e-3)  # DOMAIN.md 5.4: 24.2 kN
    assert bogie_acc_rms_limit(3200 + 2 * 1650) == pytest.approx((12 - 6.5 / 5) / 2)
    # the flange force acts on the wheelset as -Y_sigma (seed eq. 3.3a): F_y = Y1 + Y2 - Y_sigma
    ch = {"wheelset1/wheel1/Y": np.array([1.0]), "wheelset1/wheel2/Y": np.array([2.0]),
          "wheelset1/Y_sigma": np.array([10.0])}
    assert sum_y(ch, 1)[0] == -7.0


def test_run_reports_the_criteria(ref_scene):
    """Below the linear critical speed the run stays below the limits; in flange-limited hunting
    at 300 km/h it exceeds them and says where."""
    ok = mbsrail.simulate(mbsrail.load_scene(ref_scene, {"simulation.duration": 10.0}))
    inst = ok.summary.to_dict()["instability"]
    assert inst["evaluated"] and inst["stable"] and "below" in inst["message"]
    hunt = mbsrail.simulate(mbsrail.load_scene(ref_scene, {"simulation.duration": 10.0, "track.speed_kmh": 300.0}))
    d = hunt.summary.to_dict()
    assert d["instability"]["unstable_from_m"] is not None
    assert any("unstable from x =" in w for w in d["warnings"])


# --------------------------------------------------------------------------------------------
# simulated free response and non-linear critical speed (slow)


def _decay_rate(t, y, f0, t0, t1):
    """Growth rate from a linear fit of ln|peaks| of the band-passed signal (log decrement); the
    measurement's own filter (scipy's filtfilt, whose initial conditions suit a decaying transient),
    independent of the code under test."""
    from scipy.signal import butter, find_peaks, sosfiltfilt

    fs = 1 / (t[1] - t[0])
    b = sosfiltfilt(butter(4, [max(0.1, f0 - 1.5), f0 + 1.5], btype="bandpass", fs=fs, output="sos"), y)
    m = (t >= t0) & (t <= t1)
    pk, _ = find_peaks(np.abs(b[m]))
    return float(np.polyfit(t[m][pk], np.log(np.abs(b[m][pk])), 1)[0])


@pytest.mark.slow
@pytest.mark.parametrize("v", [235.0, 248.0, 262.0])
def test_least_damped_eigenvalue_equals_free_response_decay(ref_scene, v):
    """Kick the vehicle along the least damped bogie (hunting) mode's shape (0.1 mm), ideal track;
    the decay (or growth) rate of y - zeta from its peaks equals Re(lambda) within 2 %. Kalker's linear creep:
    with Polach's law the right-hand side is not differentiable at zero creepage (the weighting
    C_ii of eq. 3.15 depends on the creepage direction), so no Jacobian describes its small
    oscillations (measured: at 258 km/h the Jacobian grows at +0.14/s, the simulation decays)."""
    from mbsrail.core.coordinates import DOF_NAMES

    sc = mbsrail.load_scene(ref_scene, {"contact.creep_law": "linear", "track.irregularity.spectrum": "none",
                                        "simulation.step": 0.0025, "simulation.duration": 10.0,
                                        "simulation.transient": 0.0, "track.speed_kmh": v})
    modes = mbsrail.linearize(sc).eigen()
    osc = np.flatnonzero(modes.frequency_hz > 2.0)  # the bogie modes (carbody modes are below 1.3 Hz)
    k = osc[np.argmin(modes.damping_ratio[osc])]
    lam = modes.eigenvalues[k]
    shape = modes.shapes[:, k].real
    shape = shape / np.max(np.abs(shape[9:])) * 1e-4  # 0.1 mm at the largest wheelset DOF
    run = mbsrail.simulate(mbsrail.load_scene(sc, {"simulation.initial": dict(zip(DOF_NAMES, map(float, shape)))}))
    assert run.ok and run.summary.to_dict()["max_flange_force_N"] == 0.0
    rate = _decay_rate(run.t, run["wheelset1/y_rel"], lam.imag / (2 * np.pi), 2.0, 9.0)
    assert rate == pytest.approx(lam.real, rel=0.02, abs=0.003)


@pytest.mark.slow
def test_ramp_down_converges_and_matches_the_fold(ref_scene):
    """Halving the ramp rate changes the ramp-down speed by < 1 %; it agrees with the fold of the
    downward continuation within 2 %."""
    from mbsrail.scene.schema import scene_dict
    from mbsrail.stability.nonlinear import analyse, ideal_track, ramp_down, sweep

    r1 = ramp_down(ref_scene, 300.0, 220.0, 0.5)
    r2 = ramp_down(ref_scene, 300.0, 220.0, 0.25)
    assert r1["critical_speed_kmh"] and r2["critical_speed_kmh"]
    assert abs(r1["critical_speed_kmh"] - r2["critical_speed_kmh"]) < 0.01 * r2["critical_speed_kmh"]
    data = scene_dict(ideal_track(ref_scene))
    speeds = list(np.arange(270.0, 249.0, -2.0))
    down = sweep(data, speeds, {f"wheelset{j}/y": 0.003 for j in range(1, 5)}, True)
    res = analyse(down, [], None, 200.0)
    assert res["fold_speed_kmh"] == pytest.approx(r2["critical_speed_kmh"], rel=0.02)


@pytest.mark.slow
def test_hopf_point_of_the_upward_sweep_matches_the_linear_critical_speed(ref_scene):
    """Kalker's linear creep (differentiable, see above): the upward sweep's growth-rate zero
    crossing is within 1 % of the linear critical speed."""
    from mbsrail.scene.schema import scene_dict
    from mbsrail.stability.nonlinear import analyse, ideal_track, steady_state

    sc = mbsrail.load_scene(ref_scene, {"contact.creep_law": "linear"})
    vc = critical_speed(SpeedFamily(sc))["critical_speed_kmh"]
    data = scene_dict(ideal_track(sc))
    up = [steady_state(data, v, {f"wheelset{j}/y": 5e-4 for j in range(1, 5)}) for v in (vc - 6, vc - 2, vc + 2, vc + 6)]
    res = analyse(up, up, vc, 200.0)
    assert res["hopf_speed_kmh"] == pytest.approx(vc, rel=0.01)


def test_band_pass_is_the_zero_phase_butterworth_of_scipy():
    """criteria.band_pass (numpy FFT, no scipy.signal import in a run) against scipy's
    sosfiltfilt of the same 4th-order Butterworth: equal away from the ends (the padding differs)."""
    from scipy.signal import butter, sosfiltfilt

    from mbsrail.analyses.criteria import band_pass

    rng = np.random.default_rng(3)
    fs, n = 200.0, 12000
    x = rng.standard_normal(n)
    for f0 in (3.0, 4.6, 7.5):
        ref = sosfiltfilt(butter(4, [f0 - 2.0, f0 + 2.0], btype="bandpass", fs=fs, output="sos"), x)
        y = band_pass(x, fs, f0)
        inner = slice(1000, n - 1000)
        assert np.sqrt(np.mean((y - ref)[inner] ** 2)) <= 1e-5 * np.sqrt(np.mean(ref[inner] ** 2)), f0
