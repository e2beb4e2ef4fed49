"""The vehicle as data: its bodies and its suspension elements, from which the mass matrix and
the suspension's K and C are assembled.

A :class:`Element` is a Kelvin-Voigt spring-damper in x, y, z between a point of a lower body
and a point of an upper body (positions relative to the bodies' CoMs, body axes: x forward,
y lateral, z up), a :class:`RollBar` a torsion spring on the relative roll of two bodies. Body
numbers index the vehicle's body table (:class:`mbsrail.core.coordinates.Layout`, ``VehicleData.layout``).
The Exudyn engine builds its connectors from the same elements.

Assembly (small rotations): a body point r = (x_p, y_p, z_p) moves by u + theta x r with
u = (0, y, 0), theta = (phi, 0, alpha) in the body's DOFs (a DOF the body table does not list,
e.g. the wheelsets' roll, is held), so an element's deflection in direction d is B_d q with
B_d = rows(b1, r1)[d] - rows(b0, r0)[d], and it adds k_d B_d^T B_d to K, c_d B_d^T B_d to C.
The weight each element carries (its preload P, pushing the upper body up and the lower one
down) turns with the rolling body: a vertical force F_z at height z_p adds z_p F_z to the roll
stiffness (-z_p phi F_z is its moment). For the seed's vehicle these give seed eqs 3.1-3.3 with
erratum E4 (the bogie equations' carbody terms use the secondary coefficients, DOMAIN.md
sec. 8) and its gravity terms -m_c g h_c and -g (h_12 m_c/2 + h_b1 m_b); the literal
transcription of the printed equations is the test oracle (tests/_seed_suspension.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mbsrail.core.coordinates import LAYOUTS, SEED_LAYOUT, TWO_AXLE_LAYOUT, Layout

AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Element:
    """A spring-damper from a point of body b0 (the lower one) to a point of body b1; local
    positions relative to the bodies' CoMs in body axes; stiffness and damping per axis.
    ``preload`` [N] pushes b1 up, b0 down (the weight carried); Exudyn applies it as the
    vertical spring's offset preload / k_z."""

    b0: int
    local0: tuple[float, float, float]
    b1: int
    local1: tuple[float, float, float]
    k: tuple[float, float, float]
    c: tuple[float, float, float]
    preload: float = 0.0

    @property
    def offset(self) -> list[float]:
        return [0.0, 0.0, self.preload / self.k[2] if self.k[2] > 0.0 else 0.0]


@dataclass(frozen=True)
class RollBar:
    """A torsion spring of stiffness k [N m/rad] on the roll of body b0 relative to body b1."""

    b0: int
    b1: int
    k: float


@dataclass(frozen=True)
class VehicleData:
    """The bodies (in ``layout.table`` order: CoM positions, x forward and z above the rail,
    masses, principal inertias (J_x, J_y, J_z)) and the suspension."""

    com: tuple[tuple[float, float, float], ...]
    mass: tuple[float, ...]
    inertia: tuple[tuple[float, float, float], ...]
    elements: tuple[Element, ...]
    roll_bars: tuple[RollBar, ...]
    g: float  # gravitational acceleration [m/s2]
    layout: Layout = SEED_LAYOUT


def seed_vehicle(v, z_axle: float = 0.0) -> VehicleData:
    """The seed's vehicle (sec. 2, Table 1, per element as :class:`mbsrail.scene.schema.Vehicle`) with
    its axles at height ``z_axle`` (the rolling radius; K and C do not depend on it):

    - primary, per axle box: at axle height, +-b_b, on the wheelset's axis; k_xb, k_yb, k_zb,
      c_xb, c_yb, c_zb, preload (m_c/2 + m_b) g / 4;
    - secondary, per side of each bogie: in the secondary plane (h_c below the carbody CoM,
      h_b2 above the bogie CoM) at +-b_c; k_xc, k_yc, k_zc, the anti-yaw damper c_xc, the
      vertical damper c_zc, preload m_c g / 4;
    - the secondary lateral damper c_yc, one per bogie on the centre line;
    - the anti-roll bar k_phic on the relative roll of each bogie and the carbody."""
    lay = SEED_LAYOUT
    x = lay.body_x(v.a_c, v.a_b)
    names = list(lay.bodies)
    z_bogie = z_axle + v.h_b1
    height = {"wheelset": z_axle, "bogie": z_bogie, "carbody": z_bogie + v.h_b2 + v.h_c}
    com = tuple((x[b.name], 0.0, height[b.kind]) for b in lay.table)
    props = {"carbody": (v.m_c, (v.J_xc, v.J_zc, v.J_zc)), "bogie": (v.m_b, (v.J_xb, v.J_zb, v.J_zb)),
             "wheelset": (v.m_w, (v.J_xw, v.J_yw, v.J_zw))}
    mass = tuple(props[b.kind][0] for b in lay.table)
    inertia = tuple(props[b.kind][1] for b in lay.table)
    q_sec = v.m_c * v.g / 4.0
    q_pri = (v.m_c / 2.0 + v.m_b) * v.g / 4.0
    el: list[Element] = []
    bars: list[RollBar] = []
    for b, body in enumerate(lay.table):
        if body.kind != "bogie":
            continue
        car = names.index(body.parent or "")
        dx = lay.relative_x(body.name, names[car], v.a_c, v.a_b)
        for side in (1.0, -1.0):
            el.append(Element(b, (0.0, side * v.b_c, v.h_b2), car, (dx, side * v.b_c, -v.h_c),
                              (v.k_xc, v.k_yc, v.k_zc), (v.c_xc, 0.0, v.c_zc), q_sec))
        el.append(Element(b, (0.0, 0.0, v.h_b2), car, (dx, 0.0, -v.h_c), (0.0, 0.0, 0.0), (0.0, v.c_yc, 0.0)))
        for w, ws in enumerate(lay.table):
            if ws.parent != body.name:
                continue
            dxw = lay.relative_x(ws.name, body.name, v.a_c, v.a_b)
            for side in (1.0, -1.0):
                el.append(Element(w, (0.0, side * v.b_b, 0.0), b, (dxw, side * v.b_b, -v.h_b1),
                                  (v.k_xb, v.k_yb, v.k_zb), (v.c_xb, v.c_yb, v.c_zb), q_pri))
        if v.k_phic > 0.0:
            bars.append(RollBar(b, car, v.k_phic))
    return VehicleData(com, mass, inertia, tuple(el), tuple(bars), v.g, lay)


def two_axle_vehicle(v, z_axle: float = 0.0) -> VehicleData:
    """A two-axle vehicle (:data:`mbsrail.core.coordinates.TWO_AXLE_TABLE`): the carbody (m_c, J_xc, J_zc,
    its CoM h_c above the axles) on two wheelsets at +-a_c (a_c the half wheelbase) through
    the primary suspension only, per axle box as the seed's: at axle height, +-b_b, on the
    wheelset's axis; k_xb, k_yb, k_zb, c_xb, c_yb, c_zb, preload m_c g / 4. The bogie and
    secondary parameters of ``v`` are not used."""
    lay = TWO_AXLE_LAYOUT
    x = lay.body_x(v.a_c, 0.0)
    height = {"wheelset": z_axle, "carbody": z_axle + v.h_c}
    com = tuple((x[b.name], 0.0, height[b.kind]) for b in lay.table)
    props = {"carbody": (v.m_c, (v.J_xc, v.J_zc, v.J_zc)), "wheelset": (v.m_w, (v.J_xw, v.J_yw, v.J_zw))}
    mass = tuple(props[b.kind][0] for b in lay.table)
    inertia = tuple(props[b.kind][1] for b in lay.table)
    car = lay.bodies.index("carbody")
    el: list[Element] = []
    for w, ws in enumerate(lay.table):
        if ws.kind != "wheelset":
            continue
        dx = lay.relative_x(ws.name, "carbody", v.a_c, 0.0)
        for side in (1.0, -1.0):
            el.append(Element(w, (0.0, side * v.b_b, 0.0), car, (dx, side * v.b_b, -v.h_c),
                              (v.k_xb, v.k_yb, v.k_zb), (v.c_xb, v.c_yb, v.c_zb), v.m_c * v.g / 4.0))
    return VehicleData(com, mass, inertia, tuple(el), (), v.g, lay)


VEHICLES = {"bogie_coach": seed_vehicle, "two_axle": two_axle_vehicle}  # by scene key vehicle.type
assert VEHICLES.keys() == LAYOUTS.keys()


def vehicle_data(v, z_axle: float = 0.0) -> VehicleData:
    """The bodies and elements of the vehicle type ``v.type`` (default: the seed's)."""
    return VEHICLES[getattr(v, "type", "bogie_coach")](v, z_axle)


def _dof(lay: Layout, b: int, name: str) -> int | None:
    return lay.dof.get(f"{lay.table[b].name}/{name}")


def roll_displacement(r: tuple[float, float, float]) -> np.ndarray:
    """(x, y, z) displacement of the point r (body axes, from the CoM) per unit roll theta_x:
    (0, -z_p, y_p)."""
    return np.array([0.0, -r[2], r[1]])


def point_rows(b: int, r: tuple[float, float, float], lay: Layout = SEED_LAYOUT) -> np.ndarray:
    """(3, n_dof): the displacement (x, y, z) of the point r of body b per unit q."""
    x_p, y_p, _ = r
    rows = np.zeros((3, lay.n_dof))
    iy, iphi, ialpha = _dof(lay, b, "y"), _dof(lay, b, "phi"), _dof(lay, b, "alpha")
    if iy is not None:
        rows[1, iy] += 1.0
    if iphi is not None:
        rows[:, iphi] += roll_displacement(r)
    if ialpha is not None:  # theta_z = alpha: (-alpha y_p, alpha x_p, 0)
        rows[0, ialpha] += -y_p
        rows[1, ialpha] += x_p
    return rows


def assemble(vd: VehicleData) -> tuple[np.ndarray, np.ndarray]:
    """(K, C) with M q'' + C q' + K q = contact loads (q as ``vd.layout.dof_names``)."""
    lay = vd.layout
    K = np.zeros((lay.n_dof, lay.n_dof))
    C = np.zeros((lay.n_dof, lay.n_dof))
    for e in vd.elements:
        B = point_rows(e.b1, e.local1, lay) - point_rows(e.b0, e.local0, lay)
        for d in range(3):
            if e.k[d] != 0.0:
                K += e.k[d] * np.outer(B[d], B[d])
            if e.c[d] != 0.0:
                C += e.c[d] * np.outer(B[d], B[d])
        # the carried weight's roll moment: +P up at z1 on b1, -P down at z0 on b0
        for b, z, f_z in ((e.b1, e.local1[2], e.preload), (e.b0, e.local0[2], -e.preload)):
            i = _dof(lay, b, "phi")
            if i is not None and f_z != 0.0:
                K[i, i] += z * f_z
    for bar in vd.roll_bars:
        Bt = np.zeros(lay.n_dof)
        i0, i1 = _dof(lay, bar.b0, "phi"), _dof(lay, bar.b1, "phi")
        if i0 is not None:
            Bt[i0] += 1.0
        if i1 is not None:
            Bt[i1] -= 1.0
        K += bar.k * np.outer(Bt, Bt)
    return K, C


def gravity_stiffness(vd: VehicleData) -> np.ndarray:
    """The part of :func:`assemble`'s K that is not an element's deflection: the carried weights'
    roll moments (diagonal, on the phi DOFs). They act on a body's roll relative to its own
    track plane; curved track's offsets between the bodies' frames (:mod:`mbsrail.model.rhs`)
    deflect only the elements, K - gravity_stiffness(vd)."""
    lay = vd.layout
    Kg = np.zeros((lay.n_dof, lay.n_dof))
    for e in vd.elements:
        for b, z, f_z in ((e.b1, e.local1[2], e.preload), (e.b0, e.local0[2], -e.preload)):
            i = _dof(lay, b, "phi")
            if i is not None and f_z != 0.0:
                Kg[i, i] += z * f_z
    return Kg


def roll_columns(vd: VehicleData) -> tuple[np.ndarray, np.ndarray]:
    """(K_r, C_r), each (n_dof, bodies): the columns that K and C would have for a roll about the
    CoM of each body that has no roll DOF (the wheelsets; zero columns for the others). Curved
    track needs them: the cant's twist rolls a wheelset's track frame, and with it the primary
    suspension's points, though the wheelset's roll is not a coordinate."""
    lay = vd.layout
    Kr = np.zeros((lay.n_dof, len(lay.table)))
    Cr = np.zeros((lay.n_dof, len(lay.table)))
    for b in range(len(lay.table)):
        if _dof(lay, b, "phi") is not None:
            continue
        for e in vd.elements:
            if b not in (e.b0, e.b1):
                continue
            B = point_rows(e.b1, e.local1, lay) - point_rows(e.b0, e.local0, lay)
            R = roll_displacement(e.local1) if b == e.b1 else -roll_displacement(e.local0)
            for d in range(3):
                Kr[:, b] += e.k[d] * B[d] * R[d]
                Cr[:, b] += e.c[d] * B[d] * R[d]
    return Kr, Cr


def pair_roll_columns(vd: VehicleData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(upper, G_k, G_c): for each body b the body its elements hang from (``upper[b]``, -1 for
    none: the carbody) and, in columns b of the (n_dof, bodies) G_k and G_c, the generalised
    forces -k_z y_0 B_z and -c_z y_0 B_z summed over those elements, y_0 the lower point's
    lateral position: the response of the vertical springs and dampers to a unit rotation of
    the lower body's points by -1 about x relative to the upper body's (the lower point at +y
    lowered by y), without its lateral part. Curved track needs them for the second-order
    roll of one canted track frame seen from another (:func:`mbsrail.model.rhs.curve_forces`)."""
    lay = vd.layout
    nb = len(lay.table)
    upper = np.full(nb, -1, dtype=np.int64)
    Gk = np.zeros((lay.n_dof, nb))
    Gc = np.zeros((lay.n_dof, nb))
    for e in vd.elements:
        if upper[e.b0] not in (-1, e.b1):
            raise ValueError(f"body {lay.table[e.b0].name} hangs from two bodies")
        upper[e.b0] = e.b1
        Bz = (point_rows(e.b1, e.local1, lay) - point_rows(e.b0, e.local0, lay))[2]
        Gk[:, e.b0] -= e.k[2] * e.local0[1] * Bz
        Gc[:, e.b0] -= e.c[2] * e.local0[1] * Bz
    return upper, Gk, Gc


def mass_matrix(vd: VehicleData) -> np.ndarray:
    """The diagonal mass matrix (n_dof,): each body's mass on y, J_x on phi, J_z on alpha."""
    lay = vd.layout
    m = np.empty(lay.n_dof)
    for b, body in enumerate(lay.table):
        for dof in body.dofs:
            m[lay.dof[f"{body.name}/{dof}"]] = {"y": vd.mass[b], "phi": vd.inertia[b][0], "alpha": vd.inertia[b][2]}[dof]
    return m


def mass_diagonal(v) -> np.ndarray:
    """:func:`mass_matrix` of the seed's vehicle with parameters ``v``."""
    return mass_matrix(seed_vehicle(v))


def stiffness_damping(v) -> tuple[np.ndarray, np.ndarray]:
    """:func:`assemble` of the seed's vehicle with parameters ``v``."""
    return assemble(seed_vehicle(v))
