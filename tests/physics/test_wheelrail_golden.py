"""The split of ``wheelset_loads`` into its equations changes no number.

tests/data/wheelrail_golden.npz holds the outputs of the code before the split (written by
tools/make_wheelrail_golden.py) for fixed random inputs that cover flange contact, lifted wheels,
large creepages, the linear law, no spin and an iteration cut at max_iter."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mbsrail.physics.wheelrail import ContactConstants, wheelset_loads

GOLDEN = np.load(Path(__file__).resolve().parents[1] / "data" / "wheelrail_golden.npz")
VARIANTS = ("polach", "linear", "nospin", "maxiter2")


def _constants(name: str) -> ContactConstants:
    """The golden file's constants; fields added since (FASTSIM's grid) keep their defaults,
    which select the laws the golden file was made with."""
    fields = tuple(str(f) for f in GOLDEN["fields"])
    assert fields == ContactConstants._fields[:len(fields)]
    return ContactConstants(*(float(v) for v in GOLDEN[f"{name}_constants"]))


@pytest.mark.parametrize("name", VARIANTS)
def test_wheelset_loads_unchanged(name):
    cc = _constants(name)
    ref = GOLDEN[f"{name}_outputs"]
    got = np.array([wheelset_loads(*row[:11], row[11], cc) for row in GOLDEN["inputs"]])
    assert got.shape == (ref.shape[0], ref.shape[1] + 3)  # + the non-convergence flag and T gamma per wheel
    scale = np.maximum(np.abs(ref[:, :-1]), 1e-9 * cc.Q0)  # absolute floor for terms that vanish
    assert np.all(np.abs(got[:, :ref.shape[1] - 1] - ref[:, :-1]) <= 1e-12 * scale)
    assert np.array_equal(got[:, 12], ref[:, 12])  # iteration counts


@pytest.mark.parametrize("name", VARIANTS)
def test_not_converged_flag_marks_cut_iterations(name):
    """Flag set exactly where the count exceeds max_iter (the loop was cut, not converged)."""
    cc = _constants(name)
    got = np.array([wheelset_loads(*row[:11], row[11], cc) for row in GOLDEN["inputs"]])
    cut = got[:, 12] > cc.max_iter
    assert np.array_equal(got[:, 13] == 1.0, cut)
    assert set(np.unique(got[:, 13])) <= {0.0, 1.0}
    if name == "maxiter2":  # two iterations are too few for most inputs at tol 1e-6
        assert cut.sum() > len(cut) // 2


def test_converged_normal_forces_satisfy_eq_318():
    """At a converged end point the normal forces solve the vertical balance (first row of eq.
    3.18, q1 N1 + q2 N2 = 2 Q0) with q from the creep forces at those normal forces."""
    cc = _constants("polach")
    for row in GOLDEN["inputs"]:
        out = wheelset_loads(*row[:11], row[11], cc)
        N1, N2, nc = out[9], out[10], out[13]
        if nc or N1 == 0.0 or N2 == 0.0:
            continue
        Q1, Q2 = out[7], out[8]  # eq. 3.6: Q = N +- T_y gamma_r, i.e. q N summed
        # the iteration stops at |dN1| + |dN2| <= tol Q0, so the balance holds to that order
        assert abs(Q1 + Q2 - 2 * cc.Q0) <= 2 * cc.tol * cc.Q0



@pytest.mark.parametrize("name", ("polach", "linear", "nospin"))
def test_balance_start_converges_to_the_same_normal_forces(name):
    """On curved track the normal-force iteration starts from the balance 3.18 with the creep
    forces' lateral sum taken from the wheelset's quasi-static lateral equilibrium
    (ContactConstants.start_balance) instead of from Q0: it meets the same fixed point. On the
    golden inputs (flange contact, lifted wheels, large creepages) that both converge on, the normal forces agree within
    a few times the iteration's tolerance tol Q0 (each end point lies within about tol Q0 of the
    fixed point), the same wheels lift, and the forces follow."""
    cc = _constants(name)
    a = np.array([wheelset_loads(*row[:11], row[11], cc) for row in GOLDEN["inputs"]])
    b = np.array([wheelset_loads(*row[:11], row[11], cc._replace(start_balance=1.0)) for row in GOLDEN["inputs"]])
    ok = (a[:, 13] == 0.0) & (b[:, 13] == 0.0)
    assert ok.sum() >= 0.9 * len(a)
    assert np.array_equal(a[ok][:, 9:11] == 0.0, b[ok][:, 9:11] == 0.0)
    assert np.abs(a[ok][:, 9:11] - b[ok][:, 9:11]).max() <= 10.0 * cc.tol * cc.Q0
    assert np.abs(a[ok][:, 0] - b[ok][:, 0]).max() <= 10.0 * cc.tol * cc.Q0  # F_y
    assert not np.array_equal(a[:, 9:11], b[:, 9:11])  # the start did change the iteration
