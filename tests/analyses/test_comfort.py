"""Comfort weightings against their analytic definitions and an independent discrete formula."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from mbsrail.analyses.comfort import comfort_indices, sperling_lateral_gain, sperling_wz, wd_gain, wd_rms

FS = 200.0

# EN 12299 W_d, DOMAIN.md sec. 5.1 table (row "Wd"), written out here independently of
# mbsrail.analyses.comfort: f1 0.4, f2 100, f3 = f4 = 2 Hz, Q1 0.71, Q2 0.63 (K = 1, no H_s).
_W1, _W2, _W3, _W4 = (2 * np.pi * f for f in (0.4, 100.0, 2.0, 2.0))
_Q1, _Q2 = 0.71, 0.63
# each section as (numerator, denominator) polynomials in s, highest power first
_HH = ([1.0, 0.0, 0.0], [1.0, _W1 / _Q1, _W1**2])                # s^2/(s^2 + w1 s/Q1 + w1^2)
_HL = ([_W2**2], [1.0, _W2 / _Q1, _W2**2])                       # w2^2/(s^2 + w2 s/Q1 + w2^2)
_HT = ([1.0 / _W3, 1.0], [1.0 / _W4**2, 1.0 / (_Q2 * _W4), 1.0])  # (1 + s/w3)/(1 + s/(Q2 w4) + s^2/w4^2)
WD_B = np.polymul(np.polymul(_HH[0], _HL[0]), _HT[0])
WD_A = np.polymul(np.polymul(_HH[1], _HL[1]), _HT[1])


def wd_reference(f) -> np.ndarray:
    """|W_d(j 2 pi f)| from the polynomial product, evaluated by scipy.signal.freqs."""
    _, h = signal.freqs(WD_B, WD_A, worN=2 * np.pi * np.atleast_1d(np.asarray(f, dtype=float)))
    return np.abs(h)


def sine(f0: float, amp: float, seconds: float = 20.0) -> np.ndarray:
    t = np.arange(int(seconds * FS)) / FS
    return amp * np.sin(2 * np.pi * f0 * t)


def test_reference_filter_limits():
    """The test's own W_d against hand-derived values: at f3 = f4 the transition section alone is
    |(1 + j)/(j/Q2)| = Q2 sqrt(2), and H_h, H_l are within 0.2 % of 1 at 2 Hz; high-pass below
    0.4 Hz (-40 dB/decade); above f4 the a-v transition falls at -20 dB/decade."""
    assert WD_A.size == 7 and WD_B.size == 4  # 6th-order denominator, s^2 * const * (1 + s/w3)
    assert wd_reference(2.0)[0] == pytest.approx(_Q2 * np.sqrt(2), rel=2e-3)
    g10, g20 = wd_reference([10.0, 20.0])
    assert g10 / g20 == pytest.approx(2.0, rel=0.02)
    g_lo = wd_reference([0.02, 0.04])
    assert g_lo[1] / g_lo[0] == pytest.approx(4.0, rel=0.01)


@pytest.mark.parametrize("f", [0.5, 1.0, 2.0, 4.0, 8.0, 16.0])
def test_wd_gain_matches_the_en12299_table(f):
    assert wd_gain(np.array([f]))[0] == pytest.approx(wd_reference(f)[0], rel=1e-6)


@pytest.mark.parametrize("f0", [0.8, 1.5, 4.0, 8.0])
def test_weighted_rms_of_a_sine(f0):
    """A whole number of periods in 20 s, so the sine sits on an FFT bin: rms = |W_d| amp/sqrt 2."""
    amp = 0.3
    expect = wd_reference(f0)[0] * amp / np.sqrt(2)
    assert wd_rms(sine(f0, amp), FS) == pytest.approx(expect, rel=1e-9)


@pytest.mark.parametrize("f0", [1.0, 2.0, 4.0, 8.0])
def test_sperling_matches_the_discrete_formula(f0):
    """Lateral W_z of a harmonic, 0.896 (a^3 F(f)/f)^0.1 (a in cm/s^2, F = 0.8 f^2 below 5.4 Hz,
    650/f^2 to 26 Hz), agrees with the filter form within the +-5 % DOMAIN.md sec. 5.3 states."""
    amp = 0.5  # m/s^2
    a_cm = amp * 100
    F = 0.8 * f0**2 if f0 < 5.4 else 650 / f0**2
    discrete = 0.896 * (a_cm**3 * F / f0) ** 0.1
    assert sperling_wz(sine(f0, amp), FS) == pytest.approx(discrete, rel=0.05)
    # and the filter form itself: (2 (B a/sqrt 2)^2)^0.15 = (B a)^0.3
    assert sperling_wz(sine(f0, amp), FS) == pytest.approx(
        (sperling_lateral_gain(np.array([f0]))[0] * a_cm) ** 0.3, rel=1e-3)


def test_comfort_indices_of_a_run_are_finite():
    rng = np.random.default_rng(0)
    out = comfort_indices(rng.normal(0, 0.1, int(60 * FS)), FS)
    assert all(np.isfinite(v) and v > 0 for v in out.values())


def _broadband(seconds: float, seed: int) -> np.ndarray:
    """Band-limited (< 20 Hz) noise with more low-frequency content and a slowly varying level,
    so the 5 s windows differ and the 0.4 Hz band edge matters."""
    n = int(seconds * FS)
    rng = np.random.default_rng(seed)
    b, a = signal.butter(4, 20 / (FS / 2))
    x = signal.lfilter(b, a, rng.normal(0, 0.1, n))
    spec = np.fft.rfft(x)
    spec[np.fft.rfftfreq(n, 1 / FS) < 1.5] *= 5
    x = np.fft.irfft(spec, n)
    return x * (1 + 0.8 * np.sin(2 * np.pi * np.arange(n) / FS / 47))


@pytest.mark.parametrize("seconds", [300.0, 62.4])
def test_continuous_comfort_windows_and_p95(seconds):
    """C_Cy = R.M.S. over consecutive 5 s windows of the W_d-filtered signal (EN 12299; DOMAIN
    sec. 5.2), the filter running continuously from rest: here by scipy's time-domain simulation
    (lsim) of the test's own W_d polynomials, windows cut by hand, P95 = 95th percentile of the
    window values. An incomplete last window is dropped. Tolerance 3e-3 (lsim interpolates the
    input linearly between samples; the code filters band-limited in the frequency domain)."""
    x = _broadband(seconds, seed=int(seconds))
    t = np.arange(x.size) / FS
    _, y, _ = signal.lsim((WD_B, WD_A), x, t)
    m = int(5 * FS)
    k = x.size // m
    assert k == int(seconds // 5)
    direct = np.sqrt(np.mean(y[: k * m].reshape(k, m) ** 2, axis=1))
    assert np.ptp(direct) > 0.3 * direct.mean()  # the windows really differ
    from mbsrail.analyses.comfort import continuous_comfort

    cc = continuous_comfort(x, FS)
    assert cc.size == k
    np.testing.assert_allclose(cc, direct, rtol=3e-3)
    out = comfort_indices(x, FS)
    assert out["continuous_comfort_windows"] == k
    assert out["continuous_comfort_p95"] == pytest.approx(np.percentile(direct, 95), rel=3e-3)
    # the 95th percentile of 60 values lies between the 57th and 58th smallest
    if k == 60:
        s = np.sort(direct)
        assert s[56] <= out["continuous_comfort_p95"] * (1 + 3e-3) and out["continuous_comfort_p95"] <= s[57] * (1 + 3e-3)


def _b_z(f: float) -> float:
    """Sperling's vertical weighting (DOMAIN sec. 5.3), written out here."""
    num = 1.911 * f**2 + (0.25 * f**2) ** 2
    den = (1 - 0.277 * f**2) ** 2 + (1.563 * f - 0.0368 * f**3) ** 2
    return 0.588 * np.sqrt(num / den)


@pytest.mark.parametrize("f0", [1.0, 4.0, 8.0])
def test_sperling_lateral_factor(f0):
    """B_y = 1.25 B_z; W_z of a sine of amplitude a [cm/s^2] is (B_y a)^0.3. At 8 Hz, by hand:
    B_z = 0.588 sqrt(378.30/320.00) = 0.6393, B_y = 0.7991 (without the 1.25 factor W_z would be
    6.9 % lower, which the +-5 % discrete-formula check alone would not notice)."""
    amp = 0.5
    assert sperling_lateral_gain(np.array([f0]))[0] == pytest.approx(1.25 * _b_z(f0), rel=1e-12)
    assert sperling_wz(sine(f0, amp), FS) == pytest.approx((1.25 * _b_z(f0) * amp * 100) ** 0.3, rel=1e-9)
    if f0 == 8.0:
        assert _b_z(8.0) == pytest.approx(0.6393, abs=1e-4)
        assert sperling_wz(sine(8.0, amp), FS) == pytest.approx((0.7991 * 50) ** 0.3, rel=1e-4)
