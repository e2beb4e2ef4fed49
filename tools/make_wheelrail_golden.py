#!/usr/bin/env python3
"""Write tests/data/wheelrail_golden.npz: outputs of ``wheelset_loads`` for fixed random inputs.

Run once against the code *before* a refactoring of :mod:`mbsrail.physics.wheelrail`; the test
``tests/physics/test_wheelrail_golden.py`` then requires the refactored code to give the same numbers
(1e-12). The inputs cover centred running, large creepages (Polach saturation), flange contact,
a lifted wheel on either side, Kalker's linear law, no spin, and an iteration cut at max_iter.

    python tools/make_wheelrail_golden.py
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from mbsrail.model import build_model  # noqa: E402
from mbsrail.physics.wheelrail import wheelset_loads  # noqa: E402
from mbsrail.scene.schema import load_scene  # noqa: E402

OUT = ROOT / "tests" / "data" / "wheelrail_golden.npz"
N_PER_CASE = 40
# (name, scene overrides): constant sets the inputs are evaluated with
VARIANTS = [
    ("polach", []),
    ("linear", ["contact.creep_law=linear"]),
    ("nospin", ["contact.spin=false"]),
    ("maxiter2", ["contact.normal_force_max_iter=2"]),
]


def random_inputs(rng: np.random.Generator, n: int) -> np.ndarray:
    """Rows (y, yd, alpha, alphad, omega, zeta, zetad, zetadd, phi_b, phi_bd, f_other, V)."""
    scale = np.array([6e-3, 0.05, 2e-3, 0.05, 0.5, 4e-3, 0.05, 1.0, 5e-3, 0.05, 2e4, 0.0])
    x = rng.standard_normal((n, 12)) * scale
    x[:, 11] = rng.uniform(10.0, 80.0, n)
    # flange contact (|y - zeta| beyond 6 mm), large creepages, and large roll/lateral loads that
    # lift one wheel or the other
    k = n // 5
    x[:k, 0] = x[:k, 5] + rng.choice([-1.0, 1.0], k) * rng.uniform(6.5e-3, 9e-3, k)
    x[k:2 * k, 3] *= 20.0
    x[k:2 * k, 1] *= 20.0
    x[2 * k:3 * k, 8] = rng.choice([-1.0, 1.0], k) * rng.uniform(0.1, 0.4, k)
    x[2 * k:3 * k, 10] = rng.choice([-1.0, 1.0], k) * rng.uniform(2e5, 6e5, k)
    return x


def main() -> None:
    rng = np.random.default_rng(20261215)
    inputs = random_inputs(rng, N_PER_CASE)
    data = {"inputs": inputs}
    for name, over in VARIANTS:
        cc = build_model(load_scene(ROOT / "scenes" / "ref.yaml", ["simulation.engine=reference", *over])).contact
        data[f"{name}_constants"] = np.array(cc, dtype=float)
        data[f"{name}_outputs"] = np.array([wheelset_loads(*row[:11], row[11], cc) for row in inputs])
    data["fields"] = np.array(type(cc)._fields)
    np.savez_compressed(OUT, **data)
    print(f"wrote {OUT.relative_to(ROOT)}: {len(VARIANTS)} constant sets x {N_PER_CASE} inputs")


if __name__ == "__main__":
    main()
