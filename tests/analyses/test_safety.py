"""EN 14363 / UIC 518 running-safety processing (mbsrail/analyses/safety.py, mbsrail/analyses/filters.py): the 2 m
sliding means against integrals done by hand, the percentiles against their order statistics, the
20 Hz low-pass against the Butterworth formula and scipy, Nadal against CURVING.md's values, a
single-sample spike that the peak shows and the processing removes, the ref_profiles run through
the run command (summary.json, console, report.html), the frequency engine's refusal, and hostile
values of every output.safety key."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from _cli import invoke_module

import mbsrail
from mbsrail.analyses import filters, safety

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")
REF_PROFILES = str(ROOT / "scenes" / "ref_profiles.yaml")
V = 200 / 3.6
FS = 200.0


# --------------------------------------------------------------------------------------------
# sliding means, percentiles


def test_sliding_mean_of_a_ramp_is_exact_on_uneven_samples():
    rng = np.random.default_rng(3)
    s = np.cumsum(rng.uniform(0.05, 0.6, 200))  # uneven spacing, as under a speed law
    x = 3.0 * s - 7.0
    c, m = safety.sliding_mean(x, s)
    a = c - 1.0
    # (1/2) int_a^{a+2} (3 s - 7) ds = 3 (a + 1) - 7
    np.testing.assert_allclose(m, 3.0 * (a + 1.0) - 7.0, rtol=0, atol=1e-10)
    assert c.size == math.floor((s[-1] - s[0] - 2.0) / 0.5) + 1
    np.testing.assert_allclose(np.diff(c), 0.5)
    assert a[0] == pytest.approx(s[0]) and a[-1] + 2.0 <= s[-1]


def test_sliding_mean_of_a_sine_and_a_step_matches_their_integrals():
    s = np.arange(0.0, 60.0, 0.01)
    k = 2 * np.pi / 3.0  # 3 m wavelength: a 2 m window does not average it out
    c, m = safety.sliding_mean(np.sin(k * s), s)
    a = c - 1.0
    exact = (np.cos(k * a) - np.cos(k * (a + 2.0))) / (2.0 * k)
    np.testing.assert_allclose(m, exact, atol=2e-5)
    step = (s >= 20.0).astype(float)
    c, m = safety.sliding_mean(step, s)
    exact = np.clip((c + 1.0 - 20.0) / 2.0, 0.0, 1.0)  # the share of the window beyond the step
    np.testing.assert_allclose(m, exact, atol=0.01 / 2.0 / 2.0 + 1e-12)  # the sampled step ramps over 0.01 m


def test_sliding_mean_needs_one_window():
    c, m = safety.sliding_mean(np.ones(5), np.linspace(0.0, 1.9, 5))
    assert c.size == 0 and m.size == 0


def test_percentiles_are_the_interpolated_order_statistics():
    x = np.linspace(0.0, 1.0, 2001)[::-1]  # the order statistics of 2001 values are i/2000
    lo, hi = safety.percentiles(x)
    assert lo == pytest.approx(0.0015) and hi == pytest.approx(0.9985)
    x = np.arange(1000.0)
    lo, hi = safety.percentiles(x)
    assert lo == pytest.approx(0.0015 * 999) and hi == pytest.approx(0.9985 * 999)


# --------------------------------------------------------------------------------------------
# the 20 Hz low-pass


@pytest.mark.parametrize("f", [2.0, 10.0, 20.0, 30.0, 40.0])
def test_low_pass_gain_is_the_butterworth_formula(f):
    t = np.arange(int(20 * FS)) / FS  # 20 s: whole periods of every f
    y = filters.low_pass(np.sin(2 * np.pi * f * t), FS, 20.0)
    mid = slice(int(5 * FS), int(15 * FS))  # away from the ends
    gain = np.sqrt(2.0) * np.sqrt(np.mean(y[mid] ** 2))
    # forward-backward order-4 Butterworth: |H|^2 = 1 / (1 + (tan(pi f/fs) / tan(pi fc/fs))^8)
    expected = 1.0 / (1.0 + (math.tan(math.pi * f / FS) / math.tan(math.pi * 20.0 / FS)) ** 8)
    assert gain == pytest.approx(expected, rel=2e-3, abs=1e-5)
    if f == 20.0:
        assert gain == pytest.approx(0.5, rel=2e-3)  # -6 dB at the cut-off


def test_low_pass_is_scipys_zero_phase_butterworth():
    from scipy import signal  # a second method, in the test only

    rng = np.random.default_rng(0)
    x = np.cumsum(rng.normal(size=4000))
    b, a = signal.butter(4, 20.0, fs=FS)
    ref = signal.filtfilt(b, a, x, padlen=300)
    y = filters.low_pass(x, FS, 20.0)
    mid = slice(400, -400)
    assert np.max(np.abs(y[mid] - ref[mid])) < 1e-3 * np.std(x)


# --------------------------------------------------------------------------------------------
# Nadal, the checks on synthetic channels


@pytest.mark.parametrize("mu, limit", [(0.25, 1.48), (0.30, 1.34), (0.36, 1.20)])
def test_nadal_limit_at_70_degrees(mu, limit):
    assert round(safety.nadal_limit(math.radians(70.0), mu), 2) == limit  # CURVING.md sec. 4


def _channels(yq: np.ndarray, q: np.ndarray) -> dict[str, np.ndarray]:
    """One wheelset, both wheels alike, no flange force: Y = (Y/Q) Q."""
    ch = {"wheelset1/Y_sigma": np.zeros(yq.size)}
    for k in (1, 2):
        ch[f"wheelset1/wheel{k}/Q"] = q
        ch[f"wheelset1/wheel{k}/Y"] = yq * q
        ch[f"wheelset1/wheel{k}/Y_Q"] = np.where(q > 0, yq, np.nan)
    return ch


def _assess(yq, q, Q0=57e3, **limits):
    t = np.arange(yq.size) / FS
    s = V * t
    return safety.assess(t, _channels(yq, q), s, [("straight", 0.0, float(s[-1]))], Q0, safety.Limits(**limits))


def test_a_single_sample_spike_shows_in_the_peak_and_not_in_the_processed_value():
    n = int(3000 / V * FS)  # 3 km: 6000 windows, so the 0.15 % tails hold the spike's windows
    yq, q = np.full(n, 0.2), np.full(n, 57e3)
    yq[n // 2] = 3.0  # one 5 ms sample
    q[n // 3] = 0.0   # the wheel off the rail for one sample
    out = _assess(yq, q)
    c = out["sections"]["straight"]["checks"]
    assert c["yq_2m"]["peak"] == 3.0 and c["yq_2m"]["value"] == pytest.approx(0.2, abs=0.02)
    assert c["yq_2m"]["pass"] and c["nadal"]["pass"]
    assert c["unloading"]["peak"] == 1.0 and c["unloading"]["value"] < 0.02 and c["unloading"]["pass"]
    # Sigma Y = 2 Y: the processed value about 2 x 0.2 x 57 kN (the spike, at both wheels, leaves
    # 4 % in the 99.85 % tail), the peak 2 x 3.0 x 57 kN
    assert c["sum_y_2m"]["value"] == pytest.approx(2 * 0.2 * 57e3, rel=0.05)
    assert c["sum_y_2m"]["peak"] == pytest.approx(2 * 3.0 * 57e3)
    assert c["q_qst"]["value"] == pytest.approx(57e3) and c["y_qst"]["value"] == pytest.approx(0.2 * 57e3)
    assert out["verdict"] == "within limits" and out["exceeded"] == []
    assert out["sections"]["straight"]["wheels"]["wheelset1/wheel1"]["samples_off_rail"] == 1


def test_a_sustained_exceedance_fails_with_a_message_naming_the_check():
    n = int(1000 / V * FS)
    yq, q = np.full(n, 0.2), np.full(n, 57e3)
    flange = slice(n // 2, n // 2 + int(10.0 / V * FS))  # 10 m at Y/Q = 1.0 and 30 % unloading
    yq[flange], q[flange] = 1.0, 0.3 * 57e3
    out = _assess(yq, q)
    c = out["sections"]["straight"]["checks"]
    assert c["yq_2m"]["value"] == pytest.approx(1.0, abs=0.01) and not c["yq_2m"]["pass"]
    assert c["nadal"]["pass"]  # 1.0 < 1.20
    # 0.7, and the zero-phase filter's step response overshoots the 40 kN drop by a few per cent
    assert 0.7 <= c["unloading"]["value"] <= 0.7 + 0.05 * 0.7 and not c["unloading"]["pass"]
    assert out["verdict"] == "limits exceeded"
    assert any(e.startswith("(Y/Q)2m per wheel 1.0") and "> 0.800 at wheelset1" in e for e in out["exceeded"])
    assert "LIMITS EXCEEDED" in out["message"] and "ΔQ/Q0" in out["message"]
    # the same record judged against looser limits passes: the verdict follows the keys
    assert _assess(yq, q, yq_2m=1.1, unloading=0.8)["verdict"] == "within limits"


def test_sections_are_judged_separately():
    n = int(1000 / V * FS)
    yq, q = np.full(n, 0.2), np.full(n, 57e3)
    yq[n // 4:n // 4 + int(10.0 / V * FS)] = 1.0  # in the first half only
    t = np.arange(n) / FS
    s = V * t
    out = safety.assess(t, _channels(yq, q), s, [("a", 0.0, 500.0), ("b", 500.0, float(s[-1]))], 57e3)
    assert out["sections"]["a"]["verdict"] == "limits exceeded"
    assert out["sections"]["b"]["verdict"] == "within limits"
    assert out["verdict"] == "limits exceeded" and all("(section a" in e for e in out["exceeded"])


def test_a_diverged_record_is_not_evaluated_rather_than_judged():
    n = int(100 / V * FS)
    yq, q = np.full(n, 0.2), np.full(n, 57e3)
    q[-5:] = np.nan  # a run that diverged at its end
    out = _assess(yq, q)
    assert out["evaluated"] is False and out["verdict"] == "not evaluated" and "NaN" in out["message"]


def test_a_section_shorter_than_one_window_is_not_evaluated():
    n = int(100 / V * FS)
    t = np.arange(n) / FS
    out = safety.assess(t, _channels(np.full(n, 0.2), np.full(n, 57e3)), V * t, [("short", 10.0, 11.5)], 57e3)
    assert out["verdict"] == "not evaluated" and "less than one 2 m window" in out["message"]


# --------------------------------------------------------------------------------------------
# runs


def test_ref_profiles_run_shows_processed_values_peaks_and_a_verdict(tmp_path, monkeypatch):
    """scenes/ref_profiles.yaml at 200 km/h: single 5 ms samples reach |Y/Q| > 2 and Q = 0 near
    t = 9.7-10 s (issue 19); 11 s on the reference engine include them."""
    monkeypatch.setenv("COLUMNS", "160")  # the table's rows unwrapped, whatever the numbers' widths
    out = tmp_path / "run"
    code, stdout, err = invoke_module("mbsrail.run", [
        REF_PROFILES, "--set", "simulation.engine=reference", "--set", "simulation.duration=11",
        "--set", "output.mcap=false", "--set", "output.figure=false", "--out", str(out)])
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())
    sf = s["safety"]
    c = sf["sections"]["straight"]["checks"]
    assert s["status"] == "ok" and sf["evaluated"]
    # the peaks are the summary's own instantaneous extremes; the processed values are below them
    assert c["yq_2m"]["peak"] == pytest.approx(s["max_abs_Y_Q"])
    assert c["yq_2m"]["peak"] > 2.0 * c["yq_2m"]["value"] and c["yq_2m"]["peak"] > 0.8
    assert c["unloading"]["peak"] == pytest.approx((sf["Q0_N"] - s["min_wheel_load_N"]) / sf["Q0_N"])
    assert c["unloading"]["value"] < c["unloading"]["peak"]
    assert sf["flange_angle_source"].startswith("the steepest contact angle")
    assert 60.0 < sf["flange_angle_deg"] < 80.0  # an S1002 flange
    assert sf["limits"]["nadal"] == pytest.approx(safety.nadal_limit(math.radians(sf["flange_angle_deg"]), 0.36))
    assert sf["limits"]["sum_y_2m_N"] == pytest.approx(10e3 + 2 * sf["Q0_N"] / 3)
    for chk in c.values():
        assert chk["pass"] == (chk["value"] <= chk["limit"])
    assert sf["verdict"] == ("within limits" if all(x["pass"] for x in c.values()) else "limits exceeded")
    # the single-sample |Y/Q| is no longer a warning of its own: the processed checks decide
    assert not any("exceeds output.y_q_limit" in w for w in s["warnings"])
    assert (sf["verdict"] == "limits exceeded") == any("LIMITS EXCEEDED" in w for w in s["warnings"])
    text = " ".join(stdout.split())
    assert "(Y/Q)2m per wheel" in text and f"|Y/Q| {c['yq_2m']['peak']:.3f}" in text
    assert f"{c['yq_2m']['value']:.3f}" in text
    verdict = "LIMITS EXCEEDED" if sf["verdict"] == "limits exceeded" else "within limits"
    assert f"safety verdict (EN 14363 processed values): {verdict}" in text
    page = (out / "report.html").read_text()
    assert 'id="safety-verdict"' in page and sf["verdict"] in page
    assert "sections.straight.checks.yq_2m.peak" in page  # every number, flattened
    row = page.split("<th>(Y/Q)2m per wheel</th>", 1)[1].split("</tr>", 1)[0]  # the checks' table
    assert f"{c['yq_2m']['value']:.3f}" in row and f"|Y/Q| {c['yq_2m']['peak']:.3f}" in row
    assert ("EXCEEDED" in row) == (not c["yq_2m"]["pass"])


def test_flange_angle_from_the_profile_table_the_key_or_70_degrees():
    from types import SimpleNamespace

    from mbsrail.model import build_model
    from mbsrail.profiles.contact_table import default_cache, geometry_table, setup_from_scene

    scene = mbsrail.load_scene(REF_PROFILES, {"simulation.engine": "reference", "simulation.duration": 1.0,
                                              "simulation.transient": 0.2})
    beta, src = safety.flange_angle_deg(scene, build_model(scene))
    # the same angle straight from the geometry table the model's grid was interpolated from
    df, _ = geometry_table(setup_from_scene(scene), cache_dir=default_cache())
    cols = [c for c in ("gamma_L", "gamma_R", "gamma2_L", "gamma2_R") if c in df.columns]
    assert beta == pytest.approx(math.degrees(np.nanmax(np.abs(df[cols].to_numpy()))), abs=0.01)
    assert "contact table" in src
    circular = mbsrail.load_scene(REF)
    assert safety.flange_angle_deg(circular, SimpleNamespace(contact=SimpleNamespace()))[0] == 70.0
    keyed = mbsrail.load_scene(REF_PROFILES, {"output.safety.flange_angle_deg": 65.0})
    assert safety.flange_angle_deg(keyed, None) == (65.0, "output.safety.flange_angle_deg")


def test_the_frequency_engine_says_the_processing_needs_a_time_series():
    scene = mbsrail.load_scene(REF, {"simulation.engine": "frequency"})
    sf = mbsrail.simulate(scene).summary.to_dict()["safety"]
    assert sf["evaluated"] is False and sf["verdict"] == "not evaluated"
    assert "needs a time series" in sf["message"] and "sections" not in sf


def test_safety_disabled_leaves_it_out_and_warns_on_the_peak():
    scene = mbsrail.load_scene(REF, {"simulation.engine": "reference", "simulation.duration": 1.0,
                                     "simulation.transient": 0.2, "output.safety.enabled": False,
                                     "output.y_q_limit": 0.001})
    s = mbsrail.simulate(scene).summary.to_dict()
    assert "safety" not in s and any("exceeds output.y_q_limit" in w for w in s["warnings"])


# --------------------------------------------------------------------------------------------
# hostile values of the keys


@pytest.mark.parametrize("key, value", [
    ("yq_2m_max", "-1"), ("yq_2m_max", ".nan"), ("yq_2m_max", "true"), ("sum_y_alpha", "0"),
    ("sum_y_alpha", "5"), ("y_qst_max", ".inf"), ("y_qst_max", "-60e3"), ("q_qst_max", "0"),
    ("q_qst_max", "1e300"), ("unloading_max", "1.5"), ("unloading_max", "-0.1"), ("flange_angle_deg", "90"),
    ("flange_angle_deg", "10"), ("flange_angle_deg", "abc"), ("nadal_mu", "0"), ("nadal_mu", ".nan"),
    ("enabled", "maybe"), ("bogus", "1"),
])
def test_hostile_safety_keys_exit_2_naming_the_key(tmp_path, key, value):
    code, _, err = invoke_module("mbsrail.run", [REF, "--set", f"output.safety.{key}={value}", "--quiet",
                                                 "--out", str(tmp_path / "out")])
    assert code == 2, err
    assert f"output.safety.{key}" in err
    assert "Traceback" not in err and len(err) < 10_000
    assert not (tmp_path / "out").exists()
