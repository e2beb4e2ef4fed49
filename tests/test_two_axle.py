"""The two-axle vehicle (scenes/two_axle.yaml, issue 18 item 2): the model as data.

Its K and C are assembled from the same element types as the seed's; here they are checked
against matrices derived by hand for a carbody (CoM h above the axles) on two wheelsets at
+-a through four axle boxes at +-b (per box k_x, k_y, k_z, c_x, c_y, c_z, weight P = m_c g / 4):
the lateral deflection of a box is y_c + h phi_c + x alpha_c - y_w, the longitudinal one
-(+-b)(alpha_c - alpha_w), the vertical one (+-b) phi_c, and the carried weight turns with the
carbody's roll (-m_c g h). Independently of the hand matrices: rigid-body motions of the whole
vehicle (a lateral shift, a yaw about the centre) load no spring.
"""
from __future__ import annotations

import numpy as np
import pytest

from mbsrail.layout import TWO_AXLE_LAYOUT
from mbsrail.model import build_model
from mbsrail.physics import suspension
from mbsrail.physics.contact_constants import static_wheel_load
from mbsrail.scene import load_scene

SCENE = "scenes/two_axle.yaml"


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENE)


def _hand_matrices(v) -> tuple[np.ndarray, np.ndarray]:
    """K and C of the two-axle vehicle written out entry by entry (q: y_c, phi_c, alpha_c,
    y_1, alpha_1, y_2, alpha_2; wheelset 1 at x = +a)."""
    a, b, h = v.a_c, v.b_b, v.h_c

    def mat(kx, ky, kz, gravity):
        M = np.zeros((7, 7))
        M[0, 0] = 4 * ky
        M[0, 1] = M[1, 0] = 4 * ky * h
        M[1, 1] = 4 * ky * h**2 + 4 * kz * b**2 - gravity
        M[2, 2] = 4 * ky * a**2 + 4 * kx * b**2
        for iy, ia, x in ((3, 4, a), (5, 6, -a)):
            M[iy, iy] = 2 * ky
            M[ia, ia] = 2 * kx * b**2
            M[iy, 0] = M[0, iy] = -2 * ky
            M[iy, 1] = M[1, iy] = -2 * ky * h
            M[iy, 2] = M[2, iy] = -2 * ky * x
            M[ia, 2] = M[2, ia] = -2 * kx * b**2
        return M

    return mat(v.k_xb, v.k_yb, v.k_zb, v.m_c * v.g * h), mat(v.c_xb, v.c_yb, v.c_zb, 0.0)


def test_layout_is_the_two_axle_table(scene):
    model = build_model(scene, alignment=False)
    assert model.layout == TWO_AXLE_LAYOUT
    assert model.layout.dof_names == ("carbody/y", "carbody/phi", "carbody/alpha", "wheelset1/y",
                                      "wheelset1/alpha", "wheelset2/y", "wheelset2/alpha")
    assert model.layout.n_state == 2 * 7 + 2
    # wheelset 2 runs 2a (the wheelbase) behind wheelset 1; both hang from the carbody
    assert np.array_equal(model.offsets, [0.0, 2 * scene.vehicle.a_c])
    assert [model.layout.parent_of(j) for j in range(2)] == ["carbody", "carbody"]


def test_K_C_match_the_hand_derivation(scene):
    v = scene.vehicle
    K, C = suspension.assemble(suspension.two_axle_vehicle(v))
    K_hand, C_hand = _hand_matrices(v)
    np.testing.assert_allclose(K, K_hand, rtol=1e-13, atol=1e-6)
    np.testing.assert_allclose(C, C_hand, rtol=1e-13, atol=1e-9)


def test_rigid_body_motions_load_no_spring(scene):
    v = scene.vehicle
    K, C = suspension.assemble(suspension.two_axle_vehicle(v))
    shift = np.array([1.0, 0, 0, 1.0, 0, 1.0, 0])  # every body 1 m to the side
    yaw = np.array([0, 0, 1.0, v.a_c, 1.0, -v.a_c, 1.0])  # the whole vehicle yawed about its centre
    for u in (shift, yaw):
        assert np.abs(K @ u).max() < 1e-6 * np.abs(K).max()
        assert np.abs(C @ u).max() < 1e-9 * np.abs(C).max()


def test_carbody_frequencies_on_the_primaries(scene):
    """Wheelsets held: the carbody's yaw frequency sqrt((4 k_y a^2 + 4 k_x b^2) / J_z) / 2 pi and
    its two sways (lower and upper), the roots of det(K_cc - w^2 M_cc) = 0 written in closed form."""
    v = scene.vehicle
    model = build_model(scene, alignment=False)
    Kc, m = model.K[:3, :3], model.mass[:3]
    w2 = np.sort(np.linalg.eigvals(Kc / m[:, None]).real)
    a, b, h = v.a_c, v.b_b, v.h_c
    yaw = (4 * v.k_yb * a**2 + 4 * v.k_xb * b**2) / v.J_zc
    k11, k12, k22 = 4 * v.k_yb, 4 * v.k_yb * h, 4 * v.k_yb * h**2 + 4 * v.k_zb * b**2 - v.m_c * v.g * h
    tr, det = k11 / v.m_c + k22 / v.J_xc, (k11 * k22 - k12**2) / (v.m_c * v.J_xc)
    sways = ((tr - np.sqrt(tr**2 - 4 * det)) / 2, (tr + np.sqrt(tr**2 - 4 * det)) / 2)
    np.testing.assert_allclose(w2, np.sort([yaw, *sways]), rtol=1e-12)


def test_weight_and_wheel_load(scene):
    v = scene.vehicle
    vd = suspension.two_axle_vehicle(v)
    assert sum(e.preload for e in vd.elements) == pytest.approx(v.m_c * v.g, rel=1e-15)
    # the scene's m_c makes the static wheel load the seed's (DOMAIN.md sec. 7: 57.63 kN)
    assert static_wheel_load(v) == pytest.approx(57.63e3, abs=5.0)
    assert build_model(scene, alignment=False).derived["Q_0_N"] == static_wheel_load(v)
