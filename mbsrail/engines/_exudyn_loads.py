"""Wheel/rail generalised forces for the Exudyn engine's kinematic tree (compiled, no Exudyn import).

The tree's ``forceUserFunction`` hands over its 21 joint coordinates and velocities; this module
turns them into the seed's wheel/rail loads by calling exactly the reference engine's contact
functions (:func:`mbsrail.physics.wheelrail.wheelset_loads`, :func:`mbsrail.physics.track.alignment_at`).
All arithmetic is inside numba: in Exudyn the cost is the Python arithmetic, not the callback
(EXUDYN.md), so the callback is one call into :func:`tree_wheelrail_forces`.

Tree coordinate layout (see :mod:`mbsrail.engines.exudyn_engine`): per body a chain of three joints,
carbody and bogies [y, yaw alpha, roll phi], wheelsets [y, yaw alpha, spin angle theta].
"""
from __future__ import annotations

import numpy as np

from .._jit import njit
from ..physics.track import alignment_at
from ..physics.wheelrail import wheelset_loads

N_TREE = 21
N_LOAD = 13
# reference-engine DOF i (suspension.DOF_NAMES order) -> tree coordinate
TREE_OF_Q = np.array([0, 2, 1, 3, 5, 4, 6, 8, 7, 9, 10, 12, 13, 15, 16, 18, 19])
TREE_SPIN = np.array([11, 14, 17, 20])


@njit
def primary_lateral_force(q, qt, j, k_yb, c_yb, h_b1, a_b):
    """Lateral force of wheelset j's two primary axle boxes on the wheelset, seed eq. 3.3a LHS:
    -2k_yb (y_w - y_b - h_b1 phi_b -+ a_b alpha_b) - 2c_yb (...)'. Upper sign: leading wheelset.
    Only feeds the J_xw phi_w'' term of the normal-force equation (3.19), as in the reference."""
    ib = 3 + 3 * (j // 2)  # bogie y; +1 yaw, +2 roll
    iw = 9 + 3 * j
    s = 1.0 if j % 2 == 0 else -1.0
    d = q[iw] - q[ib] - h_b1 * q[ib + 2] - s * a_b * q[ib + 1]
    dd = qt[iw] - qt[ib] - h_b1 * qt[ib + 2] - s * a_b * qt[ib + 1]
    return -2.0 * k_yb * d - 2.0 * c_yb * dd


@njit
def tree_wheelrail_forces(t, q, qt, V, cc, z0, z1, z2, dx, offsets, k_yb, c_yb, h_b1, a_b, f, loads, zeta):
    """Generalised wheel/rail forces ``f`` (21,) on the tree coordinates at time t; fills the
    by-products ``loads`` (4, 13) (:data:`mbsrail.results.LOAD_COLUMNS`) and ``zeta`` (4,).

    F_y acts on the wheelset's prismatic y joint, M_z (with the explicit gyroscopic moment
    -J_yw (V/r0) phi_w', eq. 3.3b) on its yaw joint, M_spin (eq. 3.3c) on its spin joint."""
    spin0 = V / cc.r0
    for i in range(N_TREE):
        f[i] = 0.0
    for j in range(4):
        iw = 9 + 3 * j
        ib = 3 + 3 * (j // 2)
        z, dz, ddz = alignment_at(V * t - offsets[j], z0, z1, z2, dx)
        zeta[j] = z
        f_other = primary_lateral_force(q, qt, j, k_yb, c_yb, h_b1, a_b)
        res = wheelset_loads(q[iw], qt[iw], q[iw + 1], qt[iw + 1], qt[iw + 2] - spin0, z, V * dz, V * V * ddz,
                             q[ib + 2], qt[ib + 2], f_other, V, cc)
        for k in range(N_LOAD):
            loads[j, k] = res[k]
        f[iw] = res[0]
        f[iw + 1] = res[1]
        f[iw + 2] = res[2]


@njit
def loads_history(t, q, qt, V, cc, z0, z1, z2, dx, offsets, k_yb, c_yb, h_b1, a_b, out_loads, out_zeta):
    """:func:`tree_wheelrail_forces` at every output sample (rows of t, q, qt), for the channels."""
    f = np.empty(N_TREE)
    for r in range(t.size):
        tree_wheelrail_forces(t[r], q[r], qt[r], V, cc, z0, z1, z2, dx, offsets, k_yb, c_yb, h_b1, a_b, f,
                              out_loads[r], out_zeta[r])
