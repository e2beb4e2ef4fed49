"""The frequency engine against the time domain (issue 11's verification, the long version).

    python tools/verify_frequency.py exact [--realisations 20 --duration 125]
    python tools/verify_frequency.py statistical [--realisations 10 --duration 65]
    python tools/verify_frequency.py profiles [--realisations 6 --duration 65]

exact: Kalker's linear creep and the flange out of reach (contact.sigma = 1 m): the tangent
linearisation is then the model itself, and the frequency-domain r.m.s. must lie inside the
time-domain realisations' 95 % interval and within 2 %, at 60, 120 and 200 km/h.
statistical: Polach and the flange on, at the reference vehicle, c_yb = 1e5, k_yc = 5e5,
c_yc = 1e5 and 120 km/h: the gap of each linearisation to the time-domain mean.
profiles: scenes/ref_profiles.yaml (S1002 / 60E1 1:40, the table linearised at 3 mm) against the
reference engine on the same table (docs/guide/frequency.md "On wheel/rail profiles").
Prints the machine and the date to stderr; writes JSON to stdout (and --out FILE).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mbsrail  # noqa: E402
from mbsrail.commands.compare import compare  # noqa: E402
from mbsrail.outputs.run_folder import json_safe  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EXACT = {f"{v} km/h": {"track.speed_kmh": v, "contact.creep_law": "linear", "contact.sigma": 1.0} for v in (60, 120, 200)}
STAT = {"reference vehicle": {}, "c_yb = 1e5": {"vehicle.c_yb": 1e5}, "k_yc = 5e5": {"vehicle.k_yc": 5e5},
        "c_yc = 1e5": {"vehicle.c_yc": 1e5}, "120 km/h": {"track.speed_kmh": 120}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("which", choices=["exact", "statistical", "profiles"])
    ap.add_argument("--realisations", type=int, default=None)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args(argv)
    cases = {"exact": EXACT, "statistical": STAT, "profiles": {"ref_profiles.yaml": {}}}[a.which]
    n = a.realisations or {"exact": 20, "statistical": 10, "profiles": 6}[a.which]
    dur = a.duration or (125.0 if a.which == "exact" else 65.0)
    scene_file = ROOT / "scenes" / ("ref_profiles.yaml" if a.which == "profiles" else "ref.yaml")
    print(f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, mbsrail {mbsrail.__version__}", file=sys.stderr)
    res = {}
    for name, ov in cases.items():
        scene = mbsrail.load_scene(scene_file, {"simulation.engine": "reference", **ov})
        r = compare(scene, n, duration=dur)
        res[name] = r
        print(name, {m: {p: f"{r[m]['rms'][p]:.4f} ({r[m]['gap'][p]:+.2%}, in CI {r[m]['inside_ci95'][p]})"
                         for p in r[m]["rms"]} for m in ("tangent", "statistical")},
              {p: f"{r['time']['mean'][p]:.4f} [{r['time']['ci95'][p][0]:.4f}, {r['time']['ci95'][p][1]:.4f}]"
               for p in r["time"]["mean"]}, f"{r['time']['wall_time_s']:.0f} s", file=sys.stderr, flush=True)
    text = json.dumps(json_safe(res), indent=1)
    if a.out:
        a.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
