#!/usr/bin/env python3
"""The curving numbers the README and the docs quote, measured again (issue 19).

    python tools/dev.py exec python tools/curving_numbers.py [--exudyn] [--crosscheck] [--drive] [--profiles] [--front]

- the seed's vehicle in steady curving (mbsrail.steady_curving) at 600, 1200 and 3000 m: the
  leading wheelset's angle of attack, the largest wear number T gamma and the flange force;
- the sizes the docs quote of the curve model's approximations (docs/guide/curves.md): the
  frame's yaw rate against the conicity's spin, the error of the suspension offsets (exact, and
  with kappa linear between the bodies as until issue 19's tight curve; against quadrature), the
  total wheel load the model keeps at 2 Q0, and the share of the preloaded elements' couples in
  the wheel-load moment;
- the second-order terms between the carbody and its bogies at 300 m and 1200 m (the heave, the
  CoM's radius, the frames' second-order roll);
- with --exudyn, the Exudyn engine (its bodies moving along the curve in inertial coordinates)
  started at the quasi-static state in 1200 m / 120 mm / 160 km/h and 300 m / 150 mm / 70 km/h
  curves: how far from it the carbody's and a bogie's roll and sway settle after 4 s (the
  reference engine holds the state to rounding), a minute or two;
- with --crosscheck, the cross-check's curve check (mbsrail.commands.crosscheck.curve_check)
  through 80 m Bloss and clothoid transitions and a 40 m Bloss one into 1200 m / 120 mm at
  160 km/h, 4 s, at 1 ms and 2.5 ms steps: the worst mean and r.m.s. differences (minutes);
- with --drive, the same check through the 80 m clothoid at 1 ms with the Exudyn route tree's
  large-mass drive (mbsrail.engines._exudyn_route.DRIVE) at 100 (its value), 400 and 1000 rad/s:
  the r.m.s. difference and where it is largest (a minute or two);
- with --profiles, quasi-static curving on S1002 / 60E1 over a grid of 24 cases: how many have a
  steady state with Newton alone and with the pseudo-transient fallback (a minute);
- with --front, the design scenes/designs/stability_curving.yaml (NSGA-II, 601 evaluations,
  serial: some minutes) and the two ends of its Pareto front with the reference vehicle.
Prints the machine and the date.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from scipy.integrate import quad  # noqa: E402

import mbsrail  # noqa: E402
from mbsrail.analyses import curving as cv  # noqa: E402
from mbsrail.commands.crosscheck import curve_check  # noqa: E402
from mbsrail.model import build_model  # noqa: E402
from mbsrail.physics import route as rt  # noqa: E402

REF = ROOT / "scenes" / "ref.yaml"

# (radius m, cant m, speed km/h): a cant deficiency of 60-90 mm, as a line would be laid out
CASES = ((600.0, 0.15, 110.0), (1200.0, 0.12, 160.0), (3000.0, 0.05, 160.0))


def linear_offsets(x, k_ref, dk_ref, k_end, dk_end):
    """(Y, Theta) with kappa linear between s_ref and s_ref + x: the reference engine's offsets
    until issue 19's tight curve (mbsrail.physics.route.frame_offsets integrates them exactly now)."""
    return x * x * (2.0 * k_ref + k_end) / 6.0, 0.5 * x * (k_ref + k_end)


def _versine_integrand(u, x, s_ref, r):
    return (x - u) * rt.plane_curvature(s_ref + u, r)


def _heading_integrand(u, x, s_ref, r):
    return rt.plane_curvature(s_ref + u, r)


def offset_errors(m) -> None:
    """The offsets between bodies (Y, Theta seen from the carbody's frame) against quadrature
    through clothoid and Bloss transitions: the exact ones and the former linear ones, for the
    farthest body and between a leading wheelset and its bogie (both taken from the carbody)."""
    x_w = float(m.offsets[-1] / 2)  # the farthest body (a leading wheelset) from the carbody centre
    lay, com = m.layout, m.vehicle.com
    x_b = com[lay.bodies.index("bogie1")][0] - com[lay.bodies.index("carbody")][0]
    for L, R, h, name, shape in ((100.0, 1200.0, 0.12, "clothoid", rt.LINEAR), (100.0, 1200.0, 0.12, "bloss", rt.BLOSS),
                                 (70.0, 300.0, 0.15, "clothoid", rt.LINEAR)):
        r = rt.from_sections(np.array([0.0, 100.0, 100.0 + L, 1000.0]), [0, 0, 1 / R], [0, 1 / R, 1 / R],
                             [0, 0, h], [0, h, h], [0, shape, 0], 1.5)
        worst = np.zeros((2, 3))  # (exact, linear) x (Y of the farthest body, Y and Theta of the wheelset on its bogie)
        kinks = (100.0, 100.0 + L)
        for sign in (1.0, -1.0):
            for s_ref in np.linspace(80.0, 120.0 + L, 561):
                k0, dk0, *_ = rt.route_at(s_ref, r)
                err = []
                for kind in ("exact", "linear"):
                    e = {}
                    for x in (sign * x_w, sign * x_b):
                        k1, dk1, *_ = rt.route_at(s_ref + x, r)
                        pts = [p - s_ref for p in kinks if min(0.0, x) < p - s_ref < max(0.0, x)] or None
                        quads = [quad(f, 0.0, x, args=(x, s_ref, r), points=pts, limit=200, epsabs=1e-15)[0]
                                 for f in (_versine_integrand, _heading_integrand)]
                        got = (rt.frame_offsets(s_ref, x, r, rt.plane_curvature(s_ref, r), rt.plane_curvature(s_ref + x, r))[:2]
                               if kind == "exact" else linear_offsets(x, k0, dk0, k1, dk1))
                        e[x] = np.subtract(got, quads)
                    pair = e[sign * x_w] - e[sign * x_b]  # Y and Theta of the wheelset seen from its bogie
                    pair[0] -= sign * (x_w - x_b) * e[sign * x_b][1]  # the bogie's yaw error moves its axle box too
                    err.append([abs(e[sign * x_w][0]), abs(pair[0]), abs(pair[1])])
                worst = np.maximum(worst, err)
        versine = x_w**2 / 2 / R
        print(f"offsets through a {L:.0f} m {name} into R {R:g} m, x = {x_w:.2f} m from the carbody: exact "
              f"{worst[0, 0] * 1e3:.1e} mm; kappa linear between the bodies {worst[1, 0] * 1e3:.2f} mm "
              f"({worst[1, 0] / versine * 100:.1f} % of the curve's versine), between a wheelset and its bogie "
              f"{worst[1, 1] * 1e3:.2f} mm and {worst[1, 2] * 1e3:.3f} mrad (exact: {worst[0, 1] * 1e3:.1e} mm, "
              f"{worst[0, 2] * 1e3:.1e} mrad)")


def approximations(scene) -> None:
    from mbsrail.analyses import curving
    from mbsrail.core.coordinates import LOAD
    from mbsrail.model import build_model
    from mbsrail.model.rhs import curve_geometry, system, work
    from mbsrail.physics.suspension import point_rows

    m = build_model(scene, alignment=False)
    cc = m.contact
    for R in (300.0, 1200.0):
        print(f"frame yaw rate kappa against the conicity spin gamma_0/r_0 at R = {R:g} m: "
              f"{(1 / R) / (cc.gamma0 / cc.r0) * 100:.1f} %")
    offset_errors(m)
    V, R, h = 160 / 3.6, 1200.0, 0.12
    phi = np.arcsin(h / 1.5)
    print(f"total wheel load 2 Q0 (cos phi_t + V^2 sin phi_t / (g R)) against the model's 2 Q0 at 160 km/h, "
          f"{R:g} m, {h * 1e3:g} mm: {(np.cos(phi) + V * V * np.sin(phi) / (m.vehicle.g * R) - 1) * 100:+.1f} %")
    st = curving.solve(m, R, h, V)
    mc = curving.curve_model(m, R, h, V)
    lay = mc.layout
    sy = system(mc)
    w = work(sy)
    curve_geometry(0.0, V, sy, w)
    q = st.q + w.geo[:lay.n_dof]
    couples = sum(e.preload * (point_rows(e.b1, e.local1, lay) - point_rows(e.b0, e.local0, lay))[1] @ q
                  for e in mc.vehicle.elements)
    wheel = (cc.e0 * (st.loads[:, LOAD["Q1"]] - st.loads[:, LOAD["Q2"]])).sum()
    print(f"preloaded elements' couples against the wheel-load moment at 160 km/h, {R:g} m, {h * 1e3:g} mm: "
          f"{abs(couples / wheel):.2f}")


def second_order(scene) -> None:
    """The second-order terms of a canted curve between the carbody and its bogies, sized at the
    quasi-static state of the 300 m / 150 mm / 70 km/h and 1200 m / 120 mm / 160 km/h curves
    (docs/guide/curves.md): the bogies' versine times sin(phi_t), the heave the carbody takes on
    its springs (and the lateral force k_z times it would exert, turned by the carbody's roll,
    were the heave held, as the Exudyn engine's bodies were until issue 19); the centripetal
    acceleration the carbody's CoM lacks by running nearer the curve's centre; the second-order
    roll eps of a bogie's frame seen from the carbody's."""
    v = scene.vehicle
    m = build_model(scene, alignment=False)
    lay, vd = m.layout, m.vehicle
    x = {b: vd.com[i][0] for i, b in enumerate(lay.bodies)}
    a_c, a_b = x["bogie1"] - x["carbody"], x["wheelset1"] - x["bogie1"]
    z_c = vd.com[lay.bodies.index("carbody")][2]
    n_sec = sum(1 for e in vd.elements if lay.bodies[e.b1] == "carbody" and e.k[2] > 0.0)
    for R, h, kmh in ((300.0, 0.15, 70.0), (1200.0, 0.12, 160.0)):
        V, kappa = kmh / 3.6, 1.0 / R
        phi = np.arcsin(h / m.route.spacing)
        sn, cs = np.sin(phi), np.cos(phi)
        st = cv.solve(m, R, h, V)
        q = {n: st.q[i] for i, n in enumerate(lay.dof_names)}
        load = v.m_c * st.a_nc

        def versine(a, kappa=kappa):
            return (1.0 - np.cos(kappa * a)) / kappa

        held = n_sec * v.k_zc * versine(a_c) * sn * q["carbody/phi"]
        centripetal = v.m_c * (V * kappa) ** 2 * cs * (q["carbody/y"] * cs + z_c * sn)
        eps = [sn * (cs * (sgn * a_c * kappa) ** 2 / 2 + sgn * a_c * kappa * q[f"{b}/alpha"])
               for b, sgn in (("bogie1", 1.0), ("bogie2", -1.0))]
        rel = q["carbody/phi"] - 0.5 * (q["bogie1/phi"] + q["bogie2/phi"])
        print(f"second order, R {R:g} m, {h * 1e3:g} mm, {kmh:g} km/h (carbody roll {q['carbody/phi'] * 1e3:.2f} mrad, "
              f"lateral load m_c a_nc {load:.0f} N):")
        print(f"  bogies' versine x sin(phi_t) {versine(a_c) * sn * 1e3:.2f} mm, wheelsets' {versine(a_b) * sn * 1e3:.3f} mm: "
              f"the carbody's heave {(versine(a_c) + versine(a_b)) * sn * 1e3:.2f} mm; held, its springs' "
              f"{n_sec} x k_zc x that, turned by the carbody's roll, push {held:.0f} N outwards "
              f"({held / load * 100:.1f} % of the lateral load)")
        print(f"  the carbody's CoM {q['carbody/y'] * cs + z_c * sn:.3f} m nearer the centre: {centripetal:.1f} N less "
              f"centripetal force ({centripetal / load * 100:.2f} % of the lateral load)")
        print(f"  a bogie's frame rolled eps = {eps[0] * 1e6:.1f} / {eps[1] * 1e6:.1f} urad (front / rear) from the "
              f"carbody's: {np.mean(eps) / rel * 100:.2f} % of the carbody's roll on its bogies")


def exudyn_hold() -> None:
    """The Exudyn engine started at the quasi-static state on a route that is one curve all along."""
    for r, h, v, step in ((1200.0, 0.12, 160.0, 0.001), (300.0, 0.15, 70.0, 0.0025)):
        changes = {"track.irregularity.spectrum": "none", "track.speed_kmh": v,
                   "track.route": {"sections": [{"type": "curve", "length": 3000.0, "radius": r, "cant": h}],
                                   "allow_jumps": True},
                   "simulation.engine": "exudyn", "simulation.duration": 4.0, "simulation.transient": 0.0,
                   "simulation.step": step}
        m = build_model(mbsrail.load_scene(REF, changes), alignment=False)
        st = cv.solve(m, r, h, v / 3.6)
        lay = m.layout
        init = {n: float(st.q[i]) for i, n in enumerate(lay.dof_names)}
        init |= {n: float(st.omega[j]) for j, n in enumerate(lay.spin_names)}
        run = mbsrail.simulate(mbsrail.load_scene(REF, {**changes, "simulation.initial": init}))
        diffs = ", ".join(f"{k} {run.channels[k][-1] / st.q[lay.dof[k]] - 1:+.2%}"
                          for k in ("carbody/y", "carbody/phi", "bogie1/phi", "wheelset1/alpha"))
        print(f"Exudyn from the quasi-static state, R {r:.0f} m, {h * 1e3:.0f} mm, {v:.0f} km/h, after 4 s: {diffs}")


def transitions() -> None:
    """The curve check of ``mbsrail crosscheck`` through transitions into a 1200 m curve."""
    for length, shape, step in ((80.0, "bloss", 0.001), (80.0, "clothoid", 0.001), (40.0, "bloss", 0.001),
                                (80.0, "bloss", 0.0025), (80.0, "clothoid", 0.0025)):
        route = {"sections": [{"type": "straight", "length": 10.0},
                              {"type": "transition", "length": length, "shape": shape},
                              {"type": "curve", "length": 1000.0, "radius": 1200.0, "cant": 0.12}]}
        sc = mbsrail.load_scene(REF, {"track.route": route, "track.speed_kmh": 160.0, "simulation.duration": 4.0,
                                      "simulation.transient": 0.0, "simulation.step": step})
        res = curve_check(sc)
        worst_mean = max(v[2] for v in res["channels"].values())
        worst_rms = max(v[3] for v in res["channels"].values())
        print(f"curve check, {length:.0f} m {shape} into 1200 m, step {step * 1e3:g} ms: worst mean difference "
              f"{worst_mean:.2%}, worst r.m.s. difference {worst_rms:.2%} ({'ok' if res['ok'] else 'FAIL'})")


def drive_stiffness() -> None:
    """The curve check through the 80 m clothoid into 1200 m at 1 ms with the Exudyn route tree's
    base drive at three rates: the engines' difference at the clothoid's kinks against the time
    Exudyn's bases take to follow a kink in the cant (the reference engine's frame does at once)."""
    from mbsrail.engines import _exudyn_route

    route = {"sections": [{"type": "straight", "length": 10.0},
                          {"type": "transition", "length": 80.0, "shape": "clothoid"},
                          {"type": "curve", "length": 1000.0, "radius": 1200.0, "cant": 0.12}]}
    sc = mbsrail.load_scene(REF, {"track.route": route, "track.speed_kmh": 160.0, "simulation.duration": 4.0,
                                  "simulation.transient": 0.0, "simulation.step": 0.001})
    kept = _exudyn_route.DRIVE.copy()
    try:
        for omega in (100.0, 400.0, 1000.0):
            _exudyn_route.DRIVE[1] = omega
            res = curve_check(sc)
            ch = res["channels"]
            worst = max(ch, key=lambda n: ch[n][3])
            alpha = max(v[3] for n, v in ch.items() if n.endswith("/alpha"))
            print(f"curve check, 80 m clothoid into 1200 m, 1 ms, Exudyn's base drive at {omega:.0f} rad/s: worst "
                  f"r.m.s. difference {ch[worst][3]:.2%} ({worst}), the wheelsets' alpha {alpha:.2%}")
    finally:
        _exudyn_route.DRIVE[:] = kept


def profile_grid() -> None:
    """Quasi-static curving on S1002 / 60E1 1:40 (scenes/curve_profiles.yaml) over radii
    3000/1200/800/600 m x 80/120/160 km/h x cant 0/120 mm: how many cases have a steady state with
    Newton alone and with the pseudo-transient fallback, and what the others' last iterates show."""
    from mbsrail.analyses import curving_cases as cc
    from mbsrail.analyses.safety import model_flange_angle_deg, nadal_limit

    model = build_model(mbsrail.load_scene(ROOT / "scenes" / "curve_profiles.yaml"), alignment=False)
    grid = [(r, h, v) for r in (3000.0, 1200.0, 800.0, 600.0) for v in (80.0, 120.0, 160.0) for h in (0.0, 0.12)]
    ptc = cv.PTC_ITER
    for label, iters in (("Newton alone", 0), ("Newton, then pseudo-transient continuation", ptc)):
        cv.PTC_ITER = iters
        cases = [cc.solve_case(model, r, h, v) for r, h, v in grid]
        print(f"profiles, {label}: {sum(c.state.converged for c in cases)} of {len(cases)} cases converge")
    cv.PTC_ITER = ptc
    beta, source = model_flange_angle_deg(model)
    print(f"  Nadal's limit {nadal_limit(math.radians(beta), float(model.contact.mu)):.2f} (beta {beta:.1f} deg: {source})")
    for c in cases:
        if not c.state.converged:
            climb = max(w.climbing_yq for w in c.wheelsets)
            print(f"  no steady state: R {c.radius:.0f} m, cant {c.cant * 1e3:.0f} mm, {c.speed_kmh:.0f} km/h "
                  f"(a_nc {c.a_nc:.2f} m/s2): last iterate's Y/Q towards a flange {climb:.2f}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--front", action="store_true", help="also run the stability/curving design (minutes)")
    p.add_argument("--exudyn", action="store_true", help="also hold the quasi-static state on the Exudyn engine")
    p.add_argument("--crosscheck", action="store_true", help="also the engines through transitions (minutes)")
    p.add_argument("--profiles", action="store_true", help="also the quasi-static grid on S1002 / 60E1 (a minute)")
    p.add_argument("--drive", action="store_true", help="also the clothoid's check at three Exudyn drive rates")
    a = p.parse_args(argv)
    print(f"# {platform.node()} ({os.cpu_count()} cores), {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, "
          f"mbsrail {mbsrail.__version__}")
    scene = mbsrail.load_scene(REF, {"track.irregularity.spectrum": "none"})
    print("radius_m  cant_mm  speed_kmh  deficiency_mm  lead_aoa_mrad  tgamma_max_N  flange_kN")
    for r, h, v in CASES:
        c = mbsrail.steady_curving(scene, radius=r, cant=h, speed_kmh=v)
        q = c.quantities
        print(f"{r:8.0f}  {h * 1e3:7.0f}  {v:9.0f}  {c.cant_deficiency * 1e3:13.0f}  "
              f"{c.wheelsets[0].aoa * 1e3:13.2f}  {q['tgamma_max']:12.1f}  {q['flange_force_max'] / 1e3:9.1f}")
    approximations(scene)
    second_order(scene)
    if a.exudyn:
        exudyn_hold()
    if a.crosscheck:
        transitions()
    if a.profiles:
        profile_grid()
    if a.drive:
        drive_stiffness()
    if a.front:
        from mbsrail.commands.design import main as design

        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "d"
            code = design([str(ROOT / "scenes" / "designs" / "stability_curving.yaml"), "--serial", "--quiet",
                           "--no-verify", "--no-figures", "--out", str(out)])
            if code != 0:
                return code
            s = json.loads((out / "summary.json").read_text())
        pts = sorted((f["objectives"]["critical_speed_kmh"], f["objectives"]["R600.tgamma_max"],
                      f["values"]["vehicle.k_xb"], f["values"]["vehicle.k_yb"]) for f in s["front"])
        ref = s["reference"]["objectives"]
        n = s["evaluations"]
        print(f"front: {len(pts)} designs of {n['new'] + n['from_journal']} evaluations ({n['wall_s']:.0f} s)")
        for name, (vc, tg, kx, ky) in (("low end", pts[0]), ("high end", pts[-1])):
            print(f"  {name}: critical speed {vc:.1f} km/h, T gamma {tg:.1f} N (k_xb {kx:.3g}, k_yb {ky:.3g} N/m)")
        print(f"  reference (Table 1): critical speed {ref['critical_speed_kmh']:.1f} km/h, "
              f"T gamma {ref['R600.tgamma_max']:.1f} N")
    return 0


if __name__ == "__main__":
    sys.exit(main())
