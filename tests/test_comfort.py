"""Comfort weightings against their analytic definitions and an independent discrete formula."""
from __future__ import annotations

import numpy as np
import pytest

from mbsrail.comfort import comfort_indices, sperling_lateral_gain, sperling_wz, wd_gain, wd_rms

FS = 200.0


def sine(f0: float, amp: float, seconds: float = 20.0) -> np.ndarray:
    t = np.arange(int(seconds * FS)) / FS
    return amp * np.sin(2 * np.pi * f0 * t)


def test_wd_gain_shape():
    # flat (gain ~1) between the band limit and the a-v transition, then -20 dB/decade
    assert wd_gain(np.array([1.0]))[0] == pytest.approx(1.0, abs=0.12)
    g10, g20 = wd_gain(np.array([10.0, 20.0]))
    assert g10 / g20 == pytest.approx(2.0, rel=0.05)
    assert wd_gain(np.array([0.05]))[0] < 0.02  # high-pass below 0.4 Hz
    # at f3 = f4 the transition section alone is |(1 + j)/(j/Q2)| = Q2 sqrt(2); band limits ~1
    assert wd_gain(np.array([2.0]))[0] == pytest.approx(0.63 * np.sqrt(2), rel=0.02)


@pytest.mark.parametrize("f0", [0.8, 1.5, 4.0, 8.0])
def test_weighted_rms_of_a_sine(f0):
    amp = 0.3
    expect = wd_gain(np.array([f0]))[0] * amp / np.sqrt(2)
    assert wd_rms(sine(f0, amp), FS) == pytest.approx(expect, rel=1e-3)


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
