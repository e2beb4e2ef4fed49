#!/usr/bin/env python3
"""The numbers docs/guide/runs.md's table of curved-track scenes quotes, from the scenes as shipped
(reference engine).

    python tools/dev.py exec python tools/curve_scene_numbers.py

For each of scenes/curve.yaml, route.yaml, tight_curve.yaml and curve_profiles.yaml: the cant
deficiency and uncompensated acceleration of its sharpest curve at the scene's speed, and from the
run's summary (after the transient) the largest flange force, angle of attack, wear number
T_gamma and |Y/Q|, whether |Y/Q| warned, and which wheelsets touched the flange; for the profile
scene also the leading wheelsets' largest lateral position relative to the track and the share of
their samples with a contact steeper than 20 degrees (the flange channels on profiles). Prints the machine and the date.
"""
from __future__ import annotations

import datetime
import math
import os
import platform
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import mbsrail  # noqa: E402

SCENES = ("curve.yaml", "route.yaml", "tight_curve.yaml", "curve_profiles.yaml")


def main() -> int:
    print(f"# {platform.node()} ({os.cpu_count()} cores, {platform.machine()}), "
          f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, mbsrail {mbsrail.__version__}")
    for name in SCENES:
        scene = mbsrail.load_scene(ROOT / "scenes" / name, ["simulation.engine=reference", "output.mcap=false",
                                                             "output.figure=false"])
        run = mbsrail.simulate(scene)
        s = run.summary.to_dict()
        ch = run.channels
        V, g = scene.track.speed_kmh / 3.6, run.model.vehicle.g
        kappa, cant = np.abs(ch["wheelset1/kappa"]), ch["wheelset1/cant"]
        i = int(np.argmax(kappa))
        spacing = run.model.route.spacing  # the rail spacing 2 l_r the cant is measured over
        phi = math.asin(abs(cant[i]) / spacing)
        deficiency = (V * V * kappa[i] / g) * spacing - abs(cant[i])  # the cant the speed lacks [m]
        a_nc = V * V * kappa[i] * math.cos(phi) - g * math.sin(phi)
        cv = s["curving"]["wheelsets"]
        flanged = [w for w, v in cv.items() if v["max_flange_force_N"] > 0.0]
        print(f"{name}: {run.status}; radius {1 / kappa[i]:.0f} m, cant {abs(cant[i]) * 1e3:.0f} mm at "
              f"{scene.track.speed_kmh:g} km/h: deficiency {deficiency * 1e3:.0f} mm, a_nc {a_nc:.2f} m/s2")
        print(f"  max flange force {s['max_flange_force_N'] / 1e3:.1f} kN (wheelsets in flange contact: "
              f"{', '.join(flanged) or 'none'}); max |aoa| {max(v['max_abs_aoa_rad'] for v in cv.values()) * 1e3:.2f} "
              f"mrad; max T_gamma {max(v['max_tgamma_N'] for v in cv.values()):.0f} N; max |Y/Q| "
              f"{s['max_abs_Y_Q']:.2f}; |Y/Q| warning: {any('Y/Q' in w for w in s['warnings'])}")
        lead = [w for w in run.model.layout.wheelsets[::2]]  # the leading wheelset of each bogie
        t0 = scene.simulation.transient
        keep = run.t >= t0
        y = max(float(np.abs(ch[f"{w}/y_rel"][keep]).max()) for w in lead)
        # in the body of the sharpest curve: the samples where each leading wheelset is on it
        body = {w: keep & (np.abs(ch[f"{w}/kappa"]) == kappa[i]) for w in lead}
        y_body = np.mean([np.abs(ch[f"{w}/y_rel"][body[w]]).mean() for w in lead])
        line = f"  leading wheelsets' max |y - zeta| {y * 1e3:.1f} mm, mean {y_body * 1e3:.1f} mm on the curve"
        if "profiles" in name:  # on profiles the flange channels carry the contacts steeper than 20 degrees
            steep = np.mean([np.mean((ch[f"{w}/wheel1/flange"][body[w]] > 0) | (ch[f"{w}/wheel2/flange"][body[w]] > 0))
                             for w in lead])
            line += f"; a contact steeper than 20 deg on {steep * 100:.0f} % of their samples on the curve"
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
