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
from mbsrail.profiles.contact_table import GeometryError, Setup, Side, contact_table, geometry_table, place
from mbsrail.profiles.locate import contact_locus, locate_contact, wheelset_rotation

DATA = Path(__file__).resolve().parents[1] / "data" / "en15302"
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
    _, df, _seconds = s1002_on_60e1  # its time is not asserted: a loaded machine took 5.5 s (speed is benchmarked, not tested)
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
    from mbsrail.commands import geometry as geometry_cmd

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
    from mbsrail.commands import geometry as geometry_cmd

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


# --- CONTACT's Manchester benchmark A-2.2 (tests/data/contact_mbench) ---------------------------

MBENCH = Path(__file__).resolve().parents[1] / "data" / "contact_mbench" / "mbench_a22.csv"
JUMP_HALF_WIDTH = 0.25  # [mm] a benchmark case this close to a jump of our table is "inside a jump"


def _mbench_pose(c):
    """CONTACT's pose of one wheel (a row of mbench_a22.csv) in locate's side frame [m, rad], and
    the sign that maps side-frame y back to CONTACT's track y (+1 right wheel, -1 left)."""
    sg = 1.0 if c.wheel == "right" else -1.0
    return sg, sg * c.y_ws * 1e-3, -sg * c.roll_ws, sg * c.yaw_ws


@pytest.fixture(scope="module")
def mbench(s1002_on_60e1):
    """The reference rows, our located patches for each (same order) and the seconds it took.
    CONTACT's right (flanging) wheel is our left side (the table's +y), its left wheel our right."""
    import pandas as pd

    setup, _, _ = s1002_on_60e1
    L, R = place(setup)
    ref = pd.read_csv(MBENCH)
    t0 = time.perf_counter()
    located = []
    for c in ref.itertuples():
        _, y, roll, yaw = _mbench_pose(c)
        located.append(locate_contact(L if c.wheel == "right" else R, y, roll, yaw, (c.z_ws - c.z_ws0) * 1e-3))
    return ref, located, time.perf_counter() - t0


def _table(rows, names):
    return "\n" + "\n".join(" ".join(f"{v:9.4f}" if isinstance(v, float) else f"{v!s:>6}" for v in r)
                            for r in rows) + "\n" + " ".join(names)


def test_contact_reference_location_against_contacts_manchester_benchmark(s1002_on_60e1, mbench):
    """S1002 / 60E1 1:40, gauge 1435, flange-back 1360 against CONTACT's own reference output of
    the Manchester benchmark A-2.2: the contact reference location YCP(TR), YCP(W) (and XCP,
    ZCP, DELTCP) of both wheels in all 21 cases, within 0.03 mm.

    What is compared (tests/data/contact_mbench/README.md has the sources): CONTACT's reference is
    not the rigid point of minimum gap but the centre of the interpenetration at the wheelset's
    actual position, each lateral row weighted by pen^(5/2) (the squared gap integrated along x),
    regions within D_SEP = 8 mm combined, on the contact locus of the *yawed* wheel, at the
    benchmark's prescribed Y_WS, ROLL_WS, YAW_WS (mbsrail.profiles.locate.locate_contact).

    The approach is a benchmark input, not fitted: Z_WS - z_ws0 of the .ref_out, per case and
    wheel (the converged height minus the height of the Newton iteration's first line, at first
    touch). Both are printed with 4 decimals, so the approach is known to +-1e-4 mm; where the
    patch is near-conformal (y = 0, the flanging wheel at 0.5) or made of two regions (5.0) that
    moves YCP by 0.014-0.023 mm, and these are the cases with the largest residuals (0.007-0.015
    mm). Without the yaw the references would be up to 0.11 mm off (the flange cases, YCP(W)),
    and at 5.0 the two regions would no longer be combined (two patches, the first 9.6 mm off);
    with pen^(3/2) (CONTACT's linear gap weight) y = 0, 0.5 and 5.0 would be 0.7-1.3 mm off
    (measured).

    "Inside a jump" (a case within 0.25 mm of a contact jump of our rigid table, or with more than
    one interpenetration region): y = 0, 5.0 and 6.5 mm (asserted in the rigid-table test). No
    case needs excluding here: all 21 cases of both wheels meet 0.03 mm.

    Delta r: the .ref_out reports no rolling radius; the nearest quantity is ZCP(W), the reference
    point's radius offset on the wheel. Its right-minus-left difference (a Delta r at the
    reference points) agrees within 0.005 mm in all cases. The heights at first touch (z_ws0)
    check our placement of the profiles (gauge point, flange back, inclination) in 42 poses."""
    ref, located, _seconds = mbench  # its time is not asserted either (speed is benchmarked, not tested)
    r0 = s1002_on_60e1[0].r0  # CONTACT's Z_WS is r_nom minus the axle height above the rail tops
    rows, worst = [], {}
    for c, loc in zip(ref.itertuples(), located):
        sg = 1.0 if c.wheel == "right" else -1.0
        assert len(loc.patches) == 1  # as CONTACT: "1 CONTACT PATCH" in every case
        p = loc.patches[0]
        d = {
            "YCP(TR)": sg * p.y * 1e3 - c.ycp_tr, "YCP(W)": sg * p.sw * 1e3 - c.ycp_w,
            "XCP(TR)": p.x * 1e3 - c.xcp_tr, "XCP(W)": p.xw * 1e3 - c.xcp_w,
            "ZCP(TR)": -p.z * 1e3 - c.zcp_tr, "ZCP(W)": p.zw * 1e3 - c.zcp_w,
            "DELTCP": -sg * p.gamma - c.deltcp_tr, "z_ws0": (r0 - loc.z_axle_touch) * 1e3 - c.z_ws0,
        }
        rows.append((c.case, c.wheel, c.y_ws, *d.values()))
        for k, v in d.items():
            worst[k] = max(worst.get(k, 0.0), abs(v))
        # two interpenetration regions (tread and flange root) combined into one patch only here
        assert loc.regions == (2 if (c.wheel, c.case) == ("right", 11) else 1), (c.wheel, c.case)
    msg = _table(rows, ["case", "wheel", "y", *d])
    for k, tol in (("YCP(TR)", 0.03), ("YCP(W)", 0.03), ("XCP(TR)", 0.03), ("XCP(W)", 0.03),
                   ("ZCP(TR)", 0.005), ("ZCP(W)", 0.005), ("DELTCP", 1e-3), ("z_ws0", 1e-3)):
        assert worst[k] < tol, (k, worst[k], msg)
    # Delta r at the reference points: right (flanging) minus left
    zw = {(c.wheel, c.case): loc.patches[0].zw * 1e3 for c, loc in zip(ref.itertuples(), located)}
    zref = {(c.wheel, c.case): c.zcp_w for c in ref.itertuples()}
    ddr = [abs((zw["right", k] - zw["left", k]) - (zref["right", k] - zref["left", k])) for k in range(1, 22)]
    assert max(ddr) < 0.005, ddr


def test_rigid_table_against_contacts_manchester_benchmark(s1002_on_60e1, mbench):
    """Our rigid table (min-gap point, the table's own roll, no yaw, no approach) against the same
    reference, where that makes sense.

    1. The table is locate's rigid limit: at each benchmark y, the contact locus without yaw at
       the table's own roll and axle height touches the rail (gap 0) at the table's contact point.
    2. "Inside a jump": the cases within 0.25 mm of a jump of the table (0.21, 4.85, 6.25 mm) or
       with more than one interpenetration region: y = 0, 5.0 and 6.5 mm.
    3. The jumps are CONTACT's: the flanging wheel's reference moves by more than 5 mm between
       two neighbouring cases exactly three times, 0 -> 0.5 (7.9 mm), 4.5 -> 5.0 (11.3) and
       6.0 -> 6.5 (9.1), and each of these intervals holds one jump of the table, none other.
    4. The table's roll is the prescribed ROLL_WS within 1 % outside the jumps, on the tread
       (2-4.5 mm) and on the flank (from 7 mm).

    The rigid contact *positions* are not compared with CONTACT's: there is no case where they
    should agree. On the wheel profile (S), CONTACT minus our table is the sum of three terms,
    measured with locate_contact: the weighted centre at the approach (flanging wheel y = 0:
    -1.39 mm, 0.5: +2.48, 1.0: +0.32, 2-4.5: -0.002 ... -0.09; the other wheel -0.41 ... -0.10
    from 0.5 to 4.5), the yaw (+0.002 ... +0.10 on the treads, -0.05 ... -0.11 on the flank) and
    the prescribed instead of the table's roll (up to 0.07). The former bounds on the table (the
    flanging tread 2-4.5 mm within 0.03 mm, its flank from 8.5 mm within 0.05) held because the
    centre and yaw terms (tread) or the yaw and roll terms (flank) partly cancel; they are gone.
    locate_contact, with all three, meets 0.03 mm everywhere (the test above)."""
    setup, df, _ = s1002_on_60e1
    ref, located, _ = mbench
    L, R = place(setup)
    right = ref[ref["wheel"] == "right"].reset_index(drop=True)
    y = right["y_ws"].to_numpy()
    # 1. the rigid limit, at the table rows nearest the benchmark y (within 5e-5 m)
    ds = 1e-5
    for yk in y * 1e-3:
        row = df.iloc[int(np.argmin(np.abs(df["y"].to_numpy() - yk)))]
        for X, side, sg in (("L", L, 1.0), ("R", R, -1.0)):
            loc = contact_locus(side, sg * row["y"], sg * row["phi"], 0.0, row["z"], ds=ds)
            j = int(np.argmin(loc.gap))
            assert abs(loc.gap[j]) < 2e-8 and abs(loc.s[j] - row[f"sw_{X}"]) <= 0.75 * ds, (yk, X)
    # 2. inside a jump
    jumps = np.unique(np.round(df.loc[df["jump"] & (df["y"] > 0), "y"].to_numpy() * 1e3, 6))
    near = np.array([np.min(np.abs(jumps - v)) <= JUMP_HALF_WIDTH for v in y])
    multi = np.array([any(loc.regions > 1 for c, loc in zip(ref.itertuples(), located) if c.case == k)
                      for k in right["case"]])
    inside = near | multi
    assert list(y[inside]) == [0.0, 5.0, 6.5], (jumps, y[inside])
    # 3. the table's jumps where CONTACT's reference jumps
    moves = np.abs(np.diff(right["ycp_w"].to_numpy()))
    big = np.flatnonzero(moves > 5.0)
    assert list(y[big]) == [0.0, 4.5, 6.0], moves
    held = [int(np.sum((jumps > y[i]) & (jumps < y[i + 1]))) for i in big]
    assert held == [1, 1, 1] and len(jumps[jumps <= y[-1]]) == 3, jumps
    # 4. roll (sign: CONTACT's roll is negative for a wheelset moved toward its right wheel)
    phi = np.interp(y * 1e-3, df["y"], df["phi"])
    mid = ~inside & (((y >= 2.0) & (y <= 4.5)) | (y >= 7.0))
    assert np.allclose(phi[mid], -right["roll_ws"].to_numpy()[mid], rtol=0.01, atol=5e-6)  # tread: +3.4 urad


def test_locate_separates_and_combines_regions(mbench):
    """At y = 5.0 mm the flanging wheel interpenetrates the rail at the tread and at the flange
    root; D_SEP = 8 mm (the benchmark) makes them one patch whose centre is the two regions'
    centres averaged with their weights; D_SEP = 1 mm keeps them apart, field side first."""
    ref, located, _ = mbench
    c = next(r for r in ref.itertuples() if r.wheel == "right" and r.case == 11)
    _, y, roll, yaw = _mbench_pose(c)
    setup = Setup(s1002(), s1002(), rail_60e1(), rail_60e1())
    L, _ = place(setup)
    both = locate_contact(L, y, roll, yaw, (c.z_ws - c.z_ws0) * 1e-3, d_sep=1e-3)
    assert both.regions == 2 and len(both.patches) == 2
    a, b = both.patches
    assert a.y > b.y and a.regions == b.regions == 1  # tread (field side) first, then the flange root
    one = next(loc for r, loc in zip(ref.itertuples(), located) if r.wheel == "right" and r.case == 11).patches[0]
    assert one.regions == 2
    assert one.weight == pytest.approx(a.weight + b.weight, rel=1e-12)
    assert one.y == pytest.approx((a.y * a.weight + b.y * b.weight) / (a.weight + b.weight), abs=1e-12)
    assert b.weight > 5 * a.weight  # the flange root dominates: 727.1 of CONTACT's 737-726 mm span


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
