"""The one compiled right-hand side of the assembled model, and the wheel/rail kernel it shares
with the Exudyn engine.

- :func:`wheelrail` turns coordinates into wheel/rail loads for every wheelset. It reads and
  writes through an index table (:func:`index_table`), so the reference engine's state
  [q, q', omega] and the coordinates of an Exudyn user function go through the same code.
- :func:`rhs` is seed eqs 3.1-3.3: M q'' + C q' + K q = contact loads, J_yw omega' = M_spin, at
  time t: the speed law gives (X, V, dV/dt) (:func:`mbsrail.physics.speed.kinematics`), the
  track look-up the alignment under each wheelset (:func:`mbsrail.physics.track.track_under`).
  RK4, solve_ivp and every Jacobian of the reference engine call it; :func:`rhs_at` is the same
  with the alignment under the wheelsets given (linearisation with respect to the track).

The primary suspension's lateral force on each wheelset (it enters the J_xw phi_w'' term of
the normal-force equation 3.19) is the wheelset's row of -K q - C q': :func:`primary_rows`
extracts those rows for engines that do not assemble K.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numba
import numpy as np

from mbsrail.core.coordinates import N_LOAD, SEED_LAYOUT, Layout
from mbsrail.core.jit import njit
from mbsrail.physics import suspension
from mbsrail.physics.profile_contact import contact_loads
from mbsrail.physics.route import Route, cant_angle, cant_rate_jump, first_boundary_after, frame_offsets, route_at
from mbsrail.physics.speed import SpeedLaw, kinematics
from mbsrail.physics.track import AlignmentGrid, track_under

# columns of an index table (one row per wheelset): what the kernel reads from q, q' and the
# spin-rate array, and where it adds F_y, M_z and the spin moment in the force vector
R_Y, R_YD, R_A, R_AD, R_PB, R_PBD, R_SPIN, W_FY, W_MZ, W_SPIN = range(10)
N_TAB = 10


def index_table(coord: Mapping[str, int], rate: Mapping[str, int] | None = None,
                force: Mapping[str, int] | None = None, lay: Layout = SEED_LAYOUT) -> np.ndarray:
    """The (wheelsets, N_TAB) index table of an engine whose coordinate of "<body>/<dof>" is
    ``coord[name]`` (the wheelset spin angle: "<wheelset>/theta"), its rates at ``rate[name]``
    (default: the same index, in the rate array) and its forces at ``force[name]`` (default:
    ``coord``). The "bogie" is each wheelset's parent in the body table ``lay`` (the carbody of a
    two-axle vehicle)."""
    rate = coord if rate is None else rate
    force = coord if force is None else force
    tab = np.empty((lay.n_wheelsets, N_TAB), dtype=np.int64)
    for j, w in enumerate(lay.wheelsets):
        b = lay.body[w].parent
        tab[j] = (coord[f"{w}/y"], rate[f"{w}/y"], coord[f"{w}/alpha"], rate[f"{w}/alpha"],
                  coord[f"{b}/phi"], rate[f"{b}/phi"], rate[f"{w}/theta"],
                  force[f"{w}/y"], force[f"{w}/alpha"], force[f"{w}/theta"])
    return tab


def reference_table(lay: Layout) -> np.ndarray:
    """The index table of the state x = [q, q', omega] (read) and of the generalised force
    vector F (n_state: q rows, then the spin moments at the omega rows)."""
    coord = dict(lay.dof)
    rate = {k: lay.n_dof + i for k, i in lay.dof.items()}
    for j, w in enumerate(lay.wheelsets):
        coord[f"{w}/theta"] = rate[f"{w}/theta"] = lay.spin_state(j)
    return index_table(coord, rate, coord, lay)


REFERENCE_TABLE = reference_table(SEED_LAYOUT)  # the seed's


class PrimaryRows(NamedTuple):
    """Wheelset j's row of K and C: entries start[j]:start[j + 1] of (q column, rate column,
    k, c) in an engine's coordinates."""

    start: np.ndarray
    qcol: np.ndarray
    rcol: np.ndarray
    k: np.ndarray
    c: np.ndarray


def primary_rows(K: np.ndarray, C: np.ndarray, coord: Mapping[str, int],
                 rate: Mapping[str, int] | None = None, lay: Layout = SEED_LAYOUT) -> PrimaryRows:
    """The nonzero entries of each wheelset's lateral row of K and C, columns mapped to an
    engine's coordinates (see :func:`index_table`). Their columns are the wheelset's and its
    bogie's DOFs only (the primary suspension)."""
    rate = coord if rate is None else rate
    start, qcol, rcol, kv, cv = [0], [], [], [], []
    for w in lay.wheelsets:
        i = lay.dof[f"{w}/y"]
        for k in np.flatnonzero((K[i] != 0.0) | (C[i] != 0.0)):
            name = lay.dof_names[k]
            qcol.append(coord[name])
            rcol.append(rate[name])
            kv.append(K[i, k])
            cv.append(C[i, k])
        start.append(len(qcol))
    return PrimaryRows(np.array(start, dtype=np.int64), np.array(qcol, dtype=np.int64),
                       np.array(rcol, dtype=np.int64), np.array(kv, dtype=float), np.array(cv, dtype=float))


@njit(inline="always")
def primary_forces(q, qr, rows, out):
    """out[j] = -(K q + C q')[wheelset j's y], summed as :func:`suspension_forces_into` does."""
    for j in range(out.size):
        acc = 0.0
        for m in range(rows.start[j], rows.start[j + 1]):
            acc -= rows.k[m] * q[rows.qcol[m]] + rows.c[m] * qr[rows.rcol[m]]
        out[j] = acc


@njit(inline="always")
def wheelrail(V, A, q, qr, spin, spin_absolute, tab, f_other, cc, zeta, zetad, zetadd, frame_yaw, f, loads):
    """Wheel/rail loads of every wheelset (rows of ``tab``) added into the force vector ``f``;
    ``loads`` (wheelsets, N_LOAD) as :data:`mbsrail.core.coordinates.LOAD_COLUMNS`.

    q, qr: coordinates and rates; ``spin``: the array holding the spin rates, either the
    perturbation omega (``spin_absolute`` False) or the spin angle's rate V/r0 + omega (True:
    the wheelsets are then braked with the vehicle, a torque J_yw V'/r0 keeping the nominal
    rolling V/r0, so omega obeys eq. 3.3c as at constant speed). ``f_other`` [N]: the
    wheelset's primary suspension lateral force; zeta, zetad, zetadd: the alignment under it;
    ``frame_yaw`` [rad/s]: the yaw rate V kappa of the wheelset's track frame on curved track,
    added to the yaw rate read (the kernel's alpha' is the absolute one: the longitudinal
    creepage's e0 alpha'/V gains the path difference e0 kappa, and the spin and the gyroscopic
    moment of eq. 3.5 the frame's turning; CURVING.md sec. 2)."""
    spin0 = V / cc.r0 if spin_absolute else 0.0
    brake = cc.J_yw * A / cc.r0 if spin_absolute else 0.0
    for j in range(tab.shape[0]):
        res = contact_loads(q[tab[j, R_Y]], qr[tab[j, R_YD]], q[tab[j, R_A]], qr[tab[j, R_AD]] + frame_yaw[j],
                            spin[tab[j, R_SPIN]] - spin0, zeta[j], zetad[j], zetadd[j],
                            q[tab[j, R_PB]], qr[tab[j, R_PBD]], f_other[j], V, cc)
        for k in range(N_LOAD):
            loads[j, k] = res[k]
        f[tab[j, W_FY]] += res[0]
        f[tab[j, W_MZ]] += res[1]
        f[tab[j, W_SPIN]] += res[2] + brake


class System(NamedTuple):
    """What the reference right-hand side reads of an assembled model (see :func:`system`)."""

    minv: np.ndarray  # (n_dof,)
    K: np.ndarray
    C: np.ndarray
    start: np.ndarray  # nonzero pattern of K, C (:func:`suspension_pattern`)
    cols: np.ndarray
    cc: tuple  # ContactConstants or ProfileContact
    law: SpeedLaw
    track: AlignmentGrid
    s_body: np.ndarray  # (wheelsets,) arc length of each wheelset relative to the leading one
    tab: np.ndarray  # the index table of the state (:func:`reference_table`)
    route: Route  # the design geometry (curvature, cant)
    bodies: CurveBodies  # what the curve terms read of the bodies


class CurveBodies(NamedTuple):
    """The bodies as the curve terms (:func:`curve_forces`) see them, in body-table order; the
    frame body (the carbody) is the one whose local track frame the others are placed in."""

    xs: np.ndarray  # (bodies,) arc length relative to the reference point (the leading wheelset) [m]
    xc: np.ndarray  # (bodies,) position ahead of the frame body [m]
    frame: int  # index of the frame body
    iy: np.ndarray  # (bodies,) index in q of y, phi, alpha (-1: the body has no such DOF)
    iphi: np.ndarray
    ialpha: np.ndarray
    m: np.ndarray  # (bodies,) mass, roll and yaw inertia, CoM height above the rail
    Jx: np.ndarray
    Jz: np.ndarray
    z: np.ndarray
    wheelset: np.ndarray  # (wheelsets,) body index of each wheelset
    Kg: np.ndarray  # (n_dof,) the gravity terms of K (diagonal, :func:`mbsrail.physics.suspension.gravity_stiffness`)
    g: float
    pivot: float  # 1.0: the cant turns the track about the inner rail, 0.0 about the centreline
    Kr: np.ndarray  # (n_dof, bodies) K's and C's columns for the roll of a body without a roll DOF
    Cr: np.ndarray  # (:func:`mbsrail.physics.suspension.roll_columns`: the wheelsets' frames in the twist)
    upper: np.ndarray  # (bodies,) the body each body's elements hang from (-1: none)
    Gk: np.ndarray  # (n_dof, bodies) the vertical elements' response to the second-order roll of a pair
    Gc: np.ndarray  # of frames (:func:`mbsrail.physics.suspension.pair_roll_columns`)


def curve_bodies(model) -> CurveBodies:
    lay, vd = model.layout, model.vehicle
    x = [c[0] for c in vd.com]
    lead = lay.bodies.index(lay.wheelsets[0])
    frame = lay.bodies.index("carbody")

    def index(dof):
        return np.array([lay.dof.get(f"{b}/{dof}", -1) for b in lay.bodies], dtype=np.int64)

    return CurveBodies(np.array([xi - x[lead] for xi in x]), np.array([xi - x[frame] for xi in x]), frame,
                       index("y"), index("phi"), index("alpha"), np.array(vd.mass, dtype=float),
                       np.array([j[0] for j in vd.inertia]), np.array([j[2] for j in vd.inertia]),
                       np.array([c[2] for c in vd.com]),
                       np.array([lay.bodies.index(w) for w in lay.wheelsets], dtype=np.int64),
                       np.diag(suspension.gravity_stiffness(vd)).copy(), float(vd.g),
                       float(model.cant_pivot == "inner_rail"), *suspension.roll_columns(vd),
                       *suspension.pair_roll_columns(vd))


def system(model) -> System:
    start, cols = suspension_pattern(model.K, model.C)
    return System(model.minv, model.K, model.C, start, cols, model.contact, model.law, model.track, model.s_body,
                  reference_table(model.layout), model.route, curve_bodies(model))


class Work(NamedTuple):
    """Scratch arrays of one right-hand side evaluation (allocated once per caller)."""

    F: np.ndarray  # (n_state,) generalised forces, the spin moments at the omega rows
    f_other: np.ndarray  # (wheelsets,)
    zetad: np.ndarray
    zetadd: np.ndarray
    frame_yaw: np.ndarray  # (wheelsets,) the yaw rate of each wheelset's track frame [rad/s]
    geo: np.ndarray  # (n_state,) curve offsets [q_geo, dq_geo/dt] (:func:`curve_geometry`)
    shifted: np.ndarray  # (n_state,) the state the suspension sees on curved track
    # (bodies, 7): kappa cos phi_t (the curvature in the track plane) and its d/ds, phi_t, dphi_t/ds,
    # d2phi_t/ds2, sin and cos phi_t
    route_at: np.ndarray
    last: np.ndarray  # (2,) X and V of the last geometry (NaN: none yet)


@njit
def make_work(n_state, n_wheelsets, n_bodies):
    return Work(np.empty(n_state), np.empty(n_wheelsets), np.empty(n_wheelsets), np.empty(n_wheelsets),
                np.zeros(n_wheelsets), np.zeros(n_state), np.zeros(n_state), np.zeros((n_bodies, 7)),
                np.full(2, np.nan))


def work(lay: Layout = SEED_LAYOUT) -> Work:
    return make_work(lay.n_state, lay.n_wheelsets, len(lay.bodies))


@njit
def suspension_pattern(K, C):
    """The columns where K or C is nonzero, row by row (CSR-like: row i owns cols[start[i]:start[i + 1]])."""
    n = K.shape[0]
    start = np.empty(n + 1, dtype=np.int64)
    cols = np.empty(n * n, dtype=np.int64)
    m = 0
    for i in range(n):
        start[i] = m
        for k in range(n):
            if K[i, k] != 0.0 or C[i, k] != 0.0:
                cols[m] = k
                m += 1
    start[n] = m
    return start, cols[:m].copy()


if numba.config.DISABLE_JIT:
    # plain-Python import (the benchmark's baseline): the vectorised numpy a user would write
    def suspension_forces_into(K, C, x, start, cols, F):
        n = K.shape[0]
        F[:n] = -(K @ x[:n]) - (C @ x[n:2 * n])
else:
    @njit(inline="always")
    def suspension_forces_into(K, C, x, start, cols, F):
        """-K q - C q' (q = x[:n], q' = x[n:2 n], n = K's size) into F[:n], over the nonzero
        entries only: bit for bit the dense sums (a skipped term is 0 q + 0 q' = 0, the state
        being finite), 5x less work (K and C are 19 % nonzero), no allocation."""
        n = K.shape[0]
        for i in range(n):
            acc = 0.0
            for m in range(start[i], start[i + 1]):
                k = cols[m]
                acc -= K[i, k] * x[k] + C[i, k] * x[n + k]
            F[i] = acc


@njit(inline="always")
def curve_geometry(X, V, sy, w):
    """Curved track's geometry at the distance X (see :func:`curve_forces`): the route under
    every body (``w.route_at``), each wheelset's frame yaw rate (``w.frame_yaw``) and the offsets
    q_geo of the bodies seen from the frame body and their rates (``w.geo`` = [q_geo, dq_geo/dt],
    n_dof each). Skipped when X and V are those of
    the previous call (RK4's second and third stages share their time)."""
    if w.last[0] == X and w.last[1] == V:
        return
    w.last[0], w.last[1] = X, V
    r, b = sy.route, sy.bodies
    ra = w.route_at
    nb = b.xs.size
    for i in range(nb):
        k, dk, h, dh, ddh = route_at(X + b.xs[i], r)
        phi, dphi, ddphi, sp, cp = cant_angle(h, dh, ddh, r.spacing)
        # the curvature in the track plane, kappa cos(phi_t) (the rest, kappa sin(phi_t), bends the
        # track out of its plane): the frames' yaw offsets, versines and yaw rate are about the
        # track's normal; a horizontal turn d psi seen in a canted frame is d psi cos(phi_t) of yaw
        ra[i, 0], ra[i, 1] = k * cp, dk * cp - k * sp * dphi
        ra[i, 2], ra[i, 3], ra[i, 4], ra[i, 5], ra[i, 6] = phi, dphi, ddphi, sp, cp
    for j in range(b.wheelset.size):  # each wheelset's frame yaw rate about the track's normal, read by wheelrail
        w.frame_yaw[j] = V * ra[b.wheelset[j], 0]
    c = b.frame
    n = sy.minv.size
    geo = w.geo
    for i in range(2 * n):
        geo[i] = 0.0
    for i in range(nb):
        if i == c:
            continue
        Y, Th, dY, dTh = frame_offsets(X + b.xs[c], b.xc[i], r, ra[c, 0], ra[i, 0])
        # the cant turns body i's frame by -(phi_t(s_i) - phi_t(s_c)) about x in the seed's roll
        # sense (h > 0 lowers the +y side, physics.route), a seed roll of -tw
        tw, dtw = ra[i, 2] - ra[c, 2], ra[i, 3] - ra[c, 3]
        if b.iy[i] >= 0:
            geo[b.iy[i]] = Y + b.z[i] * tw
            geo[n + b.iy[i]] = V * (dY + b.z[i] * dtw)
        if b.iphi[i] >= 0:
            geo[b.iphi[i]] = -tw
            geo[n + b.iphi[i]] = -V * dtw
        if b.ialpha[i] >= 0:
            geo[b.ialpha[i]] = Th
            geo[n + b.ialpha[i]] = V * dTh


@njit(inline="always")
def twist_roll_forces(V, sy, w, F):
    """Add into F (n_dof) the element forces of the twist's roll of every body without a roll DOF
    (the wheelsets): -(K_r roll + C_r roll'), the roll -(phi_t(s_i) - phi_t(s_frame)) in the
    seed's sense, as :func:`curve_geometry` gives the bodies with one."""
    b, ra = sy.bodies, w.route_at
    c = b.frame
    n = sy.minv.size
    for i in range(b.xs.size):
        if b.iphi[i] >= 0 or i == c:
            continue
        roll, rate = -(ra[i, 2] - ra[c, 2]), -V * (ra[i, 3] - ra[c, 3])
        if roll == 0.0 and rate == 0.0:
            continue
        for k in range(n):
            F[k] -= b.Kr[k, i] * roll + b.Cr[k, i] * rate


@njit(inline="always")
def pair_roll_forces(x, sy, w, F):
    """Add into F (n_dof) the vertical elements' forces from the second-order roll between the
    canted track frames of a lower body i and the body p it hangs from (docs/guide/curves.md):
    frame i is frame p turned by the horizontal heading difference dpsi about the vertical,
    which in p's canted axes is the axis (0, -sin phi_t, cos phi_t); to second order, with body
    i yawed by alpha_i in its frame, that lowers i's point at lateral y by
    eps y, eps = sin phi_t (cos phi_t dpsi^2 / 2 + dpsi alpha_i) (the linear offsets have none of
    it), a roll of -eps for the vertical springs and dampers (G_k, G_c). dpsi = (Theta_i -
    Theta_p) / cos phi_t from the yaw offsets (:func:`curve_geometry`), the cant the pair's mean."""
    b, ra, geo = sy.bodies, w.route_at, w.geo
    n = sy.minv.size
    for i in range(b.xs.size):
        p = b.upper[i]
        if p < 0:
            continue
        sp, cp = 0.5 * (ra[i, 5] + ra[p, 5]), 0.5 * (ra[i, 6] + ra[p, 6])
        if sp == 0.0:
            continue
        ia, ja = b.ialpha[i], b.ialpha[p]
        dpsi, dpsi_t = (geo[ia] - geo[ja]) / cp, (geo[n + ia] - geo[n + ja]) / cp
        a, a_t = x[ia], x[n + ia]
        eps = sp * (0.5 * cp * dpsi * dpsi + dpsi * a)
        eps_t = sp * (cp * dpsi * dpsi_t + dpsi_t * a + dpsi * a_t)
        for k in range(n):
            F[k] += eps * b.Gk[k, i] + eps_t * b.Gc[k, i]


@njit(inline="always")
def curve_forces(X, V, A, x, sy, zeta, zetad, zetadd, F, w):
    """The suspension forces on curved track and the terms curvature adds (CURVING.md sec. 2;
    derivation in docs/guide/curves.md) into the generalised forces F, every body described in
    its own local track frame at its own arc length s_i = X + xs_i (y from the centreline,
    alpha from the local tangent, phi from the local track plane):

    - the suspension deflections between bodies at different s: body i as seen from the frame
      body's (the carbody's) local frame sits at y_i + Y_i + z_i dphi_i, phi_i - dphi_i,
      alpha_i + Theta_i (Y, Theta: :func:`mbsrail.physics.route.frame_offsets`, the versines
      and the yaw offsets, from the curvature in the track plane k = kappa cos phi_t;
      dphi_i = phi_t(s_i) - phi_t(s_frame), the cant's twist, a seed roll of -dphi_i about the
      rail-level centreline since h > 0 lowers the +y side), so the elements act on q + q_geo and
      q' + dq_geo/dt (:func:`curve_geometry`), the wheelsets' frames rolling with the twist
      through :func:`twist_roll_forces`, and the gravity terms of K on each body's own roll q only
      (they are added back for q_geo: K_g is diagonal);
    - to second order in the heading difference dpsi between a body's frame and that of the
      body it hangs from, the vertical elements' share of the frames' relative turn about the
      vertical: a roll of eps = sin phi_t (cos phi_t dpsi^2 / 2 + dpsi alpha) (:func:`pair_roll_forces`);
    - on every body's y the in-plane lateral acceleration of its frame: the cant deficiency
      -m (V^2 kappa cos phi_t - g sin phi_t), and - m z (V^2 phi_t'' + A phi_t') from the
      frame's roll acceleration at the CoM's height z; the centripetal acceleration the CoM
      lacks by running y cos phi_t + z sin phi_t nearer the curve's centre than the centreline,
      +m (V kappa)^2 cos phi_t (y cos phi_t + z sin phi_t); on phi +J_x (V^2 phi_t'' + A phi_t'),
      on alpha -J_z (V^2 k' + A k) (the frame's roll and yaw accelerations);
    - per wheelset the frame's yaw rate V k (``w.frame_yaw`` from :func:`curve_geometry`, read by
      :func:`wheelrail`) and the gyroscopic moment of the frame's roll rate, +J_yw (V/r0) V phi_t' on alpha (the spin
      J_yw V/r0 about +y turned at -V phi_t' about x);
    - ``track.route.cant_pivot: inner_rail``: the centreline moves l_r (1 - cos phi_t) towards
      the curve's centre, which the wheelsets see as alignment (added to zeta and its rates).
    """
    curve_geometry(X, V, sy, w)
    b, ra, geo, xs = sy.bodies, w.route_at, w.geo, w.shifted
    n = sy.minv.size
    for i in range(2 * n):
        xs[i] = x[i] + geo[i]
    suspension_forces_into(sy.K, sy.C, xs, sy.start, sy.cols, F)
    for i in range(n):
        F[i] += b.Kg[i] * geo[i]
    twist_roll_forces(V, sy, w, F)
    pair_roll_forces(x, sy, w, F)
    V2 = V * V
    for i in range(b.xs.size):
        k, dk, dphi, ddphi, sp, cp = ra[i, 0], ra[i, 1], ra[i, 3], ra[i, 4], ra[i, 5], ra[i, 6]
        roll_acc = V2 * ddphi + A * dphi
        if b.iy[i] >= 0:
            F[b.iy[i]] += -b.m[i] * (V2 * k - b.g * sp) - b.m[i] * b.z[i] * roll_acc  # k = kappa cos phi_t
            # the CoM is y cos phi_t + z sin phi_t nearer the curve's centre than the centreline:
            # its centripetal acceleration is that much smaller, (V kappa)^2 per metre
            F[b.iy[i]] += b.m[i] * V2 * (k / cp) * k * (x[b.iy[i]] * cp + b.z[i] * sp)
        if b.iphi[i] >= 0:
            F[b.iphi[i]] += b.Jx[i] * roll_acc
        if b.ialpha[i] >= 0:
            F[b.ialpha[i]] -= b.Jz[i] * (V2 * dk + A * k)
    half = 0.5 * sy.route.spacing
    for j in range(b.wheelset.size):
        i = b.wheelset[j]
        dphi, ddphi, sp, cp = ra[i, 3], ra[i, 4], ra[i, 5], ra[i, 6]
        F[b.ialpha[i]] += sy.cc.J_yw * V / sy.cc.r0 * V * dphi
        if b.pivot != 0.0:
            sg = 1.0 if sp >= 0.0 else -1.0
            d1 = half * sp * dphi  # d/ds of l_r (1 - cos phi)
            d2 = half * (cp * dphi * dphi + sp * ddphi)
            zeta[j] += sg * half * (1.0 - cp)
            zetad[j] += sg * V * d1
            zetadd[j] += sg * (V2 * d2 + A * d1)


@njit(inline="always")
def frame_kicks(X0, X1, V, sy, x):
    """The jumps of the state's rates where a body passes a kink in the cant (a clothoid's end, a
    CSV row) between the distances X0 and X1 at speed V: there the track frame's roll rate jumps
    by -V dphi (dphi the jump of dphi_t/ds, :func:`mbsrail.physics.route.cant_rate_jump`; a seed
    roll of -phi_t), an impulse of the frame's roll acceleration. The bodies' absolute velocities
    do not jump (no force is impulsive), so their rates relative to the frame do: phi' by +V dphi,
    y' by -z V dphi at the CoM's height z (wheelsets included, their roll following the rails).
    A time integrator applies them after the step in which the body passed (first order in the
    step); in the Exudyn engine the bodies' bases follow the kink by themselves."""
    r, b = sy.route, sy.bodies
    n = sy.minv.size
    k = first_boundary_after(X0 + b.xs.min(), r)
    if k >= r.s.size or r.s[k] > X1 + b.xs.max():  # no body passed a boundary: the usual step
        return
    for i in range(b.xs.size):
        sa, sb = X0 + b.xs[i], X1 + b.xs[i]
        k = first_boundary_after(sa, r)
        while k < r.s.size and r.s[k] <= sb:
            d = cant_rate_jump(r, k)
            if d != 0.0:
                if b.iy[i] >= 0:
                    x[n + b.iy[i]] -= b.z[i] * V * d
                if b.iphi[i] >= 0:
                    x[n + b.iphi[i]] += V * d
            k += 1


@njit(inline="always")
def rhs_given(X, V, A, x, sy, zeta, zetad, zetadd, xdot, loads, w):
    """dx/dt with the alignment under each wheelset given (and the vehicle's reference point at
    the distance X along the route); fills ``loads`` as a by-product."""
    F = w.F
    if sy.route.curved != 0.0:
        curve_forces(X, V, A, x, sy, zeta, zetad, zetadd, F, w)
    else:  # straight track: no curve term at all (bit for bit the straight model)
        suspension_forces_into(sy.K, sy.C, x, sy.start, sy.cols, F)
    tab = sy.tab
    n = sy.minv.size
    for j in range(tab.shape[0]):
        F[tab[j, W_SPIN]] = 0.0
        w.f_other[j] = F[tab[j, W_FY]]
    wheelrail(V, A, x, x, x, False, tab, w.f_other, sy.cc, zeta, zetad, zetadd, w.frame_yaw, F, loads)
    for i in range(n):
        xdot[i] = x[n + i]
        xdot[n + i] = F[i] * sy.minv[i]
    for j in range(tab.shape[0]):
        xdot[tab[j, W_SPIN]] = F[tab[j, W_SPIN]] / sy.cc.J_yw


@njit
def rhs(t, x, sy, xdot, loads, zeta, w):
    """dx/dt at time t; fills ``loads`` (wheelsets, N_LOAD) and ``zeta`` (wheelsets,) as by-products."""
    X, V, A = kinematics(t, sy.law)
    track_under(X, V, A, sy.s_body, sy.track, zeta, w.zetad, w.zetadd)
    rhs_given(X, V, A, x, sy, zeta, w.zetad, w.zetadd, xdot, loads, w)


@njit
def rhs_at(x, V, minv, K, C, cc, zeta, zetad, zetadd, xdot, loads, tab):
    """dx/dt at speed V (no acceleration) with the alignment under each wheelset given:
    ``zeta`` and its time derivatives ``zetad``, ``zetadd`` (linearisation with respect to
    the track); ``tab`` the state's index table (:func:`reference_table`). Only what
    :func:`rhs_given` reads of a :class:`System` is needed."""
    start, cols = suspension_pattern(K, C)
    z1 = np.zeros(1)
    i1 = np.zeros(1, dtype=np.int64)
    straight = Route(np.array([0.0, 1.0]), z1, z1, z1, z1, z1, 1.5, 0.0)
    z11 = np.zeros((1, 1))
    nobody = CurveBodies(z1, z1, 0, i1, i1, i1, z1, z1, z1, z1, i1, z1, 9.81, 0.0, z11, z11, i1 - 1, z11, z11)
    sy = System(minv, K, C, start, cols, cc, SpeedLaw(z1, z1, z1, z1), AlignmentGrid(z1, z1, z1, 1.0), z1, tab,
                straight, nobody)
    w = make_work(x.size, zeta.size, 1)
    rhs_given(0.0, V, 0.0, x, sy, zeta, zetad, zetadd, xdot, loads, w)
