#!/usr/bin/env python3
"""The curving numbers the README and the docs quote, measured again (issue 19).

    python tools/dev.py exec python tools/curving_numbers.py [--exudyn] [--crosscheck] [--front]

- the seed's vehicle in steady curving (mbsrail.steady_curving) at 600, 1200 and 3000 m: the
  leading wheelset's angle of attack, the largest wear number T gamma and the flange force;
- the sizes the docs quote of the curve model's approximations (docs/guide/curves.md): the
  frame's yaw rate against the conicity's spin, the error of the suspension offsets with kappa
  linear between bodies (against quadrature), the total wheel load the model keeps at 2 Q0, and
  the share of the preloaded elements' couples in the wheel-load moment;
- with --exudyn, the Exudyn engine (its bodies moving along the curve in inertial coordinates)
  started at the quasi-static state in 1200 m / 120 mm / 160 km/h and 300 m / 150 mm / 70 km/h
  curves: how far from it the carbody's and a bogie's roll and sway settle after 4 s (the
  reference engine holds the state to rounding), a minute or two;
- with --crosscheck, the cross-check's curve check (mbsrail.commands.crosscheck.curve_check)
  through 80 m Bloss and clothoid transitions and a 40 m Bloss one into 1200 m / 120 mm at
  160 km/h, 4 s, at 1 ms and 2.5 ms steps: the worst mean and r.m.s. differences (minutes);
- with --front, the design scenes/designs/stability_curving.yaml (NSGA-II, 601 evaluations,
  serial: some minutes) and the two ends of its Pareto front with the reference vehicle.
Prints the machine and the date.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import mbsrail  # noqa: E402
from mbsrail.analyses import curving as cv  # noqa: E402
from mbsrail.commands.crosscheck import curve_check  # noqa: E402
from mbsrail.model import build_model  # noqa: E402

REF = ROOT / "scenes" / "ref.yaml"

# (radius m, cant m, speed km/h): a cant deficiency of 60-90 mm, as a line would be laid out
CASES = ((600.0, 0.15, 110.0), (1200.0, 0.12, 160.0), (3000.0, 0.05, 160.0))


def approximations(scene) -> None:
    import numpy as np
    from scipy.integrate import quad

    from mbsrail.analyses import curving
    from mbsrail.core.coordinates import LOAD
    from mbsrail.model import build_model
    from mbsrail.model.rhs import curve_geometry, make_work, system
    from mbsrail.physics import route as rt
    from mbsrail.physics.suspension import point_rows

    m = build_model(scene, alignment=False)
    cc = m.contact
    for R in (300.0, 1200.0):
        print(f"frame yaw rate kappa against the conicity spin gamma_0/r_0 at R = {R:g} m: "
              f"{(1 / R) / (cc.gamma0 / cc.r0) * 100:.1f} %")
    a_c_b = float(m.offsets[-1] / 2)  # the farthest body from the carbody centre
    for name, shape in (("clothoid", rt.LINEAR), ("bloss", rt.BLOSS)):
        r = rt.from_sections(np.array([0.0, 100.0, 200.0, 1000.0]), [0, 0, 1 / 1200], [0, 1 / 1200, 1 / 1200],
                             [0, 0, 0.12], [0, 0.12, 0.12], [0, shape, 0], 1.5)
        worst = 0.0
        for x in (a_c_b, -a_c_b):
            for s_ref in np.linspace(80.0, 220.0, 561):
                k0, dk0, *_ = rt.route_at(s_ref, r)
                k1, dk1, *_ = rt.route_at(s_ref + x, r)
                Y = rt.frame_offsets(x, k0, dk0, k1, dk1)[0]
                kinks = [p - s_ref for p in (100.0, 200.0) if min(0.0, x) < p - s_ref < max(0.0, x)]
                exact = quad(lambda u, x=x, s_ref=s_ref, r=r: (x - u) * rt.route_at(s_ref + u, r)[0], 0.0, x,
                             points=kinks or None,
                             limit=200)[0]
                worst = max(worst, abs(Y - exact))
        versine = a_c_b**2 / 2 / 1200
        print(f"offset error, kappa linear between bodies, 100 m {name} into R 1200 m, x = {a_c_b:.2f} m: "
              f"{worst * 1e3:.2f} mm ({worst / versine * 100:.1f} % of the curve's versine)")
    V, R, h = 160 / 3.6, 1200.0, 0.12
    phi = np.arcsin(h / 1.5)
    print(f"total wheel load 2 Q0 (cos phi_t + V^2 sin phi_t / (g R)) against the model's 2 Q0 at 160 km/h, "
          f"{R:g} m, {h * 1e3:g} mm: {(np.cos(phi) + V * V * np.sin(phi) / (m.vehicle.g * R) - 1) * 100:+.1f} %")
    st = curving.solve(m, R, h, V)
    mc = curving.curve_model(m, R, h, V)
    lay = mc.layout
    w = make_work(lay.n_state, lay.n_wheelsets, len(lay.bodies))
    curve_geometry(0.0, V, system(mc), w)
    q = st.q + w.geo[:lay.n_dof]
    couples = sum(e.preload * (point_rows(e.b1, e.local1, lay) - point_rows(e.b0, e.local0, lay))[1] @ q
                  for e in mc.vehicle.elements)
    wheel = (cc.e0 * (st.loads[:, LOAD["Q1"]] - st.loads[:, LOAD["Q2"]])).sum()
    print(f"preloaded elements' couples against the wheel-load moment at 160 km/h, {R:g} m, {h * 1e3:g} mm: "
          f"{abs(couples / wheel):.2f}")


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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--front", action="store_true", help="also run the stability/curving design (minutes)")
    p.add_argument("--exudyn", action="store_true", help="also hold the quasi-static state on the Exudyn engine")
    p.add_argument("--crosscheck", action="store_true", help="also the engines through transitions (minutes)")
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
    if a.exudyn:
        exudyn_hold()
    if a.crosscheck:
        transitions()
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
