"""Wheel and rail profiles (issue 13, item 1): S1002 and 60E1 against their published
definitions (PROFILES.md sec. 1-2), the readers, the inclination, and the input checks."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from mbsrail.errors import InputError
from mbsrail.profiles import (
    ProfileError,
    incline,
    make_profile,
    rail_60e1,
    rail_top_and_gauge_point,
    read_profile,
    s1002,
    s1002_F,
    standard,
)

# PROFILES.md sec. 1, "Computed test values of F(S)" (4 decimals)
F_TABLE = [(-70, 9.5193), (-55, 28.0000), (-45, 23.5377), (-40, 16.2907), (-35, 6.8674), (-30, 3.9216),
           (-26, 2.7410), (-20, 1.5966), (-10, 0.5228), (0, 0.0), (10, -0.2084), (20, -0.3118),
           (30, -0.6462), (40, -1.3023), (60, -2.6357)]
JOINTS = [standard.S_AB, standard.S_BC, standard.S_CD, standard.S_DE, standard.S_EF, standard.S_FG, standard.S_GH]


@pytest.mark.parametrize("S,F", F_TABLE)
def test_s1002_table_values(S, F):
    assert float(s1002_F([S])[0]) == pytest.approx(F, abs=0.6e-4)


def test_s1002_joints_and_derived_dimensions():
    h = 1e-7
    for S in JOINTS:
        left, right = s1002_F([S - 1e-9, S + 1e-9])
        assert abs(left - right) <= 1.3e-4, S  # PROFILES.md: value steps <= 1.2e-4 (at C/D)
        sl = (s1002_F([S - 1e-9])[0] - s1002_F([S - 1e-9 - h])[0]) / h
        sr = (s1002_F([S + 1e-9 + h])[0] - s1002_F([S + 1e-9])[0]) / h
        assert abs(sl - sr) < 2e-3, (S, sl, sr)  # slopes match at every joint
    d0 = (s1002_F([1e-6])[0] - s1002_F([-1e-6])[0]) / 2e-6
    assert d0 == pytest.approx(-0.03359, abs=1e-5)
    S = np.linspace(-70, 60, 130001)
    F = s1002_F(S)
    assert F.max() == pytest.approx(28.0, abs=1e-6) and S[np.argmax(F)] == pytest.approx(-55.0, abs=2e-3)  # flange height
    flank = (S > -45) & (S < -30)
    s10 = np.interp(10.0, F[flank][::-1], S[flank][::-1])
    assert s10 - (-70.0) == pytest.approx(32.5, abs=0.01)  # flange thickness e32.5
    steep = np.diff(F) / np.diff(S)
    assert -steep[(S[:-1] > -39.7) & (S[:-1] < -38.5)].min() == pytest.approx(math.tan(math.radians(70)), rel=1e-6)


def test_s1002_profile_curve():
    w = s1002()
    S = np.array([-50.0, -37.0, -20.0, 0.0, 17.0, 45.0]) * 1e-3
    assert np.allclose(w(S), s1002_F(S * 1e3) * 1e-3, atol=1e-9)
    # transverse radius about 320 mm at S = 0 (concave) and 23 mm at S = -30 (PROFILES.md)
    assert 1 / w.curvature(0.0) == pytest.approx(0.320, rel=0.02)
    assert 1 / w.curvature(-0.030) == pytest.approx(0.023, rel=0.05)
    # C1/C2: slope and curvature continuous across the knots
    k = w.x[1:-1]
    for nu in (1, 2):
        a = w.eval(k - 1e-12)[nu]
        b = w.eval(k + 1e-12)[nu]
        assert np.all(np.abs(a - b) <= 1e-6 * (1.0 + np.abs(a)))


def test_60e1_arcs_tangent_and_as_tabulated():
    g = standard.E60
    zc1, zc2, zc3 = g["zc"]
    assert math.hypot(standard.Y_SHOULDER, zc1 - zc2) == pytest.approx(220.0, abs=1e-9)
    assert math.hypot(standard.Y_CORNER - standard.Y_SHOULDER, zc2 - zc3) == pytest.approx(67.0, abs=1e-9)
    # PROFILES.md sec. 2 table (fitted to the Manchester-benchmark UIC60): centres and extents
    assert zc2 == pytest.approx(80.135, abs=1e-3) and zc3 == pytest.approx(14.909, abs=1e-3)
    assert (g["y12"], g["z12"]) == pytest.approx((10.50, 0.184), abs=5e-3)  # as rounded in the table
    assert (g["y23"], g["z23"]) == pytest.approx((25.99, 2.253), abs=5e-3)
    assert (g["y34"], g["z34"]) == pytest.approx((36.00, 14.26), abs=5e-3)
    y, z = standard.e60_points(0.02)
    # value and slope continuous along the contour (no corners): turning angle per point tiny
    ang = np.arctan2(np.diff(z), np.diff(y))
    assert np.max(np.abs(np.diff(ang))) < 0.02 / 13.0 * 1.5
    r = rail_60e1()
    assert r.curvature(0.0) == pytest.approx(1 / 0.300, rel=1e-3)
    assert r.curvature(0.018) == pytest.approx(1 / 0.080, rel=1e-3)
    assert r.curvature(-0.030) == pytest.approx(1 / 0.013, rel=2e-3)
    top, yg = rail_top_and_gauge_point(r)
    assert top == pytest.approx(0.0, abs=1e-12)
    assert 2 * abs(yg) == pytest.approx(0.07197, abs=2e-5)  # width 71.97 at z = 14 (PROFILES.md)


def test_inclined_60e1_matches_the_canted_benchmark_rail():
    """60E1 inclined 1:40 against the Manchester-benchmark UIC60 (stored canted, origin at its
    top): gauge point at y = -43.031, R13 centres (-30.128, 15.573), (15.890, 14.423) [MBR]."""
    r = incline(rail_60e1(), 1 / 40)
    top_z, yg = rail_top_and_gauge_point(r)
    top_y = brentq(r.slope, -0.005, 0.02)  # the top: where the inclined surface is level
    assert (yg - top_y) * 1e3 == pytest.approx(-43.031, abs=0.01)
    yy = (r.y_raw - top_y) * 1e3
    zz = (r.z_raw - top_z) * 1e3
    for cy, cz, side in ((-30.128, 15.573, -1), (15.890, 14.423, 1)):
        on = (side * yy > 0) & (zz > 4.0) & (zz < 12.0)  # well inside the corner arc
        assert on.sum() > 20, "no points on the corner arc"
        dist = np.hypot(yy[on] - cy, zz[on] - cz)
        assert np.max(np.abs(dist - 13.0)) < 0.01
    # the surface rises toward the field side at the old crown point: slope -1/40 (z down)
    y0 = 0.0 * math.cos(math.atan(1 / 40))
    assert r.slope(y0) == pytest.approx(-1 / 40, abs=1e-4)


def _write_prw(path, S, F, kind=1, mirror=1, factor=1000.0):
    ys = -S if mirror else S
    pts = "\n".join(f"{a * factor / 1000:.9E}\t{b * factor / 1000:.9E}" for a, b in zip(ys, F))
    path.write_text(
        f"! test profile\n  header.begin\n    version = 1\n    type = {kind:d}   ! 0=rail, 1=wheel\n  header.end\n"
        f"  spline.begin\n    approx.smooth = 0.0\n    mirror.y = {mirror:d}\n    mirror.z = 0\n    inversion = 0\n"
        f"    units.len.f = {factor:g}  ! factor\n    point.begin\n{pts}\n    point.end\n  spline.end\n"
    )


def test_read_prw_csv_and_units(tmp_path):
    S = np.linspace(-70, 60, 1301)
    F = s1002_F(S)
    _write_prw(tmp_path / "w.prw", S, F)
    _write_prw(tmp_path / "w_m.prw", S, F, factor=1.0)  # file in metres
    np.savetxt(tmp_path / "w.csv", np.column_stack([S, F]), delimiter=",", header="y_mm,z_mm", comments="")
    ref = s1002()
    q = np.linspace(-0.05, 0.055, 57)
    for name in ("w.prw", "w_m.prw", "w.csv"):
        p = read_profile(tmp_path / name, "wheel")
        assert np.max(np.abs(p(q) - ref(q))) < 2e-7, name  # 0.1 mm points vs 0.05 mm: spline error only
    with pytest.raises(ProfileError, match="w.prw.*rail profile is expected"):
        read_profile(tmp_path / "w.prw", "rail")


@pytest.mark.parametrize("case,match", [
    ("missing", "no such wheel profile file"),
    ("malformed", "line 3: expected two numbers"),
    ("reversal", "not single-valued"),
    ("gap", "a gap of"),
    ("spike", "a spike"),
    ("coarse", "too coarse"),
    ("few", "too coarse"),
    ("notype", "no 'type'"),
])
def test_bad_profiles_raise_scene_errors_naming_the_file(tmp_path, case, match):
    S = np.linspace(-70, 60, 1301)
    F = s1002_F(S)
    p = tmp_path / f"{case}.csv"
    if case == "malformed":
        p.write_text("y,z\n0,0\n1,abc\n")
    elif case == "reversal":
        S2 = S.copy()
        S2[600:605] = S2[600:605][::-1]
        np.savetxt(p, np.column_stack([S2, F]), delimiter=",")
    elif case == "gap":
        keep = (S < 10) | (S > 20)
        np.savetxt(p, np.column_stack([S[keep], F[keep]]), delimiter=",")
    elif case == "spike":
        F2 = F.copy()
        F2[700] += 1.0
        np.savetxt(p, np.column_stack([S, F2]), delimiter=",")
    elif case == "coarse":
        S3 = np.linspace(-70, 60, 60)
        np.savetxt(p, np.column_stack([S3, s1002_F(S3)]), delimiter=",")
    elif case == "few":
        np.savetxt(p, np.column_stack([[-1, 0, 1], [0, 0, 0]]), delimiter=",")
    elif case == "notype":
        p = tmp_path / "notype.prw"
        p.write_text("spline.begin\n point.begin\n 0 0\n point.end\nspline.end\n")
    with pytest.raises(ProfileError, match=match) as info:
        read_profile(p, "wheel")
    assert str(p) in str(info.value)
    assert isinstance(info.value, InputError)  # an input error of its own (exit 2), not a scene error


def test_rail_reading_keeps_the_head_and_allows_an_undercut(tmp_path):
    """A full rail contour that turns back below the head (undercut) is cut to the head; one
    that turns back above the gauge point is refused."""
    y, z = standard.e60_points(0.1)
    # close the contour under the head: points going back inward at 36 mm depth (not single-valued)
    yb = np.linspace(y[-1], 20.0, 50)
    ok = np.column_stack([np.concatenate([y, yb]), np.concatenate([z, np.full(50, 37.5)])])
    np.savetxt(tmp_path / "r.csv", ok, delimiter=",")
    r = read_profile(tmp_path / "r.csv", "rail")
    assert np.allclose(r(np.array([-0.02, 0.0, 0.02])), rail_60e1()(np.array([-0.02, 0.0, 0.02])), atol=1e-7)
    y2 = y.copy()
    bad = (z > 5) & (z < 6) & (y < 0)
    y2[bad] = y2[bad][::-1]
    np.savetxt(tmp_path / "bad.csv", np.column_stack([y2, z]), delimiter=",")
    with pytest.raises(ProfileError, match="bad.csv.*not single-valued"):
        read_profile(tmp_path / "bad.csv", "rail")


def test_make_profile_requires_increasing_y_and_smoothing_option():
    y = np.linspace(-0.03, 0.03, 601)
    z = y**2 / (2 * 0.3)
    rng = np.random.default_rng(1)
    p = make_profile(y, z + rng.normal(0, 2e-6, y.size), "rail", "noisy", smoothing=1e-7)
    # smoothing recovers the R300 curvature from 2 um noise (the interpolating spline: 10x off)
    assert np.allclose(p.curvature(np.array([-0.01, 0.0, 0.01])), 1 / 0.3, rtol=0.05)
    with pytest.raises(ProfileError, match="not single-valued"):
        make_profile(np.r_[y[:300], y[299:]], np.r_[z[:300], z[299:] + 1e-4], "wheel", "dup")
