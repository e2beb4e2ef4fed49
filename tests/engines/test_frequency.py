"""The frequency-domain engine (issue 11): quadrature, band, delays, equivalent gains, bad input,
the run folder, studies and the time-domain agreement (slow)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from _pulse import pulse_file, pulse_spectrum

import mbsrail
from mbsrail.engines import _linearised as fl
from mbsrail.engines import frequency as fr
from mbsrail.engines._equivalent import deadzone_gain, gaussian_gain, polach_gains
from mbsrail.model import build_model
from mbsrail.physics.track import A_HIGH, A_LOW, band_variance

ROOT = Path(__file__).resolve().parents[2]
REF = ROOT / "scenes" / "ref.yaml"
LINEAR = {"contact.creep_law": "linear", "contact.sigma": 1.0}  # the tangent model is then exact


def scene(**ov):
    return mbsrail.load_scene(REF, {"simulation.engine": "frequency", **{k.replace("__", "."): v for k, v in ov.items()}})


def respond(sc, level=1):
    return fr.respond(build_model(sc, alignment=False), level=level)


# ------------------------------------------------------------------------------------------
# the linearisation and the quadrature


def test_jacobian_is_the_reference_engines_linearisation():
    sc = scene()
    lin = mbsrail.linearize(sc, engine="reference")
    J, _, _ = fl.jacobians(build_model(sc, alignment=False))
    A, E = fl.input_matrices_of(J)
    assert np.allclose(A, lin.A, rtol=0, atol=1e-9 * np.abs(lin.A).max())
    for k in range(3):
        assert np.allclose(E[k], lin.E[k], rtol=0, atol=1e-9 * max(np.abs(lin.E[k]).max(), 1.0))


def test_linearize_through_the_frequency_engine_delegates_to_the_reference_engine():
    lin = mbsrail.linearize(scene())
    ref = mbsrail.linearize(scene(), engine="reference")
    assert lin.engine == "frequency" and np.array_equal(lin.A, ref.A) and lin.E is not None


def test_modal_and_direct_solve_give_the_same_transfer_functions():
    sc = scene()
    m = build_model(sc, alignment=False)
    J, LJ, NJ = fl.jacobians(m)
    A, E = fl.input_matrices_of(J)
    out = fl.output_matrices(m, LJ, NJ)
    w = np.linspace(*fl.band_omega(m), 57)
    H1 = fl.responses(A, E, out, w, m.offsets, m.V)
    H2 = fl.responses(A, E, out, w, m.offsets, m.V, modal=False)
    scale = np.abs(H2).max(axis=0)
    ok = scale > 0
    assert np.max(np.abs(H1 - H2)[:, ok] / scale[ok]) < 1e-9


@pytest.mark.parametrize("method", ["tangent", "statistical"])
@pytest.mark.parametrize("speed", [60, 120, 200])
def test_doubling_the_grid_changes_no_rms_by_more_than_0_1_percent(speed, method):
    sc = scene(track__speed_kmh=speed, simulation__linearisation=method)
    r1, r2 = respond(sc, 1), respond(sc, 2)
    worst = max(abs(r1.rms[k] / r2.rms[k] - 1) for k in r2.rms if r2.rms[k] > 1e-12)
    assert worst < 1e-3, worst


@pytest.mark.parametrize("spec,A,scale", [("ore_b176_low", A_LOW, 1.0), ("ore_b176_high", A_HIGH, 1.0),
                                          ("custom", 3.3e-7, -1.7)])
def test_the_alignments_variance_is_the_psd_integral(spec, A, scale):
    ov = {"track.irregularity.spectrum": spec, "track.irregularity.scale": scale,
          "track.irregularity.wavelength_min": 2.0, "track.irregularity.wavelength_max": 80.0}
    if spec == "custom":
        ov["track.irregularity.A"] = A
    sc = mbsrail.load_scene(scene(), ov)
    r = respond(sc)
    exact = scale**2 * band_variance(A, 2.0, 80.0)  # closed form (partial fractions)
    for j in range(1, 5):
        assert r.rms[f"wheelset{j}/zeta"] ** 2 == pytest.approx(exact, rel=1e-6)
    # its PSD per Hz is the wavenumber PSD mapped by Omega = 2 pi f / V
    f = r.f[len(r.f) // 2]
    from mbsrail.physics.track import ore_b176_psd

    V = sc.speed
    assert np.interp(f, r.f, r.psd["wheelset1/zeta"]) == pytest.approx(
        scale**2 * ore_b176_psd(2 * np.pi * f / V, A) * 2 * np.pi / V, rel=1e-9)


def test_a_single_wheelset_transfer_function_matches_the_nonlinear_engines_impulse_response(tmp_path):
    """Delays: a smooth 10-micrometre pulse in a measured alignment file, run by the (non-linear)
    reference engine with linear creep; |FT(y_3)| / |FT(pulse)| against |H| of wheelset 3."""
    V_kmh, T = 200.0, 50.0
    V = V_kmh / 3.6
    f_csv = pulse_file(tmp_path / "pulse.csv", V, T)
    td = mbsrail.load_scene(REF, {**LINEAR, "simulation.engine": "reference", "track.speed_kmh": V_kmh,
                                  "track.irregularity.file": str(f_csv), "simulation.duration": T,
                                  "simulation.transient": 1.0, "simulation.output_rate": 1000.0,
                                  "simulation.step": 0.001, "output.mcap": False})
    run = mbsrail.simulate(td)
    assert run.ok, run.message
    t, y = run.t, run["wheelset3/y"]
    f = np.linspace(0.5, 20.0, 80)
    w = 2 * np.pi * f
    dt = t[1] - t[0]
    Y = np.exp(-1j * np.outer(w, t)) @ y * dt
    Z = pulse_spectrum(w, V)  # |FT| of zeta(V t) at wheelset 1
    m = build_model(scene(track__speed_kmh=V_kmh, **{k.replace(".", "__"): v for k, v in LINEAR.items()}),
                    alignment=False)
    J, LJ, NJ = fl.jacobians(m)
    A, E = fl.input_matrices_of(J)
    out = fl.output_matrices(m, LJ, NJ)
    H = fl.responses(A, E, out, w, m.offsets, m.V)[:, out.index("wheelset3/y")]
    err = np.abs(np.abs(Y) / Z / np.abs(H) - 1)
    assert err.max() < 0.01, (f[np.argmax(err)], err.max())


# ------------------------------------------------------------------------------------------
# equivalent gains against Monte Carlo


@pytest.mark.parametrize("ratio", [0.3, 1.0, 3.0])
def test_dead_zone_gain_matches_monte_carlo(ratio):
    rng = np.random.default_rng(7)
    k, d = 1e8, 6e-3
    sigma = ratio * d
    u = rng.normal(0.0, sigma, 2_000_000)
    F = np.sign(u) * k * np.maximum(np.abs(u) - d, 0.0)
    mc_slope = k * np.mean(np.abs(u) > d)  # E[F'(u)]
    mc_regression = np.mean(u * F) / np.mean(u * u)  # least-squares gain (Booton)
    g = deadzone_gain(sigma, k, d)
    se = k * math.sqrt(max(mc_slope / k * (1 - mc_slope / k), 1e-12) / u.size)
    assert abs(g - mc_slope) < 5 * se + 1e-6 * k
    assert g == pytest.approx(mc_regression, rel=0.02, abs=1e-4 * k)


@pytest.mark.parametrize("sigma", [0.2, 1.0, 4.0])
def test_saturating_gain_matches_monte_carlo(sigma):
    rng = np.random.default_rng(3)
    u = rng.normal(0.0, sigma, 1_000_000)
    mc = np.mean(1.0 / np.cosh(u) ** 2)  # E[d tanh/du]
    assert gaussian_gain(np.tanh, sigma) == pytest.approx(mc, rel=0.01)


@pytest.mark.parametrize("sx,sy", [(2e-4, 3e-4), (1.5e-3, 1e-3)])
def test_polach_gains_match_monte_carlo_slopes(sx, sy):
    """The Gauss-Hermite/Stein gains against Monte-Carlo means of finite-difference slopes of
    polach_creep (independent sampling, and the derivative instead of the moment)."""
    from mbsrail.model import contact_constants
    from mbsrail.physics.polach import polach_creep

    cc = contact_constants(mbsrail.load_scene(REF))[0]
    a, b = cc.ca * cc.cbrt_Q0, cc.cb * cc.cbrt_Q0
    f11, f22 = cc.G * a * b * cc.C11, cc.G * a * b * cc.C22
    rng = np.random.default_rng(11)
    nx, ny = rng.normal(0, sx, 20000), rng.normal(0, sy, 20000)
    h = 1e-7
    args = (-cc.gamma0 / cc.r0, cc.Q0, a, b, cc.mu, cc.G, cc.C11, cc.C22, cc.C23, cc.K_S)  # static spin held

    def T(x, y):
        return polach_creep(x, y, *args)

    dx = [(T(x + h, y)[0] - T(x - h, y)[0]) / (2 * h) for x, y in zip(nx, ny)]
    dy = [(T(x, y + h)[1] - T(x, y - h)[1]) / (2 * h) for x, y in zip(nx, ny)]
    gx_mc, gy_mc = -np.mean(dx) / f11, -np.mean(dy) / f22
    gx, gy = polach_gains(sx, sy, cc)
    assert gx == pytest.approx(gx_mc, rel=0.02)
    assert gy == pytest.approx(gy_mc, rel=0.02)
    # saturation: the equivalent longitudinal slope falls below Kalker's
    assert gx < 1.0


def test_statistical_equals_tangent_when_the_model_is_linear():
    ov = {k.replace(".", "__"): v for k, v in LINEAR.items()}
    t = respond(scene(**ov))
    s = respond(scene(simulation__linearisation="statistical", **ov))
    for p in ("centre", "front", "rear"):
        assert s.rms_floor[p] == pytest.approx(t.rms_floor[p], rel=1e-9)
    assert s.gains["converged"]


def test_statistical_linearisation_converges_and_reports_gains():
    sc = scene(vehicle__c_yb=1e5, simulation__linearisation="statistical")
    s = respond(sc)
    g = s.gains
    assert g["converged"] and g["iterations"] >= 2
    last = s.iterations[-1]["max_relative_change"]
    assert last is not None and last < 1e-3
    # the flange acts on the leading wheelsets: sigma(y - zeta) and the dead-zone gain agree
    w1 = g["per_wheelset"]["wheelset1"]
    c = sc.contact
    assert w1["k_flange_eq_N_per_m"] == pytest.approx(
        c.k_yr * math.erfc(c.sigma / 2 / (math.sqrt(2) * s.rms["wheelset1/y_rel"])), rel=1e-2)
    # (the gain of the last iteration: the erfc is steep, (d/sigma)^2 ~ 6 times the 0.1 % in sigma)


# ------------------------------------------------------------------------------------------
# the run, the folder, bad input


def test_simulate_gives_a_run_with_spectra_and_the_time_domain_summary_keys(tmp_path):
    run = mbsrail.simulate(scene())
    assert run.ok and run.t.size == 0 and "wheelset1/y" in run
    sp = run.spectra
    assert sp.index.name == "f" and "floor/front/a_y" in sp
    # the r.m.s. is the integral of the PSD (quadrature weights) and sits in the summary
    var = float(run.response.weights @ sp["floor/front/a_y"].to_numpy())
    assert math.sqrt(var) == pytest.approx(run.summary.rms_lateral_acceleration["front"], rel=1e-12)
    td = mbsrail.simulate(mbsrail.load_scene(REF, {"simulation.engine": "reference", "simulation.duration": 2.0,
                                                   "simulation.transient": 1.0, "output.mcap": False}))
    keys = set(run.summary.to_dict())
    assert set(td.summary.to_dict()) - {"checks"} <= keys
    assert run.summary["method"] == "tangent"
    comfort = run.summary.comfort["front"]
    assert 0 < comfort["wd_rms"] < run.summary.rms_lateral_acceleration["front"]
    paths = run.save(tmp_path / "r")
    names = {p.name for p in (tmp_path / "r").iterdir()}
    assert {"summary.json", "scene.yaml", "spectra.parquet", "psd.png", "timeseries.parquet"} <= names
    assert "run.mcap" not in names and paths["spectra"].stat().st_size > 0


def test_weighted_rms_equals_the_time_domain_formula_on_a_synthesised_signal():
    """W_d and Sperling from the spectrum against comfort.py's time-domain (Parseval) versions on
    a long realisation synthesised from the same PSD."""
    from mbsrail.analyses.comfort import sperling_wz, wd_rms

    r = respond(scene())
    G = r.psd["floor/front/a_y"]
    fs, T = 200.0, 4000.0
    f = np.arange(1, int(T * fs / 2)) / T
    amp = np.sqrt(2 * np.interp(f, r.f, G, left=0, right=0) / T)
    rng = np.random.default_rng(5)
    spec = amp * np.exp(1j * rng.uniform(0, 2 * np.pi, f.size)) * (T * fs) / 2
    a = np.fft.irfft(np.concatenate([[0], spec, [0]]), n=int(T * fs))
    assert wd_rms(a, fs) == pytest.approx(r.comfort["front"]["wd_rms"], rel=0.01)
    assert sperling_wz(a, fs) == pytest.approx(r.comfort["front"]["sperling_wz"], rel=0.005)


def _cli(*args):
    from mbsrail.run import main

    return main([str(REF), "--quiet", "--set", "simulation.engine=frequency", *args])


def test_cli_runs_the_frequency_engine(tmp_path, capsys):
    assert _cli("--out", str(tmp_path / "run")) == 0
    import json

    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["engine"] == "frequency" and s["method"] == "tangent" and "spectra" in s["files"]


@pytest.mark.parametrize("override,needle", [
    ("simulation.initial={wheelset1/y: 0.003}", "simulation.initial"),
    ("simulation.exudyn_formulation=tree", "exudyn"),
])
def test_cli_rejects_what_the_frequency_engine_cannot_represent(tmp_path, capsys, override, needle):
    assert _cli("--set", override, "--out", str(tmp_path / "r")) == 2
    err = capsys.readouterr().err
    assert needle in err and "simulation.engine" in err and "Traceback" not in err


def test_a_measured_alignment_needs_spectrum_file(tmp_path, capsys):
    f_csv = tmp_path / "track.csv"
    x = np.arange(0, 200.0, 0.25)
    np.savetxt(f_csv, np.column_stack([x, 1e-3 * np.sin(x / 7)]), delimiter=",")
    assert _cli("--set", f"track.irregularity.file={f_csv}", "--out", str(tmp_path / "r")) == 2
    assert "spectrum: file" in capsys.readouterr().err


def test_spectrum_file_is_the_welch_estimate_of_the_file(tmp_path):
    """A 30 km alignment synthesised from ORE B176 low: its Welch PSD gives the same r.m.s. (the
    synthesis extends beyond the 3-150 m band, as a measured track does: a sharp band edge would
    leak out of the band through Welch's window)."""
    from mbsrail.physics.track import grid_from_harmonics, harmonics

    h = harmonics(A_LOW, 2.0, 400.0, 40000, 4)
    g = grid_from_harmonics(h, 30000.0, 0.25)
    x = np.arange(g.z0.size) * g.dx
    f_csv = tmp_path / "measured.csv"
    np.savetxt(f_csv, np.column_stack([x, g.z0]), delimiter=",", fmt="%.6f,%.9e")
    sc = mbsrail.load_scene(scene(), {"track.irregularity.file": str(f_csv), "track.irregularity.spectrum": "file"})
    rf, ro = respond(sc), respond(scene())
    assert rf.info["welch_resolution_rad_per_m"] < 2 * np.pi / 150.0
    for p in ("centre", "front", "rear"):
        assert rf.rms_floor[p] == pytest.approx(ro.rms_floor[p], rel=0.05)
    assert rf.rms["wheelset1/zeta"] == pytest.approx(ro.rms["wheelset1/zeta"], rel=0.03)


def test_unstable_speed_exits_3_with_the_mode_and_the_linear_critical_speed(tmp_path, capsys):
    assert _cli("--set", "track.speed_kmh=320", "--out", str(tmp_path / "r")) == 3
    err = capsys.readouterr().err
    assert "Hz" in err and "critical speed" in err
    import re

    vc = float(re.search(r"critical speed ([0-9.]+) km/h", err).group(1))
    # independent check through the public linearisation (reference engine's Jacobian)
    for v, stable in ((vc - 1.0, True), (vc + 1.0, False)):
        lam = np.linalg.eigvals(mbsrail.linearize(scene(), engine="reference", speed_kmh=v).A)
        assert (lam.real.max() <= 0) == stable
    run = mbsrail.simulate(scene(track__speed_kmh=320))
    assert run.status == "failed" and "critical speed" in run.message


def test_frequency_study_runs_locally_and_matches_simulate(tmp_path):
    from mbsrail.studies import execute as X
    from mbsrail.studies import local as L
    from mbsrail.studies.schema import load_study

    lo = load_study(ROOT / "scenes/studies/k_yc.yaml", ["engine=frequency"])
    run = X.prepare(lo, tmp_path / "s", False)
    ex = L.execute_local([run], 1, progress=False)
    rows = run.journal.frame().sort_values("point")
    assert not ex.interrupted and (rows["status"] == "ok").all()
    k = lo.points[3]["vehicle.k_yc"]
    direct = mbsrail.simulate(scene(vehicle__k_yc=k)).summary.rms_lateral_acceleration
    assert rows.iloc[3]["rms_front"] == pytest.approx(direct["front"], rel=1e-12)
    run.journal.close()


def test_the_five_seed_studies_in_one_command_with_figures_from_the_worker(tmp_path):
    """The five seed studies on the frequency engine in one command: every study folder complete,
    its figure drawn by the background worker equal to the same figure drawn here, no temporary
    file left, summary.json naming the figure; the critical speeds of k_yb against a direct
    linearisation either side."""
    import json

    import pandas as pd

    from mbsrail.commands.study import main
    from mbsrail.studies.figures import study_figure
    from mbsrail.studies.schema import load_study

    names = ["speed", "k_yc", "c_yc", "k_yb", "c_yb"]
    out = tmp_path / "seed"
    assert main([*(str(ROOT / f"scenes/studies/{n}.yaml") for n in names), "--set", "engine=frequency",
                 "--out", str(out), "--quiet"]) == 0
    for n in names:
        d = out / n
        assert not [p.name for p in d.iterdir() if p.name.startswith(".tmp-")]
        summary = json.loads((d / "summary.json").read_text())
        assert summary["status"] == "complete" and summary["figure"] == str(d / f"{n}.png")
        pts = pd.read_parquet(d / "points.parquet")
        here = tmp_path / f"{n}-here.png"
        study_figure(here, load_study(ROOT / f"scenes/studies/{n}.yaml", ["engine=frequency"]), pts, summary)
        assert (d / f"{n}.png").read_bytes() == here.read_bytes(), n
    pts = pd.read_parquet(out / "k_yb" / "points.parquet")
    row = pts[pts["critical_speed_kmh"].notna()].iloc[0]
    for v, stable in ((row["critical_speed_kmh"] - 0.05, True), (row["critical_speed_kmh"] + 0.05, False)):
        lam = np.linalg.eigvals(mbsrail.linearize(scene(vehicle__k_yb=row["vehicle.k_yb"]), engine="reference",
                                                  speed_kmh=v).A)
        assert (lam.real.max() < 0) == stable


def test_compare_command_prints_both_linearisations_and_the_time_domain_interval(capsys):
    from mbsrail.commands.compare import main

    assert main([str(REF), "--realisations", "2", "--duration", "8", "--set", "track.speed_kmh=120"]) == 0
    out = capsys.readouterr().out
    assert "statistical" in out and "95 % interval" in out and "front" in out
    assert main([str(REF), "--realisations", "1"]) == 2
    assert main([str(REF), "--set", "track.speed_kmh=320", "--realisations", "2"]) == 3


# ------------------------------------------------------------------------------------------
# against the time domain (slow)


@pytest.mark.slow
@pytest.mark.parametrize("speed", [60, 120, 200])
def test_tangent_linearisation_is_exact_for_the_linear_model(speed):
    """20 realisations x 120 s (after a 5 s transient) of the reference engine with linear creep
    and the flange out of reach: the frequency r.m.s. lies in their 95 % interval and within 2 %."""
    from mbsrail.commands.compare import frequency, time_domain

    sc = mbsrail.load_scene(REF, {**LINEAR, "track.speed_kmh": speed, "output.mcap": False})
    td = time_domain(sc, 20, duration=125.0)
    fq = frequency(sc, "tangent")
    for p in ("centre", "front", "rear"):
        lo, hi = td["ci95"][p]
        assert lo <= fq["rms"][p] <= hi, (p, fq["rms"][p], lo, hi)
        assert fq["rms"][p] == pytest.approx(td["mean"][p], rel=0.02)


@pytest.mark.slow
def test_statistical_linearisation_closes_the_gap_of_the_stiff_primary_damper():
    """c_yb = 1e5 (Polach, flange on), the case where tangent and time domain differ by tens of
    per cent: the statistical r.m.s. is nearer the time-domain mean at every floor point."""
    from mbsrail.commands.compare import compare

    sc = mbsrail.load_scene(REF, {"vehicle.c_yb": 1e5, "output.mcap": False})
    r = compare(sc, 4, duration=45.0)
    for p in ("centre", "front", "rear"):
        assert abs(r["statistical"]["gap"][p]) < abs(r["tangent"]["gap"][p]), (p, r["statistical"]["gap"], r["tangent"]["gap"])


def test_two_key_grid_study_writes_a_contour_figure(tmp_path):
    from mbsrail.studies import execute as X
    from mbsrail.studies import local as L
    from mbsrail.studies.schema import load_study

    f = tmp_path / "grid.yaml"
    f.write_text(f"""schema_version: 1
name: g
base: {REF}
sweep:
  vehicle.k_yc: {{start: 5.0e4, stop: 4.0e5, num: 3, scale: log}}
  vehicle.c_yc: {{start: 5.0e3, stop: 5.0e4, num: 4, scale: log}}
engine: frequency
""")
    lo = load_study(f)
    run = X.prepare(lo, tmp_path / "out", False)
    L.execute_local([run], 1, progress=False)
    X.finalise(run, "complete", figures=False)
    path = L.contour_figure(run)
    assert path is not None and path.stat().st_size > 10_000
    pts = run.outputs["points"]
    corner = pts[(pts["vehicle.k_yc"] == 4.0e5) & (pts["vehicle.c_yc"] == 5.0e4)].iloc[0]
    direct = mbsrail.simulate(scene(vehicle__k_yc=4.0e5, vehicle__c_yc=5.0e4)).summary.rms_lateral_acceleration
    assert corner["rms_rear_mean"] == pytest.approx(direct["rear"], rel=1e-12)


def test_en14363_band_of_the_frequency_engine_is_the_least_damped_bogie_mode():
    """The frequency engine's run takes f0 from the engine's own state matrix and eigen-decomposition;
    the reference engine's linearisation, decomposed afresh, has the same mode at the same frequency."""
    import mbsrail
    from mbsrail.analyses.modes import hunting_frequency

    scene = mbsrail.load_scene(REF, {"simulation.engine": "frequency"})
    inst = mbsrail.simulate(scene).summary.extra["instability"]
    f0 = hunting_frequency(mbsrail.linearize(scene, engine="reference"))
    assert inst["evaluated"] and inst["f0_hz"] == pytest.approx(f0, rel=1e-9)
    assert all(0 < d["band_rms_N"] < inst["sum_y_rms_limit_N"] for d in inst["sum_y"].values())
