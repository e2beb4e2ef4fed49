"""The wheel/rail user function of both Exudyn formulations (compiled, no Exudyn import).

A user function (the kinematic tree's ``forceUserFunction`` over its 21 joint coordinates, or
the rigid-body formulation's ``ObjectGenericODE2`` over the wheelset, bogie and spin nodes)
hands over its coordinates and velocities; :func:`exudyn_wheelrail` turns them into wheel/rail
loads with exactly the assembled model's kernels: the speed law and the track look-up
(:func:`mbsrail.physics.speed.kinematics`, :func:`mbsrail.physics.track.track_under`), the
primary suspension's lateral force from the model's K and C rows
(:func:`mbsrail.model.rhs.primary_rows`) and the wheel/rail loads
(:func:`mbsrail.model.rhs.wheelrail`), through the formulation's index table. All arithmetic is
inside numba: in Exudyn the cost is the Python arithmetic, not the callback (EXUDYN.md).

The tree coordinate layout (:func:`tree_layout`, derived from the model's body table; the
module's TREE_* names are the seed's): per body its DOFs (``Body.dofs``, a wheelset's with its
spin angle theta) in the one canonical order of :data:`DOF_SLOTS`, for the seed carbody and
bogies [y, yaw alpha, roll phi], wheelsets [y, yaw alpha, spin angle theta]. Both formulations
report their samples in this layout, and build their bodies from the same table: the kinematic
tree's joints, the rigid formulation's node coordinates and which of them are locked.
"""
from __future__ import annotations

from functools import cache
from typing import NamedTuple

import numpy as np

from mbsrail.core.coordinates import N_LOAD, SEED_LAYOUT, Body, Layout
from mbsrail.core.jit import njit
from mbsrail.model.rhs import (
    PrimaryRows,
    System,
    Work,
    curve_geometry,
    index_table,
    primary_forces,
    primary_rows,
    twist_roll_forces,
    wheelrail,
    work,
)
from mbsrail.physics.route import PoseTable, cant_angle, pose_at, route_at
from mbsrail.physics.speed import SpeedLaw, kinematics
from mbsrail.physics.track import AlignmentGrid, track_under


class DofSlot(NamedTuple):
    """Where one DOF name lives in the Exudyn formulations."""

    joint: str  # the kinematic tree's joint (an exudyn.JointType name)
    rigid: int | None  # its coordinate of a NodeRigidBodyRxyz [x, y, z, rot_x, rot_y, rot_z]
    planar: int | None  # its coordinate of a NodeRigidBody2D [x, y, rot_z]; None: a planar node has none


# Every DOF name the Exudyn formulations know, in the canonical order of a body's coordinates
# (the kinematic tree's chain: translations, then yaw, pitch, roll, the Tait-Bryan z-y-x sequence).
# A wheelset's spin angle theta (not in Body.dofs: the formulations add it) takes the pitch slot,
# a rotation about the axle; the rigid formulation keeps it on separate spin nodes (rigid None).
DOF_SLOTS: dict[str, DofSlot] = {
    "x": DofSlot("PrismaticX", 0, 0),
    "y": DofSlot("PrismaticY", 1, 1),
    "z": DofSlot("PrismaticZ", 2, None),
    "alpha": DofSlot("RevoluteZ", 5, 2),
    "pitch": DofSlot("RevoluteY", 4, None),
    "theta": DofSlot("RevoluteY", None, None),
    "phi": DofSlot("RevoluteX", 3, None),
}
SPIN = "theta"


def tree_dofs(body: Body) -> tuple[str, ...]:
    """Body ``body``'s coordinates in the Exudyn formulations: its DOFs, a wheelset's with its spin
    angle theta, in the canonical order of :data:`DOF_SLOTS` whatever their order in ``Body.dofs``.
    ValueError for a DOF name the formulations do not know, a repeated one, or a wheelset's pitch
    (its spin is theta)."""
    unknown = [d for d in body.dofs if d not in DOF_SLOTS or d == SPIN]
    if unknown:
        known = ", ".join(d for d in DOF_SLOTS if d != SPIN)
        raise ValueError(f"body {body.name!r}: DOF {unknown[0]!r} is not one the Exudyn formulations know "
                         f"({known}; a wheelset's spin {SPIN!r} they add themselves)")
    if len(set(body.dofs)) != len(body.dofs):
        raise ValueError(f"body {body.name!r}: a DOF listed twice in {body.dofs}")
    names = body.dofs
    if body.kind == "wheelset":
        if "pitch" in names:
            raise ValueError(f"wheelset {body.name!r}: DOF 'pitch' is its spin, which the formulations add as {SPIN!r}")
        names = names + (SPIN,)
    order = list(DOF_SLOTS)
    return tuple(sorted(names, key=order.index))


class TreeLayout(NamedTuple):
    """The tree coordinates of one body table."""

    coords: tuple[str, ...]
    at: dict[str, int]  # name -> tree coordinate
    n: int
    of_q: np.ndarray  # reference DOF i -> tree coordinate
    spin: np.ndarray  # wheelset j's spin angle -> tree coordinate


@cache
def tree_layout(lay: Layout) -> TreeLayout:
    """Every body's :func:`tree_dofs`, in body-table order."""
    coords = tuple(f"{b.name}/{d}" for b in lay.table for d in tree_dofs(b))
    index = {name: i for i, name in enumerate(coords)}
    return TreeLayout(coords, index, len(coords), np.array([index[n] for n in lay.dof_names]),
                      np.array([index[f"{w}/theta"] for w in lay.wheelsets]))


_SEED_TREE = tree_layout(SEED_LAYOUT)  # the seed's, under the module-level names
TREE_COORDS, TREE, N_TREE, TREE_OF_Q, TREE_SPIN = _SEED_TREE


class WheelRailArgs(NamedTuple):
    """What the user function needs of the assembled model, in one formulation's coordinates."""

    tab: np.ndarray  # index table (mbsrail.model.rhs.index_table)
    rows: PrimaryRows
    law: SpeedLaw
    track: AlignmentGrid
    s_body: np.ndarray
    cc: tuple


def wheelrail_args(model, coord: dict[str, int]) -> WheelRailArgs:
    """The arguments of :func:`exudyn_wheelrail` for a formulation whose coordinate of
    "<body>/<dof>" is ``coord[name]`` (rates at the same indices of q_t)."""
    lay = model.layout
    return WheelRailArgs(index_table(coord, lay=lay), primary_rows(model.K, model.C, coord, lay=lay), model.law,
                         model.track, model.s_body, model.contact)


class Scratch(NamedTuple):
    """The user function's work arrays (few of them: each array costs the compiled entry point
    an unboxing per call, 5 calls per RK44 step)."""

    f: np.ndarray  # the user function's force vector
    loads: np.ndarray  # (wheelsets, N_LOAD)
    track: np.ndarray  # (5, wheelsets): zeta, d zeta/dt, d2 zeta/dt2, the primary lateral force, frame yaw (0)


def scratch(n_coords: int, n_wheelsets: int = SEED_LAYOUT.n_wheelsets) -> Scratch:
    return Scratch(np.zeros(n_coords), np.zeros((n_wheelsets, N_LOAD)), np.zeros((5, n_wheelsets)))


@njit
def exudyn_wheelrail(t, q, qt, a, s):
    """Generalised wheel/rail forces ``s.f`` on the coordinates ``q`` at time t (entries not in
    the index table are zeroed); fills the by-products ``s.loads`` and zeta (``s.track[0]``).

    F_y acts on the wheelset's lateral coordinate, M_z (with the explicit gyroscopic moment) on
    its yaw coordinate, M_spin (eq. 3.3c, plus the braking torque under a speed law) on its spin
    angle, whose rate is V/r0 + omega."""
    f = s.f
    for i in range(f.size):
        f[i] = 0.0
    zeta, zetad, zetadd, f_other, frame_yaw = s.track[0], s.track[1], s.track[2], s.track[3], s.track[4]
    X, V, A = kinematics(t, a.law)
    track_under(X, V, A, a.s_body, a.track, zeta, zetad, zetadd)
    primary_forces(q, qt, a.rows, f_other)
    wheelrail(V, A, q, qt, qt, True, a.tab, f_other, a.cc, zeta, zetad, zetadd, frame_yaw, f, s.loads)


@njit
def loads_history(t, q, qt, a, s, out_loads, out_zeta):
    """:func:`exudyn_wheelrail` at every output sample (rows of t, and of q, qt in the tree
    layout that both formulations report), for the channels."""
    for r in range(t.size):
        exudyn_wheelrail(t[r], q[r], qt[r], a, s)
        out_loads[r] = s.loads
        out_zeta[r] = s.track[0]


# --- curved track: the bodies move along the route in inertial coordinates (:mod:`._exudyn_route`)

class RouteArgs(NamedTuple):
    """What the curved-track user function needs: the wheel/rail arguments in the route tree's
    coordinates, the reference system (for the suspension offsets that the primary lateral force
    of the normal-force equation sees), the route's plan view, and the prescribed coordinates."""

    wr: WheelRailArgs
    sy: System
    pose: PoseTable
    base: np.ndarray  # (bodies, 4) tree index of each body's track x, y, heading and cant roll
    of_q: np.ndarray  # (n_dof,) tree index of each reference DOF
    drive: np.ndarray  # (3,) the large mass [kg, kg m2], and the drive's frequency omega [rad/s] and damping ratio
    heave: np.ndarray  # (bodies,) tree index of each body's normal coordinate, its heave or z (-1: none)


class RouteScratch(NamedTuple):
    f: np.ndarray
    loads: np.ndarray
    track: np.ndarray  # (4, wheelsets): zeta, d zeta/dt, d2 zeta/dt2, the primary lateral force
    w: Work  # the reference's curve work arrays (route under every body, frame yaw rates, q_geo)
    qs: np.ndarray  # (coordinates,) q and q' shifted by q_geo (the primary lateral force's input)
    qts: np.ndarray
    base: np.ndarray  # (4, 3) one body's base motion (:func:`base_motion`)


def route_scratch(n_coords: int, sy: System) -> RouteScratch:
    nw = sy.tab.shape[0]
    return RouteScratch(np.zeros(n_coords), np.zeros((nw, N_LOAD)), np.zeros((4, nw)),
                        work(sy), np.zeros(n_coords), np.zeros(n_coords),
                        np.zeros((4, 3)))


@njit(inline="always")
def base_motion(si, V, A, a, out):
    """The four base coordinates of a body at arc length si (track x, y, heading, cant roll) and
    their first and second time derivatives at speed V and acceleration A: ``out[m]`` = (value,
    rate, acceleration) = (r, r' V, r'' V^2 + r' A) from r(s) and its s-derivatives. The cant
    turns the track plane by -phi_t about x (h > 0 lowers the +y side: :mod:`mbsrail.physics.route`)."""
    px, py, th = pose_at(si, a.pose)
    k, dk, h, dh, ddh = route_at(si, a.sy.route)
    phi, dphi, ddphi, sp, cp = cant_angle(h, dh, ddh, a.sy.route.spacing)
    c, sn = np.cos(th), np.sin(th)
    out[0, 0], out[0, 1], out[0, 2] = px, c, -k * sn
    out[1, 0], out[1, 1], out[1, 2] = py, sn, k * c
    out[2, 0], out[2, 1], out[2, 2] = th, k, dk
    out[3, 0], out[3, 1], out[3, 2] = -phi, -dphi, -ddphi
    for m in range(4):
        r1, r2 = out[m, 1], out[m, 2]
        out[m, 1] = r1 * V
        out[m, 2] = r2 * V * V + r1 * A


def base_reference(t: float, a: RouteArgs) -> tuple[np.ndarray, np.ndarray]:
    """(values, rates), each (bodies, 4), of every body's base coordinates at time t."""
    X, V, A = kinematics(t, a.wr.law)
    out = np.zeros((4, 3))
    val = np.zeros(a.base.shape, dtype=float)
    rate = np.zeros(a.base.shape, dtype=float)
    for i in range(a.base.shape[0]):
        base_motion(X + a.sy.bodies.xs[i], V, A, a, out)
        val[i], rate[i] = out[:, 0], out[:, 1]
    return val, rate


@njit
def exudyn_route_wheelrail(t, q, qt, a, s):
    """The curved-track user function: generalised forces ``s.f`` on the route tree's coordinates.

    - Each body's base chain (track x, y, heading psi, cant roll -phi_t at its arc length
      s_i = X + xs_i) is driven along the route by the large-mass method: the base carries a mass
      M far above the vehicle's, and the drive force M (a_ref + omega^2 e + 2 zeta omega e') gives it
      the route's acceleration a_ref = q_ref'' V^2 + q_ref' dV/dt, any error e decaying at omega
      (the vehicle's reaction moves it by about F / (M omega^2), below 1e-7 m here). Exudyn's
      explicit solver has no prescribed motion (a CoordinateConstraint's offset function is
      ignored by its constraint elimination, measured), and this keeps RK44's 4th order.
    - The wheel/rail loads are the shared kernel's in each wheelset's local track frame: the tree's
      free coordinates (y, alpha, theta) are measured from the local frame, whose yaw rate about
      the track's normal, V kappa cos(phi_t), is the kernel's ``frame_yaw``. The primary lateral
      force of the normal-force equation is the wheelset's row of K and C on q + q_geo, with the
      wheelsets' twist roll (as in the reference engine).
    Inertia (centrifugal, gravity in cant, the frame's yaw and roll accelerations, gyroscopic
    moments of the spinning wheelsets) and the suspension forces between bodies at different arc
    lengths are Exudyn's own."""
    f = s.f
    for i in range(f.size):
        f[i] = 0.0
    wr, sy = a.wr, a.sy
    zeta, zetad, zetadd, f_other = s.track[0], s.track[1], s.track[2], s.track[3]
    X, V, A = kinematics(t, wr.law)
    track_under(X, V, A, wr.s_body, wr.track, zeta, zetad, zetadd)
    M, om, dr = a.drive[0], a.drive[1], a.drive[2]
    k_p, k_d = om * om, 2.0 * dr * om
    ref = s.base
    for i in range(a.base.shape[0]):
        base_motion(X + sy.bodies.xs[i], V, A, a, ref)
        for m in range(4):
            j = a.base[i, m]
            f[j] = M * (ref[m, 2] + k_p * (ref[m, 0] - q[j]) + k_d * (ref[m, 1] - qt[j]))
        if a.heave[i] >= 0:
            # what the base carried along the canted frame's normal before the heave was free: the
            # weight and the centripetal force's normal component, m (g cos phi_t + V^2 kappa sin phi_t)
            k, _, h, dh, ddh = route_at(X + sy.bodies.xs[i], sy.route)
            _, _, _, sp, cp = cant_angle(h, dh, ddh, sy.route.spacing)
            f[a.heave[i]] = sy.bodies.m[i] * (sy.bodies.g * cp + V * V * k * sp)
    curve_geometry(X, V, sy, s.w)
    geo, n = s.w.geo, a.of_q.size
    for i in range(q.size):
        s.qs[i] = q[i]
        s.qts[i] = qt[i]
    for i in range(n):
        s.qs[a.of_q[i]] += geo[i]
        s.qts[a.of_q[i]] += geo[n + i]
    primary_forces(s.qs, s.qts, wr.rows, f_other)
    roll = s.w.F  # the twist's roll of the wheelsets' frames on the primary suspension (as the reference)
    for i in range(n):
        roll[i] = 0.0
    twist_roll_forces(V, sy, s.w, roll)
    for j in range(sy.bodies.wheelset.size):
        f_other[j] += roll[sy.bodies.iy[sy.bodies.wheelset[j]]]
    Kg = sy.bodies.Kg  # the carried weights' roll moments, -K_g phi on each body's own roll
    for i in range(n):
        if Kg[i] != 0.0:
            f[a.of_q[i]] -= Kg[i] * q[a.of_q[i]]
    wheelrail(V, A, q, qt, qt, True, wr.tab, f_other, wr.cc, zeta, zetad, zetadd, s.w.frame_yaw, f, s.loads)


@njit
def route_loads_history(t, q, qt, a, s, out_loads, out_zeta):
    """:func:`exudyn_route_wheelrail` at every output sample (rows of the route tree's q, qt)."""
    for r in range(t.size):
        exudyn_route_wheelrail(t[r], q[r], qt[r], a, s)
        out_loads[r] = s.loads
        out_zeta[r] = s.track[0]
