"""Second method: the fixed-step RK4 in numba against scipy's adaptive LSODA on the same RHS."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from mbsrail.engines import reference
from mbsrail.model import build_model
from mbsrail.results import statistics
from mbsrail.scene import apply_overrides, load_scene, scene_dict, scene_from_dict

REF = Path(__file__).resolve().parent.parent / "scenes" / "ref.yaml"


def _scene(**over):
    base = scene_dict(load_scene(REF))
    return scene_from_dict(apply_overrides(base, {"simulation.duration": 4.0, "simulation.transient": 1.0,
                                              "simulation.engine": "reference", **over}))


def test_rk4_agrees_with_lsoda():
    rk = reference.simulate(build_model(_scene()))
    ls = reference.simulate(build_model(_scene(**{"simulation.integrator": "LSODA", "simulation.rtol": 1e-8,
                                                   "simulation.atol": 1e-11})))
    assert rk.ok and ls.ok
    assert np.array_equal(rk.t, ls.t)
    r1 = statistics(rk, 1.0)["rms_lateral_acceleration"]
    r2 = statistics(ls, 1.0)["rms_lateral_acceleration"]
    for p in r1:
        assert abs(r1[p] / r2[p] - 1) < 1e-4, (p, r1[p], r2[p])
    y1, y2 = rk.channels["carbody/y"], ls.channels["carbody/y"]
    assert np.max(np.abs(y1 - y2)) < 5e-4 * np.max(np.abs(y2))  # measured 1.1e-4 at ref.yaml's step
