"""TEST ORACLE (not used by mbsrail): the mass, stiffness and damping matrices of the 17
displacement DOFs as the seed prints them, transcribed row by row from
seed eqs (3.1)-(3.3) with erratum E4 (DOMAIN.md sec. 8): in the bogie equations (3.2) the
terms that connect bogie and carbody use the secondary coefficients (c_yc, 2k_yc, 2c_zc b_c^2,
2c_xc b_c^2), not the printed primary ones. The gravity terms -m_c g h_c phi_c and
-g (h_12 m_c/2 + h_b1 m_b) phi_bi are kept in K as printed.

Upper signs of the seed belong to the front bogie (at +a_c) and to the leading wheelset of each
bogie (at +a_b). The transcription is deliberately literal: its symmetry, and its agreement with
an element-by-element energy assembly, are checked by the tests, not built in. mbsrail assembles
K and C from its list of suspension elements (:mod:`mbsrail.physics.suspension`);
tests/physics/test_suspension.py checks that assembly against this transcription.
"""
from __future__ import annotations

import numpy as np

from mbsrail.core.coordinates import AC, DOF_NAMES, N_DOF, PC, SPIN_NAMES, YC, bogie_index, wheelset_index  # noqa: F401


def mass_diagonal(v) -> np.ndarray:
    m = np.empty(N_DOF)
    m[[YC, PC, AC]] = v.m_c, v.J_xc, v.J_zc
    for i in range(2):
        m[list(bogie_index(i))] = v.m_b, v.J_xb, v.J_zb
    for j in range(4):
        m[list(wheelset_index(j))] = v.m_w, v.J_zw
    return m


def stiffness_damping(v) -> tuple[np.ndarray, np.ndarray]:
    """(K, C) with q'' M + C q' + K q = contact loads, q ordered as :data:`DOF_NAMES`."""
    K = np.zeros((N_DOF, N_DOF))
    C = np.zeros((N_DOF, N_DOF))
    g = v.g
    h12 = v.h_b1 + v.h_b2
    kphi = v.k_phic + 2 * v.k_zc * v.b_c**2

    # (3.1) carbody lateral, roll, yaw
    K[YC, YC] += 4 * v.k_yc
    K[YC, PC] += 4 * v.k_yc * v.h_c
    C[YC, YC] += 2 * v.c_yc
    C[YC, PC] += 2 * v.c_yc * v.h_c
    K[PC, PC] += 2 * kphi + 4 * v.k_yc * v.h_c**2 - v.m_c * g * v.h_c
    K[PC, YC] += 4 * v.k_yc * v.h_c
    C[PC, PC] += 4 * v.c_zc * v.b_c**2 + 2 * v.c_yc * v.h_c**2
    C[PC, YC] += 2 * v.c_yc * v.h_c
    K[AC, AC] += 4 * v.k_xc * v.b_c**2 + 4 * v.k_yc * v.a_c**2
    C[AC, AC] += 4 * v.c_xc * v.b_c**2 + 2 * v.c_yc * v.a_c**2
    for i in range(2):
        s = 1.0 if i == 0 else -1.0
        yb, pb, ab = bogie_index(i)
        K[YC, yb] += -2 * v.k_yc
        K[YC, pb] += 2 * v.k_yc * v.h_b2
        C[YC, yb] += -v.c_yc
        C[YC, pb] += v.c_yc * v.h_b2
        K[PC, pb] += -kphi + 2 * v.k_yc * v.h_c * v.h_b2
        K[PC, yb] += -2 * v.k_yc * v.h_c
        C[PC, pb] += -2 * v.c_zc * v.b_c**2 + v.c_yc * v.h_c * v.h_b2
        C[PC, yb] += -v.c_yc * v.h_c
        K[AC, ab] += -2 * v.k_xc * v.b_c**2
        K[AC, yb] += -s * 2 * v.k_yc * v.a_c
        K[AC, pb] += s * 2 * v.k_yc * v.a_c * v.h_b2
        C[AC, ab] += -2 * v.c_xc * v.b_c**2
        C[AC, yb] += -s * v.c_yc * v.a_c
        C[AC, pb] += s * v.c_yc * v.a_c * v.h_b2

    # (3.2) bogie lateral, roll, yaw (E4), and (3.3) wheelset lateral and yaw
    for i in range(2):
        s = 1.0 if i == 0 else -1.0
        yb, pb, ab = bogie_index(i)
        wl = wheelset_index(2 * i)
        wt = wheelset_index(2 * i + 1)
        # bogie lateral
        K[yb, yb] += 2 * v.k_yc + 4 * v.k_yb
        K[yb, pb] += -2 * v.k_yc * v.h_b2 + 4 * v.k_yb * v.h_b1
        K[yb, YC] += -2 * v.k_yc
        K[yb, PC] += -2 * v.k_yc * v.h_c
        K[yb, AC] += -s * 2 * v.k_yc * v.a_c
        C[yb, yb] += v.c_yc + 4 * v.c_yb
        C[yb, pb] += -v.c_yc * v.h_b2 + 4 * v.c_yb * v.h_b1
        C[yb, YC] += -v.c_yc
        C[yb, PC] += -v.c_yc * v.h_c
        C[yb, AC] += -s * v.c_yc * v.a_c
        # bogie roll
        K[pb, pb] += (
            kphi + 2 * v.k_yc * v.h_b2**2 + 4 * v.k_yb * v.h_b1**2 + 4 * v.k_zb * v.b_b**2
            - g * (h12 * v.m_c / 2 + v.h_b1 * v.m_b)
        )
        K[pb, PC] += -kphi + 2 * v.k_yc * v.h_b2 * v.h_c
        K[pb, yb] += -2 * v.k_yc * v.h_b2 + 4 * v.k_yb * v.h_b1
        K[pb, YC] += 2 * v.k_yc * v.h_b2
        K[pb, AC] += s * 2 * v.k_yc * v.h_b2 * v.a_c
        C[pb, pb] += 2 * v.c_zc * v.b_c**2 + v.c_yc * v.h_b2**2 + 4 * v.c_yb * v.h_b1**2 + 4 * v.c_zb * v.b_b**2
        C[pb, PC] += -2 * v.c_zc * v.b_c**2 + v.c_yc * v.h_b2 * v.h_c
        C[pb, yb] += -v.c_yc * v.h_b2 + 4 * v.c_yb * v.h_b1
        C[pb, YC] += v.c_yc * v.h_b2
        C[pb, AC] += s * v.c_yc * v.h_b2 * v.a_c
        # bogie yaw
        K[ab, ab] += 2 * v.k_xc * v.b_c**2 + 4 * v.k_xb * v.b_b**2 + 4 * v.k_yb * v.a_b**2
        K[ab, AC] += -2 * v.k_xc * v.b_c**2
        C[ab, ab] += 2 * v.c_xc * v.b_c**2 + 4 * v.c_xb * v.b_b**2 + 4 * v.c_yb * v.a_b**2
        C[ab, AC] += -2 * v.c_xc * v.b_c**2
        for (yw, aw), sw in ((wl, 1.0), (wt, -1.0)):
            K[yb, yw] += -2 * v.k_yb
            C[yb, yw] += -2 * v.c_yb
            K[pb, yw] += -2 * v.k_yb * v.h_b1
            C[pb, yw] += -2 * v.c_yb * v.h_b1
            K[ab, aw] += -2 * v.k_xb * v.b_b**2
            C[ab, aw] += -2 * v.c_xb * v.b_b**2
            K[ab, yw] += -sw * 2 * v.k_yb * v.a_b
            C[ab, yw] += -sw * 2 * v.c_yb * v.a_b
            # wheelset lateral: 2k_yb (y_w - y_b - h_b1 phi_b -+ a_b alpha_b)
            K[yw, yw] += 2 * v.k_yb
            K[yw, yb] += -2 * v.k_yb
            K[yw, pb] += -2 * v.k_yb * v.h_b1
            K[yw, ab] += -sw * 2 * v.k_yb * v.a_b
            C[yw, yw] += 2 * v.c_yb
            C[yw, yb] += -2 * v.c_yb
            C[yw, pb] += -2 * v.c_yb * v.h_b1
            C[yw, ab] += -sw * 2 * v.c_yb * v.a_b
            # wheelset yaw
            K[aw, aw] += 2 * v.k_xb * v.b_b**2
            K[aw, ab] += -2 * v.k_xb * v.b_b**2
            C[aw, aw] += 2 * v.c_xb * v.b_b**2
            C[aw, ab] += -2 * v.c_xb * v.b_b**2
    return K, C
