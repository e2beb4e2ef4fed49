"""Issue 8's verification gaps that need runs: floor accelerations from the DOF histories, the
summary's safety maxima against the written channels, and the normal force of the loaded wheel
after a wheel lift against eqs 3.4/3.6 solved here. Each quantity is recomputed independently of
the code that produced it (finite differences, the channels, a scalar root finder)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import brentq

from mbsrail.physics.polach import polach_creep
from mbsrail.physics.wheelrail import wheelset_loads

ROOT = Path(__file__).resolve().parents[2]
# seed sec. 4 geometry and DOMAIN sec. 7 / 8 (E3 not used: the default gamma_e is the stated one)
R0, E0, GAMMA0, RHO_W, RHO_R, GAMMA_E = 0.4598, 0.754, 0.0495, 0.5, 0.3, 0.1237
Q0 = (34000 + 2 * 3200 + 4 * 1650) * 9.81 / 8


# ------------------------------------------------------------------------------------------
# floor accelerations


def _second_derivative(x: np.ndarray, h: float) -> np.ndarray:
    """Fourth-order central difference (-x[-2] + 16x[-1] - 30x[0] + 16x[1] - x[2]) / 12h^2,
    interior points only (relative error (w h)^4/90: 2e-5 at 20 Hz and 1 kHz sampling)."""
    return (-x[:-4] + 16 * x[1:-3] - 30 * x[2:-2] + 16 * x[3:-1] - x[4:]) / (12 * h * h)


def test_floor_accelerations_from_dof_histories(run):
    """a_y = y_c'' + x_p alpha_c'' - h phi_c'' (DOMAIN sec. 6.3) at x_p = 0, +a_c (front), -a_c
    (rear), h = output.floor_height, with the second derivatives taken here by finite differences
    of the carbody's y, phi, alpha channels (1 kHz output, 2 s on the default irregular track)."""
    h_floor = -0.96
    res = run({"simulation.duration": 2.0, "simulation.transient": 0.5, "simulation.output_rate": 1000.0,
               "output.floor_height": h_floor})
    ch, t = res.channels, res.t
    dt = t[1] - t[0]
    assert dt == pytest.approx(1e-3, rel=1e-9)
    m = t[2:-2] >= 0.3  # after the first irregularity reaches the carbody
    ydd, pdd, add = (_second_derivative(ch[f"carbody/{q}"], dt)[m] for q in ("y", "phi", "alpha"))
    a_c = 9.5  # Table 1: 2 a_c = 19 m
    for point, x_p in (("centre", 0.0), ("front", a_c), ("rear", -a_c)):
        got = ch[f"floor/{point}/a_y"][2:-2][m]
        expect = ydd + x_p * add - h_floor * pdd
        scale = np.sqrt(np.mean(expect**2))
        assert scale > 1e-3
        err = np.sqrt(np.mean((got - expect) ** 2))
        assert err <= 1e-5 * scale, (point, err / scale)  # measured 4e-8 to 1.4e-7
        # each term matters: a sign error in the roll term (or, off centre, the yaw term) shows
        wrongs = [ydd + x_p * add + h_floor * pdd] + ([ydd - x_p * add - h_floor * pdd] if x_p else [])
        for wrong in wrongs:
            assert np.sqrt(np.mean((got - wrong) ** 2)) > 20 * err, point


# ------------------------------------------------------------------------------------------
# summary maxima against the channels of the run folder


@pytest.fixture(scope="module")
def hunting_run_folder(tmp_path_factory):
    """scenes/hunting.yaml (320 km/h, flange-limited hunting) shortened to 3 s, reference
    engine, written by the run command."""
    from mbsrail.run import main

    out = tmp_path_factory.mktemp("hunting") / "run"
    rc = main([str(ROOT / "scenes" / "hunting.yaml"), "--out", str(out), "--quiet",
               "--set", "simulation.duration=3.0", "--set", "simulation.transient=1.0",
               "--set", "simulation.engine=reference", "--set", "output.mcap=false", "--set", "output.figure=false"])
    assert rc == 0
    return out


def test_summary_maxima_match_the_channels(hunting_run_folder):
    """max |Y/Q|, the maximum flange force and the minimum wheel load of summary.json, recomputed
    from timeseries.parquet after the transient: Y/Q of wheel k = (Y_k minus the flange force on
    that wheel)/Q_k, the flange force Y_sigma acting on wheel 1 (+y side) when y_rel > sigma/2
    and on wheel 2 when y_rel < -sigma/2 (eq. 2.5)."""
    summary = json.loads((hunting_run_folder / "summary.json").read_text())
    df = pd.read_parquet(hunting_run_folder / "timeseries.parquet")
    t = df["t"].to_numpy() if "t" in df else df.index.to_numpy()
    after = t >= 1.0 - 1e-12
    yq, flange, q_min = [], [], []
    touched = 0
    for j in range(1, 5):
        w = f"wheelset{j}"
        y_rel = df[f"{w}/y_rel"].to_numpy()[after]
        y_sig = df[f"{w}/Y_sigma"].to_numpy()[after]
        beyond = np.abs(y_rel) > 0.006
        np.testing.assert_array_equal(y_sig != 0, beyond)  # eq. 2.5: only beyond the clearance
        touched += beyond.sum()
        for k, side in ((1, 1.0), (2, -1.0)):
            Y = df[f"{w}/wheel{k}/Y"].to_numpy()[after]
            Q = df[f"{w}/wheel{k}/Q"].to_numpy()[after]
            on_this = np.where(np.sign(y_rel) == side, y_sig, 0.0) * beyond
            flange.append(np.abs(on_this))
            loaded = Q > 0
            yq.append(np.abs((Y[loaded] - on_this[loaded]) / Q[loaded]))
            q_min.append(Q.min())
    assert touched > 10  # the run does reach the flange
    assert summary["max_abs_Y_Q"] == pytest.approx(float(np.max(np.concatenate(yq))), rel=1e-9)
    assert summary["max_flange_force_N"] == pytest.approx(float(np.max(np.concatenate(flange))), rel=1e-9)
    assert summary["max_flange_force_N"] > 1e4
    assert summary["min_wheel_load_N"] == pytest.approx(float(min(q_min)), rel=1e-9, abs=1e-6)
    assert summary["min_wheel_load_N"] < Q0


# ------------------------------------------------------------------------------------------
# normal force after a wheel lift


def test_loaded_wheel_normal_force_after_lift(make_model):
    """A wheelset 3.3 mm into flange contact on the -y side, moving outwards: wheel 1 lifts
    (N1 = 0, so T_1 = 0 and Q1 = 0 by eq. 3.6). The roll equation 3.5 no longer constrains a
    wheelset resting on one wheel; the vertical balance 3.4, Q1 + Q2 = 2 Q0, with the small-angle
    eq. 3.6 for wheel 2, Q2 = N2 - T_y2(N2) gamma_r2, then fixes N2. Solved here by brentq, with
    the creepages of eqs 3.7, 3.9, 3.12, 3.13 written out and a, b ~ N2^(1/3)."""
    model = make_model({"track.irregularity.spectrum": "none", "contact.normal_force_tol": 1e-12})
    c = model.contact
    V = 200 / 3.6
    y, yd, alpha = -0.0093, -0.05, 0.002
    r = wheelset_loads(y, yd, alpha, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, V, c)
    X1, X2, Y1, Y2, Q1, Q2, N1, N2, Y_s = r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11]
    assert N1 == 0.0 and X1 == 0.0 and Y1 == 0.0 and Q1 == 0.0
    den = E0 - R0 * GAMMA0
    eps_r = (E0 + RHO_W * GAMMA0) / ((RHO_W - RHO_R) * den)  # eq. 3.7
    eps_w = (E0 + RHO_R * GAMMA0) / ((RHO_W - RHO_R) * den)  # eq. 3.13
    lam = R0 * GAMMA0 / den  # eq. 3.9
    u = y  # zeta = 0
    g_r2 = GAMMA0 - eps_r * u
    g_w2 = GAMMA0 - eps_w * u
    nu_x2 = u * GAMMA_E / R0  # eq. 3.9, lower sign, omega = alpha' = 0
    nu_y = (1 + lam) * yd / V - alpha
    nu_s2 = (1 / R0) * g_w2  # eq. 3.12, lower sign
    K_S = 1 + 6.3 * (1 - math.exp(-c.ca / c.cb))  # E7

    def creep(N):
        n3 = N ** (1 / 3)
        return polach_creep(nu_x2, nu_y, nu_s2, N, c.ca * n3, c.cb * n3, c.mu, c.G, c.C11, c.C22, c.C23, K_S)

    N2_expect = brentq(lambda N: N - creep(N)[1] * g_r2 - 2 * Q0, Q0, 4 * Q0, xtol=1e-9, rtol=1e-14)
    assert N2 == pytest.approx(N2_expect, rel=1e-9)
    assert Q2 == pytest.approx(2 * Q0, rel=1e-9)
    T_x2, T_y2 = creep(N2_expect)
    assert X2 == pytest.approx(T_x2, rel=1e-8)
    assert Y2 == pytest.approx(T_y2 + N2_expect * g_r2, rel=1e-8)  # eq. 3.6, wheel 2
    assert Y_s == pytest.approx(-1e8 * (abs(u) - 0.006), rel=1e-9)  # eq. 2.5
    assert abs(N2_expect - 2 * Q0) > 1e-3 * Q0  # the creep force on the contact angle does carry load
