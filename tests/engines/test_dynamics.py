"""Vehicle dynamics of the reference engine: kinematic wavelength, equilibrium, mirror symmetry,
normal-force balance, stability, step convergence and reproducibility.

References: Klingel's formula (DOMAIN.md sec. 6.1) and its kinematic limit of seed eq. 3.9,
derived below; seed eqs 3.3-3.6 (with E8) evaluated from the engine's outputs; the linear
critical speed and least-damped mode of DOMAIN.md sec. 6.3. Runs are a few seconds long.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from mbsrail.analyses.metrics import statistics
from mbsrail.core.channels import floor_channels, floor_from_sensor, floor_terms
from mbsrail.core.coordinates import DOF_NAMES, SEED_LAYOUT, TWO_AXLE_LAYOUT
from mbsrail.engines import reference
from mbsrail.model import build_model
from mbsrail.physics import track
from mbsrail.physics.polach import polach_creep
from mbsrail.physics.wheelrail import wheelset_loads
from mbsrail.scene.schema import Scene, load_scene

R0, E0, GAMMA0, RHO_W, RHO_R = 0.4598, 0.754, 0.0495, 0.5, 0.3
GAMMA_E = 0.1237
Q0 = (34000 + 2 * 3200 + 4 * 1650) * 9.81 / 8
NQ = len(DOF_NAMES)


# ------------------------------------------------------------------------------------------
# 2. free wheelset: kinematic (Klingel) wavelength


def free_wheelset_wavelength(model, V: float, y0: float = 1e-3, periods: float = 4.2) -> float:
    """Integrate one free wheelset (y, alpha, omega; no suspension: f_other = 0, phi_b = 0,
    straight track) under the shared contact function, and return the wavelength [m] from the
    mean spacing of the zero crossings of y."""
    c, v = model.contact, Scene().vehicle  # the default vehicle: the callers override contact and track only

    def f(t, s):
        y, yd, a, ad, w = s
        r = wheelset_loads(y, yd, a, ad, w, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, V, c)
        return [yd, r[0] / v.m_w, ad, r[1] / v.J_zw, r[2] / v.J_yw]

    def crossing(t, s):
        return s[0]

    T = periods * 2 * math.pi * math.sqrt(R0 * E0 / c.gamma_e) / V
    sol = solve_ivp(f, (0.0, T), [y0, 0.0, 0.0, 0.0, 0.0], method="Radau", rtol=1e-9, atol=1e-13,
                    events=crossing)
    assert sol.success
    tz = sol.t_events[0]
    assert tz.size >= 7
    assert np.max(np.abs(sol.y[0])) < 1.5 * y0  # stays in the linear range
    return float(2 * np.mean(np.diff(tz)) * V)


def klingel(r0, e0, gamma_e):
    return 2 * math.pi * math.sqrt(r0 * e0 / gamma_e)


LINEAR_LOW_SPEED = {"contact.creep_law": "linear", "track.irregularity.spectrum": "none", "track.speed_kmh": 10.8}


def test_free_wheelset_kinematic_wavelength(make_model):
    """Kinematic limit of seed eq. 3.9 (creep forces >> inertia at low speed, so nu -> 0):
    nu_y = 0 gives (1 + lambda) y' = alpha, and nu_x1 = nu_x2 = 0 gives omega = 0 and
    e0 alpha' = -gamma_e y / r0, hence y'' = -gamma_e y / (r0 e0 (1 + lambda)) and
    L = 2 pi sqrt(r0 e0 (1 + lambda) / gamma_e), lambda = r0 gamma0 / (e0 - r0 gamma0)
    (the roll of the wheelset moves the contact point laterally by r0 phi_w')."""
    lam = R0 * GAMMA0 / (E0 - R0 * GAMMA0)
    expect = klingel(R0, E0, GAMMA_E) * math.sqrt(1 + lam)
    assert expect == pytest.approx(10.681, abs=1e-3)
    measured = free_wheelset_wavelength(make_model(LINEAR_LOW_SPEED), V=3.0)
    assert measured == pytest.approx(expect, rel=0.01)
    assert measured == pytest.approx(expect, rel=1e-3)  # the margin actually found: 1e-5


def test_free_wheelset_klingel_without_roll_coupling(make_model):
    """With gamma0 = 0 (conicity gamma_e kept) lambda = 0 and the wavelength is Klingel's."""
    model = make_model({**LINEAR_LOW_SPEED, "contact.gamma_0": 0.0})
    assert model.contact.lam == 0.0
    measured = free_wheelset_wavelength(model, V=3.0)
    assert measured == pytest.approx(klingel(R0, E0, GAMMA_E), rel=0.01)


# ------------------------------------------------------------------------------------------
# 4. no irregularity, no response


def test_no_irregularity_no_response(run):
    res = run({"track.irregularity.spectrum": "none", "simulation.duration": 3.0, "simulation.transient": 1.0})
    ch = res.channels
    for name in list(DOF_NAMES) + [f"wheelset{j}/omega" for j in range(1, 5)]:
        assert np.max(np.abs(ch[name])) <= 1e-12, name
    for name, x in ch.items():
        assert np.all(np.isfinite(x)), name
        if name.endswith("/s"):  # the wheelset's arc length grows with the distance run
            assert np.all(np.diff(x) > 0), name
            continue
        assert np.max(np.abs(x - x[0])) <= 1e-12 * max(1.0, abs(x[0])), name
    for j in range(1, 5):
        w = f"wheelset{j}"
        assert np.max(np.abs(ch[f"{w}/wheel1/Q"] - ch[f"{w}/wheel2/Q"])) <= 1e-9
        assert np.max(np.abs(ch[f"{w}/wheel1/Y"] + ch[f"{w}/wheel2/Y"])) <= 1e-9
        assert ch[f"{w}/wheel1/Q"][0] == pytest.approx(Q0, rel=1e-3)


# ------------------------------------------------------------------------------------------
# 5. mirrored track, mirrored response


def _mirror_counterpart(name: str) -> tuple[str, float]:
    """(channel of the unmirrored run, sign) that a mirrored run's channel must equal."""
    parts = name.split("/")
    quantity = parts[-1]
    if "wheel1" in parts or "wheel2" in parts:
        other = name.replace("wheel1", "#").replace("wheel2", "wheel1").replace("#", "wheel2")
        return other, (-1.0 if quantity in ("Y", "Y_Q") else 1.0)  # X, Q, N, |flange| swap only
    if quantity in ("omega", "iterations", "not_converged", "s"):  # even under mirroring (s: the arc length)
        return name, 1.0
    return name, -1.0  # y, phi, alpha, a_y, zeta, y_rel, Y_sigma


def test_mirrored_irregularity_mirrors_response(run, short_run):
    mirrored = run({"simulation.duration": 3.0, "simulation.transient": 1.0, "track.irregularity.scale": -1.0})
    a, b = short_run.channels, mirrored.channels
    assert set(a) == set(b)
    assert np.max(np.abs(a["wheelset1/y"])) > 1e-3  # a real response to mirror
    for name in a:
        other, sign = _mirror_counterpart(name)
        scale = np.nanmax(np.abs(a[other]))
        np.testing.assert_allclose(b[name], sign * a[other], rtol=0, atol=1e-10 * scale + 1e-300,
                                   err_msg=name)


# ------------------------------------------------------------------------------------------
# 8. normal forces: eq. 3.4 and eq. 3.5 (with E8) from the outputs


@pytest.mark.parametrize("tol", [1e-9, 1e-12])
def test_normal_forces_sum_to_2q0(run, tol):
    res = run({"simulation.duration": 3.0, "simulation.transient": 1.0, "contact.normal_force_tol": tol})
    assert Q0 == pytest.approx(57634, abs=0.5)
    for j in range(1, 5):
        w = f"wheelset{j}"
        Q1, Q2 = res.channels[f"{w}/wheel1/Q"], res.channels[f"{w}/wheel2/Q"]
        assert np.max(np.abs(Q1 - Q2)) > 1e3  # load transfer does happen
        assert np.max(np.abs(Q1 + Q2 - 2 * Q0)) <= 2 * tol * Q0 + 1e-9, w


def test_contact_balance_equations(make_scene, rng):
    """At random states on the irregular track: the engine's accelerations and loads satisfy
    seed eq. 3.3 (lateral, yaw with the gyroscopic term, spin), eq. 3.4, eq. 3.5 with E8
    (r0 (Y1 + Y2 - Y_sigma)) and the small-angle eq. 3.6, with geometry from DOMAIN sec. 7.
    For eq. 3.6 the creep forces are rebuilt here from the state: creepages from seed eqs 3.7,
    3.9, 3.12, 3.13 written out below, the engine's normal forces N and Hertz semi-axes
    a, b = (ca, cb) N^(1/3), and the creep law ``polach_creep`` (checked against Kalker in
    test_contact), so a wrong creepage, contact angle or resolution of T_y shows up."""
    scene = make_scene({"simulation.duration": 2.0, "simulation.transient": 0.5, "contact.normal_force_tol": 1e-12})
    model = build_model(scene)
    v, V = scene.vehicle, model.V
    irr = scene.track.irregularity
    h = track.harmonics(track.A_LOW, irr.wavelength_min, irr.wavelength_max, irr.harmonics, irr.seed)
    den = E0 - R0 * GAMMA0
    eps_r = (E0 + RHO_W * GAMMA0) / ((RHO_W - RHO_R) * den)  # 5.325 rad/m
    sig = GAMMA0 / den  # roll per lateral displacement, 0.0677
    assert eps_r == pytest.approx(5.325, abs=1e-3) and sig == pytest.approx(0.0677, abs=1e-4)
    eps_w = (E0 + RHO_R * GAMMA0) / ((RHO_W - RHO_R) * den)  # eq. 3.13, 5.257 rad/m
    lam = R0 * GAMMA0 / den  # eq. 3.9, 0.0311
    assert eps_w == pytest.approx(5.257, abs=1e-3) and lam == pytest.approx(0.0311, abs=1e-4)
    # the material, Hertz and Kalker constants of the creep law are the model's (verified in
    # test_contact against DOMAIN secs 2-3); K_S per E7 from a/b = ca/cb
    cc = model.contact
    assert cc.gamma_e == GAMMA_E and cc.spin == 1.0 and cc.linear == 0.0
    K_S = 1.0 + 6.3 * (1.0 - math.exp(-cc.ca / cc.cb))
    offsets = (0.0, 2 * v.a_b, 2 * v.a_c, 2 * v.a_c + 2 * v.a_b)
    flange_states = 0
    for trial in range(20):
        t = rng.uniform(0.6, 1.9)
        x = np.zeros(2 * NQ + 4)
        x[:NQ] = rng.normal(0, 1, NQ) * np.where(np.arange(NQ) % 2 == 0, 2e-3, 1e-3)
        x[NQ:2 * NQ] = rng.normal(0, 0.03, NQ)
        x[2 * NQ:] = rng.normal(0, 0.02, 4)
        if trial < 8:  # push one wheelset into flange contact (sigma/2 = 6 mm), both wheels loaded
            j0 = trial % 4
            z0 = track.alignment_at(V * t - offsets[j0], model.track.z0, model.track.z1, model.track.z2, model.track.dx)[0]
            x[9 + 2 * j0] = z0 + (0.0061 + 0.0001 * trial) * (1 if trial % 2 else -1)
        xd, loads, zeta = reference.evaluate(model, t, x)
        q, qd, qdd = x[:NQ], x[NQ:2 * NQ], xd[NQ:2 * NQ]
        f_susp = -(model.K @ q) - (model.C @ qd)
        non_ws = [i for i, n in enumerate(DOF_NAMES) if not n.startswith("wheelset")]
        np.testing.assert_allclose(model.mass[non_ws] * qdd[non_ws], f_susp[non_ws], rtol=1e-12,
                                   atol=1e-9 * np.abs(f_susp).max())
        for j in range(4):
            F_y, M_z, M_spin, X1, X2, Y1, Y2, Q1, Q2, N1, N2, Y_s, *_ = loads[j]
            iy, ia, ipb = 9 + 2 * j, 10 + 2 * j, 4 + 3 * (j // 2)
            # the alignment under the wheelset: the lookup (verified in test_track) against eq. 2.1
            xj = V * t - offsets[j]
            z, dz, ddz = track.alignment_at(xj, model.track.z0, model.track.z1, model.track.z2, model.track.dx)
            assert zeta[j] == z
            assert z == pytest.approx(track_cosines(h, xj)[0][0], abs=1e-7)
            zd = V * dz
            u, ud = q[iy] - z, qd[iy] - zd
            # eq. 3.3 (lateral, yaw with the gyroscopic moment J_yw (V/r0) phi_w', spin)
            lat = f_susp[iy] + Y1 + Y2 - Y_s
            tol = 1e-12 * (abs(f_susp[iy]) + abs(Y1) + abs(Y2) + abs(Y_s)) + 1e-9
            assert v.m_w * qdd[iy] == pytest.approx(lat, rel=0, abs=100 * tol)
            gyro = v.J_yw * V / R0 * sig * ud
            yaw = f_susp[ia] - E0 * (X1 - X2) - gyro
            tol = 1e-12 * (abs(f_susp[ia]) + E0 * (abs(X1) + abs(X2)) + abs(gyro)) + 1e-9
            assert v.J_zw * qdd[ia] == pytest.approx(yaw, rel=0, abs=100 * tol)
            assert v.J_yw * xd[2 * NQ + j] == pytest.approx(-R0 * (X1 + X2), rel=1e-12, abs=1e-9)
            # eq. 2.5
            excess = abs(u) - 0.006
            assert Y_s == pytest.approx(math.copysign(1e8 * excess, u) if excess > 0 else 0.0, abs=1e-6)
            assert N1 > 0 and N2 > 0, (trial, j, N1, N2, Y_s)  # lifted wheel: see test_vertical_balance_with_wheel_lift
            flange_states += Y_s != 0
            # eq. 3.4
            assert Q1 + Q2 == pytest.approx(2 * Q0, rel=0, abs=2e-12 * Q0 + 1e-9)
            # eq. 3.5 with E8; phi_w = sig (y - zeta), zeta'' = V^2 d2zeta/dx2
            phidd = sig * (qdd[iy] - V * V * ddz)
            lhs = (v.J_xw * phidd - v.J_yw * V / R0 * qd[ia]
                   - 2 * v.b_b**2 * (v.c_zb * qd[ipb] + v.k_zb * q[ipb]))
            rhs = R0 * (Y1 + Y2 - Y_s) + E0 * (Q1 - Q2)
            assert lhs == pytest.approx(rhs, rel=1e-6, abs=1e-6 * Q0)
            # eq. 3.6, small angles: X = T_x, Y = T_y -+ N gamma_r, Q = N +- T_y gamma_r, with
            # T_x, T_y from creepages computed here (upper sign: wheel 1, +y side)
            omega = x[2 * NQ + j]
            alpha, alphad = q[ia], qd[ia]
            for k, (Xk, Yk, Qk, Nk) in enumerate(((X1, Y1, Q1, N1), (X2, Y2, Q2, N2))):
                s = 1.0 if k == 0 else -1.0
                g_r = GAMMA0 + s * eps_r * u  # eq. 3.7
                g_w = GAMMA0 + s * eps_w * u  # eq. 3.13
                nu_x = -s * u * GAMMA_E / R0 - omega * R0 / V - s * E0 * alphad / V  # eq. 3.9
                nu_y = ((1 + lam) * qd[iy] - lam * zd) / V - alpha  # eq. 3.9
                nu_s = alphad / V - s * (1 / R0 + omega / V) * g_w  # eq. 3.12
                n3 = np.cbrt(Nk)
                T_x, T_y = polach_creep(nu_x, nu_y, nu_s, Nk, cc.ca * n3, cc.cb * n3, cc.mu, cc.G,
                                        cc.C11, cc.C22, cc.C23, K_S)
                scale = 1e-9 * (abs(T_y) + Nk * abs(g_r)) + 1e-6
                assert Xk == pytest.approx(T_x, rel=1e-9, abs=1e-6), (trial, j, k)
                assert Yk == pytest.approx(T_y - s * Nk * g_r, rel=0, abs=scale), (trial, j, k)
                assert Qk == pytest.approx(Nk + s * T_y * g_r, rel=1e-12, abs=1e-6), (trial, j, k)
    assert flange_states >= 5  # the E8 flange term was exercised


def test_vertical_balance_with_wheel_lift(make_model):
    c = make_model({"track.irregularity.spectrum": "none", "contact.normal_force_tol": 1e-12}).contact
    V = 200 / 3.6
    # a wheelset 3.3 mm into flange contact on the -y side (flange force 330 kN), moving outwards
    r = wheelset_loads(-0.0093, -0.05, 0.002, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, V, c)
    Q1, Q2, N1, N2 = r[7], r[8], r[9], r[10]
    assert min(N1, N2) == 0.0  # the flange side carries everything, the other wheel lifted
    assert Q1 + Q2 == pytest.approx(2 * Q0, rel=1e-6)


def track_cosines(h, x):
    """(zeta, dzeta/dx, d2zeta/dx2) of eq. 2.1 at x >= 0, summed directly."""
    arg = h.omega * x + h.phase
    return (np.array([h.amplitude @ np.cos(arg)]), np.array([-(h.amplitude * h.omega) @ np.sin(arg)]),
            np.array([-(h.amplitude * h.omega**2) @ np.cos(arg)]))


# ------------------------------------------------------------------------------------------
# 6. stability: decay below the critical speed, limit cycle above


def _hunting_run(run, speed_kmh):
    res = run({"track.speed_kmh": speed_kmh, "track.irregularity.spectrum": "none",
               "simulation.duration": 5.0, "simulation.transient": 1.0,
               "simulation.initial": {"wheelset1/y": 0.003}})
    y = res.channels["wheelset1/y"]
    return [float(np.max(np.abs(y[(res.t >= k) & (res.t < k + 1)]))) for k in range(5)], res


def test_decays_below_critical_speed(run):
    amp, _ = _hunting_run(run, 230.0)
    assert amp[0] == pytest.approx(0.003, rel=1e-6)
    assert amp[-1] < 0.01 * amp[0]
    assert all(b < a for a, b in zip(amp, amp[1:]))


def test_limit_cycle_above_critical_speed(run, make_model):
    """300 km/h: a 3 mm disturbance grows into a flange-contact limit cycle. Its frequency is
    compared with the unstable (hunting) eigenvalue of the centred-state Jacobian at the same
    speed, an independent linear computation. Measured: limit cycle 5.174 Hz, eigenvalue
    4.938 Hz (+4.8 %). They are not expected to coincide: at about 7 mm amplitude the cycle
    runs into the flange (k_yr = 100 MN/m beyond 6 mm) and into creep saturation, and the
    linearisation sees neither (at 270 km/h, 3.7 mm and no flange contact, the two agree within
    0.4 %). Hence 10 %, about twice the measured gap; the old 3-6 Hz window was +-33 %. The
    kinematic bogie frequency V / lambda_b = 4.02 Hz (DOMAIN 6.1) is 22 % lower, too far off
    to serve as a reference."""
    amp, res = _hunting_run(run, 300.0)
    assert res.channels["wheelset1/y"][0] == 0.003
    assert amp[-1] > 2 * 0.003  # grew from 3 mm ...
    assert amp[-1] > 0.006  # ... into flange contact (sigma/2 = 6 mm) ...
    assert amp[-1] == pytest.approx(amp[-2], rel=0.02)  # ... and settled on a limit cycle
    assert np.max(np.abs(res.channels["wheelset1/Y_sigma"][res.t > 3])) > 0
    # frequency from the linearly interpolated zero crossings of the settled cycle (t >= 3 s)
    m = res.t >= 3.0
    t, y = res.t[m], res.channels["wheelset1/y"][m]
    i = np.flatnonzero(np.sign(y[:-1]) != np.sign(y[1:]))
    tz = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])
    assert tz.size >= 15
    f = 1.0 / (2 * np.mean(np.diff(tz)))
    lam, _ = _hunting_eigenvalue(make_model, 300.0)
    assert lam.real > 0  # the linear mode is unstable at this speed
    assert f == pytest.approx(abs(lam.imag) / (2 * np.pi), rel=0.10)


def _hunting_eigenvalue(make_model, speed_kmh, law="polach"):
    model = make_model({"track.speed_kmh": speed_kmh, "track.irregularity.spectrum": "none",
                        "contact.creep_law": law, "simulation.duration": 2.0, "simulation.transient": 0.5})
    ev = np.linalg.eigvals(reference.jacobian(model))
    osc = ev[np.abs(ev.imag) > 2 * np.pi * 1.5]  # leave out the slow body modes
    return osc[np.argmax(osc.real)], osc


def test_linearised_stability_agrees_with_time_domain(make_model):
    """Far from the critical speed the centred-state Jacobian agrees with the runs above. (Near
    it, it does not for Polach: eq. 3.15's C_ii depends on the direction of (nu_x, nu_y) only,
    so the creep law is not differentiable at the centred state; the Jacobian's single-DOF
    perturbations see Kalker-like slopes, giving 255 km/h, while 3 mm and 10 um disturbances
    still decay at 262 km/h in the time domain.)"""
    below, _ = _hunting_eigenvalue(make_model, 230.0)
    above, _ = _hunting_eigenvalue(make_model, 300.0)
    assert below.real < 0 < above.real


def test_linear_creep_growth_rate_matches_jacobian(run, make_model):
    """Linear creep at 270 km/h (linearly unstable): a 10 um disturbance grows at the real part
    of the hunting eigenvalue and oscillates at its frequency (two independent methods)."""
    over = {"track.speed_kmh": 270.0, "track.irregularity.spectrum": "none", "contact.creep_law": "linear",
            "simulation.duration": 8.0, "simulation.transient": 1.0, "simulation.initial": {"wheelset1/y": 1e-5}}
    lam, _ = _hunting_eigenvalue(make_model, 270.0, "linear")
    res = run(over)
    m = res.t >= 3.0
    y, t = res.channels["wheelset1/y"][m], res.t[m]
    assert np.max(np.abs(y)) < 0.006  # still linear: no flange contact
    pk = np.flatnonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:])) + 1
    growth = np.polyfit(t[pk], np.log(y[pk]), 1)[0]
    freq = 1.0 / np.mean(np.diff(t[pk]))
    assert growth == pytest.approx(lam.real, rel=0.05)
    assert freq == pytest.approx(abs(lam.imag) / (2 * np.pi), rel=0.01)


def test_linear_critical_speed_domain(make_model):
    """DOMAIN sec. 6.3 (linear model, Kalker creep): least-damped bogie mode 3.95 Hz with
    zeta = 0.11 at 200 km/h; linear critical speed about 254 km/h."""
    _, osc = _hunting_eigenvalue(make_model, 200.0, "linear")
    zeta = -osc.real / np.abs(osc)
    i = int(np.argmin(zeta))
    assert abs(osc[i].imag) / (2 * np.pi) == pytest.approx(3.95, abs=0.03)
    assert zeta[i] == pytest.approx(0.11, abs=0.01)
    v_crit = brentq(lambda s: _hunting_eigenvalue(make_model, s, "linear")[0].real, 220.0, 290.0, xtol=0.1)
    assert v_crit == pytest.approx(254.0, rel=0.015)


# ------------------------------------------------------------------------------------------
# 10. step convergence and reproducibility

REF_YAML = Path(__file__).resolve().parents[2] / "scenes" / "ref.yaml"
REF_SHORT = {"simulation.duration": 8.0, "simulation.transient": 3.0}


def test_halving_the_step_changes_rms_little():
    """scenes/ref.yaml shortened to 8 s (3 s transient): its step and half of it."""
    scene = load_scene(REF_YAML, REF_SHORT)
    h = scene.simulation.step
    rms = []
    for step in (h, h / 2):
        res = reference.simulate(build_model(load_scene(REF_YAML, {**REF_SHORT, "simulation.step": step})))
        assert res.ok, res.message
        rms.append(statistics(res, 3.0)["rms_lateral_acceleration"])
    for p in ("centre", "front", "rear"):
        assert rms[0][p] > 0.01
        assert abs(rms[1][p] - rms[0][p]) < 0.005 * rms[1][p], p


def test_same_scene_same_seed_bit_identical(run, short_run):
    again = run({"simulation.duration": 3.0, "simulation.transient": 1.0})
    assert np.array_equal(again.t, short_run.t)
    for name, x in short_run.channels.items():
        assert np.array_equal(x, again.channels[name], equal_nan=True), name
    other = run({"simulation.duration": 3.0, "simulation.transient": 1.0, "track.irregularity.seed": 2})
    assert not np.array_equal(other.channels["carbody/y"], short_run.channels["carbody/y"])


def test_all_channels_present_and_finite(short_run):
    from mbsrail.core.channels import channel_names

    assert set(short_run.channels) == set(channel_names())
    for name, x in short_run.channels.items():
        assert x.shape == short_run.t.shape, name
        if not name.endswith("Y_Q"):
            assert np.all(np.isfinite(x)), name


@pytest.mark.parametrize("layout", ["seed", "two_axle"])
def test_floor_channels_are_the_seed_formula(layout, rng):
    """The floor channels every engine reports (core.channels.floor_channels, the frequency
    engine's rows through floor_terms): a_y = y'' + x_p alpha'' - h phi'' of the carbody
    (DOMAIN.md sec. 6.3), bit for bit as written out here, in any body table; an Exudyn
    acceleration sensor's samples [t, a_x, a_y, a_z] give a_y from their third column."""
    lay = SEED_LAYOUT if layout == "seed" else TWO_AXLE_LAYOUT
    qdd = rng.standard_normal((50, lay.n_dof))
    points, h = {"centre": 0.0, "front": 9.5, "rear": -9.5}, 1.21
    got = floor_channels(qdd, points, h, lay)
    assert list(got) == [f"floor/{p}/a_y" for p in points]
    for p, xp in points.items():
        oracle = qdd[:, lay.yc] + xp * qdd[:, lay.ac] - h * qdd[:, lay.pc]
        assert np.array_equal(got[f"floor/{p}/a_y"], oracle), p
        row = np.zeros(lay.n_dof)
        for i, c in floor_terms(xp, h, lay)["a_y"]:
            row[i] += c
        np.testing.assert_allclose(qdd @ row, oracle, rtol=0, atol=1e-12)
    samples = rng.standard_normal((7, 4))
    assert np.array_equal(floor_from_sensor("front", samples)["floor/front/a_y"], samples[:, 2])
