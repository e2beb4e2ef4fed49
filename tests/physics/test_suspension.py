"""Suspension matrices (seed eqs 3.1-3.3 with erratum E4) against an independent assembly, and
the carbody/bogie eigenfrequencies against closed forms and DOMAIN.md sec. 6.2.

The independent assembly builds every Kelvin-Voigt element of Table 1 from its attachment points
on the two bodies (small-rotation rigid-body kinematics, delta = u + theta x r), forms its
deflection row B and adds k B^T B (c B^T B). Coordinates: x forward, y lateral, z up, relative
to each body's CoM; front bogie at +a_c, leading wheelset of each bogie at +a_b; secondary plane
h_c below the carbody CoM and h_b2 above the bogie CoM; axle plane h_b1 below the bogie CoM. A
point at depth d below a CoM then moves laterally by y + d phi, as the seed's convention states.
The seed takes wheelset roll as no DOF, so the primary vertical springs only roll the bogie.
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sl
from _seed_suspension import mass_diagonal as seed_mass_diagonal
from _seed_suspension import stiffness_damping as seed_stiffness_damping

from mbsrail.core import coordinates as layout
from mbsrail.model import build_model
from mbsrail.physics import suspension
from mbsrail.scene.schema import Vehicle

N = layout.N_DOF
IDX = {name: i for i, name in enumerate(layout.DOF)}


def _body(name: str) -> dict[str, int | None]:
    """Indices of (y, phi, alpha) of a body; a wheelset has no roll DOF in the seed."""
    return {q: IDX.get(f"{name}/{q}") for q in ("y", "phi", "alpha")}


def _point_rows(body: dict[str, int | None], r: tuple[float, float, float]) -> np.ndarray:
    """(3, N): the displacement (x, y, z) of the body point r = (x_p, y_p, z_p) per unit q,
    delta = u + theta x r with u = (0, y, 0), theta = (phi, 0, alpha)."""
    x_p, y_p, z_p = r
    rows = np.zeros((3, N))
    if body["y"] is not None:
        rows[1, body["y"]] += 1.0
    if body["phi"] is not None:  # theta_x = phi: (0, -phi z_p, phi y_p)
        rows[1, body["phi"]] += -z_p
        rows[2, body["phi"]] += y_p
    if body["alpha"] is not None:  # theta_z = alpha: (-alpha y_p, alpha x_p, 0)
        rows[0, body["alpha"]] += -y_p
        rows[1, body["alpha"]] += x_p
    return rows


def independent_matrices(v) -> tuple[np.ndarray, np.ndarray]:
    """K and C from the individual elements of Table 1 plus the seed's gravity roll terms."""
    K = np.zeros((N, N))
    C = np.zeros((N, N))
    axis = {"x": 0, "y": 1, "z": 2}

    def element(b1, r1, b2, r2, direction, k, c):
        B = (_point_rows(b1, r1) - _point_rows(b2, r2))[axis[direction]]
        K[:] += k * np.outer(B, B)
        C[:] += c * np.outer(B, B)

    car = _body("carbody")
    for i, s in ((1, 1.0), (2, -1.0)):  # bogie 1 at +a_c
        bog = _body(f"bogie{i}")
        for side in (1.0, -1.0):
            top = (s * v.a_c, side * v.b_c, -v.h_c)  # secondary plane, carbody frame
            bot = (0.0, side * v.b_c, +v.h_b2)  # the same point, bogie frame
            element(car, top, bog, bot, "y", v.k_yc, 0.0)  # 2 k_yc per bogie
            element(car, top, bog, bot, "z", v.k_zc, v.c_zc)  # 2 springs, 2 dampers
            element(car, top, bog, bot, "x", v.k_xc, v.c_xc)  # 2 springs, 2 anti-yaw dampers
        # one lateral damper per bogie, on the centre line
        element(car, (s * v.a_c, 0.0, -v.h_c), bog, (0.0, 0.0, v.h_b2), "y", 0.0, v.c_yc)
        # anti-roll bar: torsion phi_c - phi_b
        Bt = np.zeros(N)
        Bt[IDX["carbody/phi"]] += 1.0
        Bt[IDX[f"bogie{i}/phi"]] -= 1.0
        K[:] += v.k_phic * np.outer(Bt, Bt)
        for j, sw in ((2 * i - 1, 1.0), (2 * i, -1.0)):  # leading wheelset at +a_b
            ws = _body(f"wheelset{j}")
            for side in (1.0, -1.0):
                box_b = (sw * v.a_b, side * v.b_b, -v.h_b1)  # axle box, bogie frame
                box_w = (0.0, side * v.b_b, 0.0)  # axle box, wheelset frame
                for direction, k, c in (("x", v.k_xb, v.c_xb), ("y", v.k_yb, v.c_yb), ("z", v.k_zb, v.c_zb)):
                    element(ws, box_w, bog, box_b, direction, k, c)
    # gravity roll terms of the seed (vertical loads at the displaced suspension points)
    K[IDX["carbody/phi"], IDX["carbody/phi"]] -= v.m_c * v.g * v.h_c
    for i in (1, 2):
        K[IDX[f"bogie{i}/phi"], IDX[f"bogie{i}/phi"]] -= v.g * ((v.h_b1 + v.h_b2) * v.m_c / 2 + v.h_b1 * v.m_b)
    return K, C


def _random_vehicle(seed: int) -> Vehicle:
    """Table 1 with every parameter scaled by an independent factor in [0.5, 2): equal
    Table 1 values (b_b = b_c, k_xc = k_yc, c_xc = c_xb, ...) can no longer hide a swapped symbol."""
    rng = np.random.default_rng(seed)
    base = Vehicle().model_dump()
    # the flange-back distance is profile geometry, not a suspension parameter (and range-checked);
    # the vehicle type is not a number
    return Vehicle(**{k: val * rng.uniform(0.5, 2.0) for k, val in base.items() if k not in ("flangeback", "type")})


VEHICLES = [pytest.param(Vehicle(), id="table1")] + [
    pytest.param(_random_vehicle(s), id=f"random{s}") for s in range(5)
]


@pytest.mark.parametrize("v", VEHICLES)
def test_matrices_symmetric(v):
    K, C = suspension.stiffness_damping(v)
    scale_k, scale_c = np.abs(K).max(), np.abs(C).max()
    np.testing.assert_allclose(K, K.T, rtol=0, atol=1e-13 * scale_k)
    np.testing.assert_allclose(C, C.T, rtol=0, atol=1e-13 * scale_c)


@pytest.mark.parametrize("v", VEHICLES)
def test_matrices_match_element_assembly(v):
    K, C = suspension.stiffness_damping(v)
    K_ref, C_ref = independent_matrices(v)
    np.testing.assert_allclose(K, K_ref, rtol=1e-12, atol=1e-12 * np.abs(K_ref).max())
    np.testing.assert_allclose(C, C_ref, rtol=1e-12, atol=1e-12 * np.abs(C_ref).max())


@pytest.mark.parametrize("v", VEHICLES)
def test_matrices_equal_the_seed_transcription(v):
    """The element assembly against the literal row-by-row transcription of seed eqs 3.1-3.3
    with E4 (tests/_seed_suspension.py): equal to rounding, with the same nonzero pattern (the
    reference engine's sparse sums skip exactly the zeros), and the same mass matrix."""
    K, C = suspension.stiffness_damping(v)
    K_seed, C_seed = seed_stiffness_damping(v)
    np.testing.assert_allclose(K, K_seed, rtol=1e-13, atol=1e-14 * np.abs(K_seed).max())
    np.testing.assert_allclose(C, C_seed, rtol=1e-13, atol=1e-14 * np.abs(C_seed).max())
    assert np.array_equal(K != 0, K_seed != 0) and np.array_equal(C != 0, C_seed != 0)
    assert np.array_equal(suspension.mass_diagonal(v), seed_mass_diagonal(v))


def test_elements_carry_the_weight(vehicle):
    """The preloads are the weight above each level: the secondary elements carry the carbody,
    the primary ones the carbody and the bogies (what Exudyn's vertical springs are preset to)."""
    vd = suspension.seed_vehicle(vehicle)
    kinds = [b.kind for b in layout.BODY_TABLE]
    sec = sum(e.preload for e in vd.elements if kinds[e.b0] == "bogie")
    pri = sum(e.preload for e in vd.elements if kinds[e.b0] == "wheelset")
    g = vehicle.g
    assert sec == pytest.approx(vehicle.m_c * g, rel=1e-14)
    assert pri == pytest.approx((vehicle.m_c + 2 * vehicle.m_b) * g, rel=1e-14)


def test_element_assembly_is_positive_without_gravity(vehicle):
    """Sanity of the reference assembly itself: without gravity, sum k B^T B is positive
    semi-definite, and a rigid lateral shift of the whole vehicle deflects no element."""
    K_ref, _ = independent_matrices(vehicle.model_copy(update={"g": 1e-30}))
    w = np.linalg.eigvalsh(K_ref)
    assert w.min() > -1e-9 * w.max()
    # rigid lateral translation of the whole vehicle deflects nothing
    u = np.zeros(N)
    u[[IDX[n] for n in layout.DOF if n.endswith("/y")]] = 1.0
    assert np.linalg.norm(K_ref @ u) < 1e-9 * w.max()


def test_mass_diagonal_is_table1(vehicle):
    m = suspension.mass_diagonal(vehicle)
    expect = {"carbody/y": 34000, "carbody/phi": 57460, "carbody/alpha": 2456500,
              "bogie1/y": 3200, "bogie1/phi": 3200, "bogie1/alpha": 5000,
              "wheelset1/y": 1650, "wheelset1/alpha": 928.125}
    for name, value in expect.items():
        assert m[IDX[name]] == value, name
    assert m[IDX["bogie2/alpha"]] == 5000 and m[IDX["wheelset4/y"]] == 1650


# ------------------------------------------------------------------------------------------
# eigenfrequencies (DOMAIN.md sec. 6.2)


def _closed_form_carbody(v) -> tuple[float, float, float]:
    """Bogies fixed: (lower sway, yaw, upper sway) [Hz] from Table 1 per-element values."""
    K_yy = 4 * v.k_yc
    K_yp = 4 * v.k_yc * v.h_c
    K_pp = 2 * (v.k_phic + 2 * v.k_zc * v.b_c**2) + 4 * v.k_yc * v.h_c**2 - v.m_c * v.g * v.h_c
    K_aa = 4 * v.k_xc * v.b_c**2 + 4 * v.k_yc * v.a_c**2
    # det([[K_yy - w2 m, K_yp], [K_yp, K_pp - w2 J]]) = 0
    a = v.m_c * v.J_xc
    b = -(K_yy * v.J_xc + K_pp * v.m_c)
    c = K_yy * K_pp - K_yp**2
    disc = np.sqrt(b * b - 4 * a * c)
    w2_low, w2_up = (-b - disc) / (2 * a), (-b + disc) / (2 * a)
    w2_yaw = K_aa / v.J_zc
    return tuple(float(np.sqrt(w2) / (2 * np.pi)) for w2 in (w2_low, w2_yaw, w2_up))


def _model_frequencies(model, n: int) -> np.ndarray:
    M = np.diag(model.mass[:n])
    w2 = sl.eigh(model.K[:n, :n], M, eigvals_only=True)
    return np.sqrt(w2) / (2 * np.pi)


def test_carbody_modes_closed_form_vs_domain(vehicle):
    low, yaw, up = _closed_form_carbody(vehicle)
    assert low == pytest.approx(0.524, abs=6e-4)
    assert yaw == pytest.approx(0.800, abs=6e-4)
    assert up == pytest.approx(1.270, abs=6e-4)


def test_carbody_modes_of_model(make_scene):
    """Eigenvalues of the model's 3x3 carbody block (bogies fixed) = the closed form."""
    scene = make_scene()
    f = _model_frequencies(build_model(scene), 3)
    np.testing.assert_allclose(f, sorted(_closed_form_carbody(scene.vehicle)), rtol=1e-10)


@pytest.mark.parametrize("seed", range(3))
def test_carbody_modes_of_model_random_vehicle(seed, make_model):
    v = _random_vehicle(100 + seed)
    model = make_model({"vehicle": v.model_dump()})
    low, yaw, up = _closed_form_carbody(v)
    if not (low > 0 and np.isfinite(up)):
        pytest.skip("gravity-unstable random draw")
    np.testing.assert_allclose(_model_frequencies(model, 3), sorted((low, yaw, up)), rtol=1e-9)


def test_body_modes_bogies_free(make_model):
    """Primary suspension on held wheelsets (DOMAIN 6.2): 0.459, 0.782, 1.213, 6.32, 9.52, 28.2 Hz
    (the bogie modes come in in-phase/anti-phase pairs)."""
    f = _model_frequencies(make_model(), 9)
    np.testing.assert_allclose(f[:3], [0.459, 0.782, 1.213], atol=6e-4)
    np.testing.assert_allclose(f[3:5], [6.32, 6.32], atol=0.015)
    np.testing.assert_allclose(f[5:7], [9.52, 9.52], atol=0.01)
    np.testing.assert_allclose(f[7:9], [28.2, 28.2], atol=0.05)


def test_body_mode_damping_bogies_free(make_model):
    """DOMAIN 6.2: with the Table 1 dampers zeta = 0.05, 0.11, 0.15 for the three body modes."""
    model = make_model()
    n = 9
    Minv = np.diag(1.0 / model.mass[:n])
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ model.K[:n, :n], -Minv @ model.C[:n, :n]]])
    ev = np.linalg.eigvals(A)
    ev = ev[ev.imag > 0]
    ev = ev[np.argsort(np.abs(ev))][:3]
    zeta = -ev.real / np.abs(ev)
    np.testing.assert_allclose(zeta, [0.05, 0.11, 0.15], atol=0.006)


@pytest.mark.parametrize("v", VEHICLES[:3])
def test_primary_rows_are_the_primary_lateral_force(v):
    """The Exudyn user function takes each wheelset's primary lateral force from the assembled
    K and C rows (mbsrail.model.rhs.primary_rows, in a permuted coordinate layout): it must be
    seed eq. 3.3a's -2k_yb (y_w - y_b - h_b1 phi_b -+ a_b alpha_b) - 2c_yb (...)', upper sign
    for the leading wheelset of each bogie."""
    from mbsrail.core.coordinates import BODY, DOF, WHEELSETS
    from mbsrail.model.rhs import primary_forces, primary_rows

    K, C = suspension.stiffness_damping(v)
    rng = np.random.default_rng(1)
    perm = rng.permutation(N)  # an engine whose coordinates are ordered differently
    coord = {name: int(perm[i]) for name, i in DOF.items()}
    q, qd = rng.standard_normal(N) * 1e-3, rng.standard_normal(N) * 1e-2
    qe, qde = np.empty(N), np.empty(N)
    qe[perm], qde[perm] = q, qd
    out = np.empty(len(WHEELSETS))
    primary_forces(qe, qde, primary_rows(K, C, coord), out)
    for j, w in enumerate(WHEELSETS):
        b = BODY[w].parent
        s = 1.0 if j % 2 == 0 else -1.0
        idx = [DOF[f"{w}/y"], DOF[f"{b}/y"], DOF[f"{b}/phi"], DOF[f"{b}/alpha"]]

        d, dd = (x[idx[0]] - x[idx[1]] - v.h_b1 * x[idx[2]] - s * v.a_b * x[idx[3]] for x in (q, qd))
        assert out[j] == pytest.approx(-2 * v.k_yb * d - 2 * v.c_yb * dd, rel=1e-12), w
