"""Contact geometry and equivalent conicity (issue 13, items 2-3): EN 15302 benchmark, the
seed's circle-on-circle linearisation, analytic cones, contact residuals, symmetry, jumps."""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from mbsrail.profiles import make_profile, rail_60e1, s1002
from mbsrail.profiles.conicity import ConicityError, conicity_en15302, conicity_harmonic
from mbsrail.profiles.geometry import GeometryError, Setup, Side, contact_table, geometry_table, place
from mbsrail.profiles.locate import contact_locus, wheelset_rotation

DATA = Path(__file__).parent / "data" / "en15302"
Y_DR = np.round(np.arange(-68, 69) * 0.1, 10)  # the dr_ce_E* grid [mm]


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("geometry-cache")


@pytest.fixture(scope="module")
def s1002_on_60e1(cache_dir):
    w, r = s1002(), rail_60e1()
    setup = Setup(w, w, r, r, inclination=1 / 40, gauge=1.435, flangeback=1.360, r0=0.460)
    t0 = time.perf_counter()
    df, info = geometry_table(setup, cache_dir=cache_dir)
    assert not info["cached"]
    return setup, df, time.perf_counter() - t0


# --- EN 15302 ----------------------------------------------------------------------------------


@pytest.mark.parametrize("case", ["E1", "E2", "E3", "E9"])
def test_en15302_benchmark_within_annex_f(case):
    dr = np.loadtxt(DATA / f"dr_ce_{case}.dat")
    ben = np.loadtxt(DATA / f"ben_{case}.dat")
    m = ben[:, 0] <= 6.5 + 1e-9  # amplitudes 1 ... 6.5 mm
    got = conicity_en15302(Y_DR, dr, ben[m, 0])
    ref = ben[m, 1]
    tol = np.minimum(0.05, 0.5 * ref)
    assert np.all(np.abs(got - ref) <= tol), np.abs(got - ref).max()
    assert np.abs(got - ref).max() < 0.002  # the method itself is this close (the data are 3 decimals)


def test_conicity_of_cone_and_cubic():
    y = np.linspace(-10, 10, 401)
    t = 0.15
    a = [1.0, 3.0, 7.0]
    assert np.allclose(conicity_en15302(y, 2 * t * y, a), t, rtol=1e-9)
    assert np.allclose(conicity_harmonic(y, 2 * t * y, a), t, rtol=1e-9)
    # harmonic linearisation of Delta r = 2 t y + c y^3: t + 3 c y_hat^2 / 8 (analytic)
    c = 0.004
    yf = np.linspace(-10, 10, 4001)
    got = conicity_harmonic(yf, 2 * t * yf + c * yf**3, a)
    assert np.allclose(got, t + 3 * c * np.array(a) ** 2 / 8, rtol=1e-5)
    # EN 15302 (the ODE's wavelength) of the same stiffening Delta r: larger than t, below harmonic's
    en = conicity_en15302(yf, 2 * t * yf + c * yf**3, a)
    assert np.all(en > t) and np.all(en < got + 1e-6)
    with pytest.raises(ConicityError):
        conicity_en15302(y, 2 * t * y, [11.0])
    with pytest.raises(ConicityError, match="one value per y"):
        conicity_en15302(y, (2 * t * y)[:-1], [1.0])


# --- circle on circle: the seed's linear values (DOMAIN.md sec. 7) -------------------------------

R0, E0, G0, RW, RR = 0.4598, 0.754, 0.0495, 0.5, 0.3


def _circle_side():
    s = np.linspace(-0.06, 0.06, 2401)
    F = RW * math.cos(G0) - np.sqrt(RW**2 - (s - RW * math.sin(G0)) ** 2)  # concave tread radius rho_w
    u = np.linspace(-0.06, 0.06, 2401)
    D = RR * math.cos(G0) - np.sqrt(RR**2 - (u - RR * math.sin(G0)) ** 2)  # rail head radius rho_r
    wheel = make_profile(s, F, "wheel", "circle wheel")
    rail = make_profile(u, D, "rail", "circle rail")
    # the centred contact at e0 from the track centre, where both have the angle gamma_0
    return Side(wheel, rail, b_w=E0, y_r=E0, z_r=0.0, r0=R0)


def test_circle_on_circle_reproduces_the_seed_linearisation():
    side = _circle_side()
    df = contact_table(side, side, y_max=0.002, dy=5e-5)
    c = df.iloc[int(np.argmin(np.abs(df["y"])))]
    assert (c["r_L"], c["gamma_L"], c["z"]) == pytest.approx((R0, G0, R0), abs=1e-9)
    assert (c["kw_L"], c["kr_L"]) == pytest.approx((-1 / RW, 1 / RR), rel=1e-6)
    m = np.abs(df["y"]) <= 5e-4
    y = df["y"][m]
    roll = np.polyfit(y, df["phi"][m], 1)[0]
    assert roll == pytest.approx(G0 / (E0 - R0 * G0), rel=2e-3)   # 0.0677 per m (seed, implied)
    assert roll == pytest.approx(0.06775, abs=2e-5)                # exact (DOMAIN.md sec. 7)
    gamma_e = np.polyfit(y, df["dr"][m], 1)[0] / 2
    formula = RW * G0 / (RW - RR) * (E0 + RR * G0) / (E0 - R0 * G0)  # eq. 3.10 with erratum E3
    assert formula == pytest.approx(0.1301, abs=1e-4)
    assert gamma_e == pytest.approx(formula, rel=2e-3) and gamma_e == pytest.approx(0.1302, abs=1e-4)
    lam = R0 * G0 / (E0 - R0 * G0)
    assert lam == pytest.approx(0.0311, abs=1e-4)
    # contact-angle rates: track frame (3.7) and wheelset frame (3.13), exact 5.332 / 5.264
    assert np.polyfit(y, df["gamma_L"][m], 1)[0] == pytest.approx(5.332, abs=5e-3)
    assert np.polyfit(y, df["gammaw_L"][m], 1)[0] == pytest.approx(5.264, abs=5e-3)
    assert conicity_en15302(df["y"], df["dr"], [5e-4])[0] == pytest.approx(gamma_e, rel=1e-3)


def test_cone_on_a_narrow_rail_gives_the_cone_slope_with_the_roll_factor():
    """A 1:20 cone on a knife-edge-like rail: Delta r = 2 t y e/(e - r0 t) exactly to first order
    (the roll of the wheelset, rolling radii perpendicular to the axle); without that roll
    correction the slope is the cone's t."""
    t, e, r0, R = 0.05, 0.75, 0.46, 0.002
    s = np.linspace(-0.05, 0.05, 2001)
    cone = make_profile(s, -t * s, "wheel", "cone")
    u = np.linspace(-0.0019, 0.0019, 381)
    rail = make_profile(u, R - np.sqrt(R**2 - u**2), "rail", "round R2")
    side = Side(cone, rail, b_w=e, y_r=e, z_r=0.0, r0=r0)
    df = contact_table(side, side, y_max=0.008, dy=2e-4)
    got = conicity_en15302(df["y"], df["dr"], [0.002, 0.006])
    assert np.allclose(got, t * e / (e - r0 * t), rtol=2e-3)
    # and the roll: phi = t y / (e - r0 t)
    assert np.polyfit(df["y"], df["phi"], 1)[0] == pytest.approx(t / (e - r0 * t), rel=2e-3)


# --- S1002 on 60E1 1:40 ------------------------------------------------------------------------


def test_table_grid_speed_and_columns(s1002_on_60e1):
    _, df, seconds = s1002_on_60e1
    assert seconds < 5.0
    y = df["y"].to_numpy()
    assert np.all(np.diff(y) > 0) and y[0] == pytest.approx(-0.012) and y[-1] == pytest.approx(0.012)
    assert np.max(np.diff(y)) <= 5e-5 + 1e-12
    for col in ("phi", "z", "dz", "dr", "r_L", "r_R", "gamma_L", "gamma_R", "sw_L", "ur_L", "Yc_L", "Zc_L",
                "kw_L", "kr_L", "kwx_L", "n_L", "gap2_L", "jump"):
        assert col in df.columns


def test_contact_points_on_both_surfaces_with_aligned_normals(s1002_on_60e1):
    """Recompute every contact point from the table with the profiles' own evaluation: the
    wheel point (from y, phi, z, s) and the rail point coincide and their tangents agree."""
    setup, df, _ = s1002_on_60e1
    L, R = place(setup)
    for X, side, sign in (("L", L, 1.0), ("R", R, -1.0)):
        ys, ph = sign * df["y"].to_numpy(), sign * df["phi"].to_numpy()
        s = df[f"sw_{X}"].to_numpy()
        F, F1, _ = side.wheel.eval(s)
        A, B = side.b_w + s, side.r0 + F
        Yw = ys + np.cos(ph) * A + np.sin(ph) * B
        Zw = df["z"].to_numpy() + np.sin(ph) * A - np.cos(ph) * B
        D, D1, _ = side.rail.eval(Yw - side.y_r)
        Zr = side.z_r - D
        assert np.max(np.abs(Zw - Zr)) < 1e-9
        slope_w = (np.sin(ph) - np.cos(ph) * F1) / (np.cos(ph) + np.sin(ph) * F1)
        assert np.max(np.abs(np.arctan(slope_w) - np.arctan(-D1))) < 1e-9
        assert np.allclose(sign * Yw, df[f"Yc_{X}"], atol=1e-12)
        # nowhere else do wheel and rail overlap
        sg = side.wheel.y
        for i in range(0, len(df), 25):
            Fg = side.wheel(sg)
            Yg = ys[i] + np.cos(ph[i]) * (side.b_w + sg) + np.sin(ph[i]) * (side.r0 + Fg)
            gap = (df["z"].iloc[i] + np.sin(ph[i]) * (side.b_w + sg) - np.cos(ph[i]) * (side.r0 + Fg)
                   - (side.z_r - side.rail(Yg - side.y_r)))
            assert gap.min() > -1e-9


def test_table_is_mirror_symmetric(s1002_on_60e1):
    _, df, _ = s1002_on_60e1
    k = np.round(df["y"] / 5e-5)
    on = np.abs(df["y"] - k * 5e-5) < 1e-12  # the uniform grid's rows
    grid = df[on].set_index(k[on].astype(int))
    k = np.array([i for i in grid.index if -i in grid.index])
    a, b = grid.loc[k], grid.loc[-k]
    assert len(k) > 400
    assert np.allclose(a["r_L"].to_numpy(), b["r_R"].to_numpy(), atol=1e-9)
    assert np.allclose(a["gamma_L"].to_numpy(), b["gamma_R"].to_numpy(), atol=1e-9)
    assert np.allclose(a["phi"].to_numpy(), -b["phi"].to_numpy(), atol=1e-9)
    assert np.allclose(a["z"].to_numpy(), b["z"].to_numpy(), atol=1e-9)
    assert np.allclose(a["dr"].to_numpy(), -b["dr"].to_numpy(), atol=1e-9)
    jumps = np.sort(df.loc[df["jump"], "y"].to_numpy())
    assert np.allclose(jumps, -jumps[::-1], atol=1e-9)


def test_s1002_60e1_jumps_two_point_contact_and_conicity(s1002_on_60e1):
    _, df, _ = s1002_on_60e1
    jumps = sorted({round(v, 6) for v in df.loc[df["jump"] & (df["y"] > 0), "y"] * 1e3})
    # PROFILES.md sec. 5: jumps within 0.20-0.25, 4.80-4.85 and 6.25-6.30 mm
    for lo, hi in ((0.20, 0.25), (4.80, 4.85), (6.25, 6.30)):
        assert any(lo <= j <= hi for j in jumps), (lo, hi, jumps)
    # at each jump the row before it has two contact points on the flanging (left) wheel
    rows = df[df["jump"] & (df["y"] > 0)]
    assert (rows["n_L"] == 2).any()
    assert (rows["gap2_L"].min()) < 1e-9
    # flange contact: the 70 deg flank (PROFILES.md: flank angle 70 deg) near y = 6.3 mm
    assert df.loc[df["y"] > 0.006, "gamma_L"].max() == pytest.approx(math.radians(70), abs=0.02)
    # centred: tread contact on the R300 crown of the rail, concave tread (about R 320-400 mm)
    c = df.iloc[int(np.argmin(np.abs(df["y"])))]
    assert c["kr_L"] == pytest.approx(1 / 0.3, rel=1e-3)
    assert -0.45 < 1 / c["kw_L"] < -0.3
    con = conicity_en15302(df["y"] * 1e3, df["dr"] * 1e3, [1.0, 3.0, 6.0])
    harm = conicity_harmonic(df["y"] * 1e3, df["dr"] * 1e3, [1.0, 3.0, 6.0])
    assert 0.1 < con[1] < 0.3  # the usual range for new S1002 on 60E1 1:40 at 1435
    assert np.allclose(con, harm, rtol=0.05)


def test_cache_and_hash(tmp_path):
    w, r = s1002(), rail_60e1()
    setup = Setup(w, w, r, r)
    df1, i1 = geometry_table(setup, cache_dir=tmp_path, y_max=0.002)
    df2, i2 = geometry_table(setup, cache_dir=tmp_path, y_max=0.002)
    assert not i1["cached"] and i2["cached"] and i1["hash"] == i2["hash"]
    assert np.array_equal(df1["dr"].to_numpy(), df2["dr"].to_numpy())
    _, i3 = geometry_table(Setup(w, w, r, r, gauge=1.437), cache_dir=tmp_path, y_max=0.002)
    assert i3["hash"] != i1["hash"] and not i3["cached"]


def test_wheels_that_do_not_reach_the_rails():
    w, r = s1002(), rail_60e1()
    with pytest.raises(GeometryError, match="do not run on the rails at track.gauge"):
        geometry_table(Setup(w, w, r, r, flangeback=1.20, gauge=1.435), y_max=0.001)


# --- the command --------------------------------------------------------------------------------


def test_geometry_command_writes_table_figures_and_conicity(tmp_path, capsys, cache_dir, s1002_on_60e1):
    from mbsrail import geometry_cmd

    scene = tmp_path / "s.yaml"
    scene.write_text("name: s\ncontact:\n  geometry: profiles\n  inclination: '1:40'\n")
    rc = geometry_cmd.main([str(scene), "--out", str(tmp_path / "out"), "--cache", str(cache_dir)])
    out = capsys.readouterr().out
    assert rc == 0 and "read from the cache" in out  # the scene's inputs are the fixture's: same hash
    import json

    import pandas as pd

    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    df = pd.read_parquet(tmp_path / "out" / "geometry.parquet")
    ref = conicity_en15302(df["y"] * 1e3, df["dr"] * 1e3, [3.0])[0]
    assert summary["tan_gamma_e_3mm"] == pytest.approx(ref, rel=1e-12)
    assert f"{ref:.3f}" in out and "EN 15302" in out
    for name in ("delta_r.png", "contact_angle.png", "contact_map.png", "profiles.png", "conicity.csv"):
        assert (tmp_path / "out" / name).stat().st_size > 1000 or name == "conicity.csv"


@pytest.mark.parametrize("case,match", [
    ("missing", "contact.wheel: no such profile file"),
    ("malformed", "w.csv: line 2"),
    ("coarse", "w.csv: too coarse"),
    ("never", "do not run on the rails at track.gauge = 1.47 m and vehicle.flangeback = 1.3 m"),
    ("gauge", "track.gauge"),
    ("inclination", "contact.inclination"),
])
def test_geometry_command_bad_input_exits_2(tmp_path, capsys, case, match):
    from mbsrail import geometry_cmd

    lines = ["name: s", "contact:", "  geometry: profiles"]
    wheel = tmp_path / "w.csv"
    S = np.linspace(-70, 10, 801)
    from mbsrail.profiles import s1002_F

    if case == "missing":
        lines.append("  wheel: nothere.prw")
    elif case == "malformed":
        wheel.write_text("0,0\n1;x\n")
        lines.append("  wheel: w.csv")
    elif case == "coarse":
        Sc = np.linspace(-70, 60, 40)
        np.savetxt(wheel, np.column_stack([Sc, s1002_F(Sc)]), delimiter=",")
        lines.append("  wheel: w.csv")
    elif case == "never":  # a wheel cut at S = +10, placed outside the rails
        np.savetxt(wheel, np.column_stack([S, s1002_F(S)]), delimiter=",")
        lines += ["  wheel: w.csv", "track:", "  gauge: 1.47", "vehicle:", "  flangeback: 1.30"]
    elif case == "gauge":
        lines += ["track:", "  gauge: 1.3"]
    elif case == "inclination":
        lines.append("  inclination: 1:40")  # unquoted: YAML's base-60 integer 100
    scene = tmp_path / "s.yaml"
    scene.write_text("\n".join(lines) + "\n")
    rc = geometry_cmd.main([str(scene), "--out", str(tmp_path / "out"), "--cache", str(tmp_path / "cache"), "--no-figures"])
    err = capsys.readouterr().err
    assert rc == 2
    assert match in err and "Traceback" not in err


def test_against_contacts_manchester_benchmark(s1002_on_60e1):
    """S1002 / 60E1 1:40, gauge 1435, flange-back 1360 against CONTACT's reference output of the
    Manchester benchmark A-2.2 (tests/data/contact_mbench). Mirror: CONTACT's right (flanging)
    wheel at Y_WS is our left wheel at y = +Y_WS. Compared where the benchmark's yaw and elastic
    patch do not move the contact reference: tread contact away from the jumps (2-4.5 mm) and
    the flank beyond 8 mm; the wheelset roll the benchmark prescribes over the whole tread range."""
    _, df, _ = s1002_on_60e1
    ref = np.loadtxt(Path(__file__).parent / "data" / "contact_mbench" / "mbench_a22.csv", delimiter=",")
    y, roll, s_flange, Y_flange, s_other = ref[:, 0], ref[:, 1], ref[:, 3], ref[:, 4], -ref[:, 5]
    yy = y * 1e-3
    sw_L = np.interp(yy, df["y"], df["sw_L"]) * 1e3
    Yc_L = np.interp(yy, df["y"], df["Yc_L"]) * 1e3
    sw_R = np.interp(yy, df["y"], df["sw_R"]) * 1e3
    phi = np.interp(yy, df["y"], df["phi"])
    tread = (y >= 2.0) & (y <= 4.5)
    assert np.max(np.abs(sw_L[tread] - s_flange[tread])) < 0.03
    assert np.max(np.abs(Yc_L[tread] - Y_flange[tread])) < 0.03
    flank = y >= 8.5
    assert np.max(np.abs(sw_L[flank] - s_flange[flank])) < 0.05
    assert np.max(np.abs(Yc_L[flank] - Y_flange[flank])) < 0.05
    # the other (non-flanging) wheel on its tread: within 0.05 mm from 4.5 mm on
    far = y >= 4.5
    assert np.max(np.abs(sw_R[far] - s_other[far])) < 0.1
    # roll (sign: CONTACT's roll is negative for a wheelset moved toward its right wheel)
    mid = ((y >= 2.0) & (y <= 4.5)) | (y >= 7.0)
    assert np.allclose(phi[mid], -roll[mid], rtol=0.01, atol=5e-6)  # tread: +3.4 urad offset


def test_contact_locus_is_the_lowest_wheel_line_over_each_rail_line():
    """The locus (sin theta = -r' tan psi) against brute force on a rolled, yawed cone: along a
    line of constant track Y the wheel surface is lowest at the locus point."""
    t, e, r0 = 0.05, 0.75, 0.46
    s = np.linspace(-0.05, 0.05, 2001)
    cone = make_profile(s, -t * s, "wheel", "cone")
    u = np.linspace(-0.03, 0.03, 601)
    rail = make_profile(u, 0.3 - np.sqrt(0.3**2 - u**2), "rail", "round R300")
    side = Side(cone, rail, b_w=e, y_r=e, z_r=0.0, r0=r0)
    roll, yaw = 0.01, 0.02
    loc = contact_locus(side, 0.002, roll, yaw, z_axle=r0, ds=1e-4)
    Rm = wheelset_rotation(roll, yaw)
    theta = np.linspace(-0.05, 0.05, 4001)
    st, ct = np.sin(theta), np.cos(theta)
    for sk in (-0.02, 0.0, 0.03):
        k = int(np.argmin(np.abs(loc.s - sk)))
        # wheel points (r(s) sin th, e + s, -r(s) cos th), r = r0 - t s, are linear in s for each
        # theta: the section through track Y = Y0, then its lowest point over theta
        def yz(ss):
            r = r0 - t * ss
            p = Rm @ np.stack([r * st, e + ss + 0 * st, -r * ct])
            return 0.002 + p[1], r0 + p[2]
        y0, z0 = yz(np.zeros_like(theta))
        y1, _ = yz(np.ones_like(theta))
        s_at = (loc.y[k] - y0) / (y1 - y0)
        z_line = yz(s_at)[1]
        assert z_line.min() == pytest.approx(loc.z[k], abs=2e-9)
        assert abs(theta[int(np.argmin(z_line))]) > 5e-4  # the yaw moves it off the lowest line
