"""The one compiled right-hand side of the assembled model, and the wheel/rail kernel it shares
with the Exudyn engine.

- :func:`wheelrail` turns coordinates into wheel/rail loads for every wheelset. It reads and
  writes through an index table (:func:`index_table`), so the reference engine's state
  [q, q', omega] and the coordinates of an Exudyn user function go through the same code.
- :func:`rhs` is seed eqs 3.1-3.3: M q'' + C q' + K q = contact loads, J_yw omega' = M_spin, at
  time t: the speed law gives (X, V, dV/dt) (:func:`mbsrail.physics.speed.kinematics`), the
  curve terms are brought up to date (:func:`curve_forces`), the track look-up gives the
  alignment under each wheelset (:func:`mbsrail.physics.track.track_at`). solve_ivp and the
  occasional caller use it; the compiled loops (RK4, every Jacobian of the reference engine)
  call its core :func:`rhs_xva` with the arrays taken out once (:func:`unpacked`), compiled for
  straight and for curved track. :func:`rhs_at` is the same with the alignment under the
  wheelsets given (linearisation with respect to the track).

The primary suspension's lateral force on each wheelset (it enters the J_xw phi_w'' term of
the normal-force equation 3.19) is the wheelset's row of -K q - C q': :func:`primary_rows`
extracts those rows for engines that do not assemble K.
"""
from __future__ import annotations

import weakref
from collections.abc import Mapping
from typing import NamedTuple

import numba
import numpy as np

from mbsrail.core.coordinates import N_LOAD, SEED_LAYOUT, Layout
from mbsrail.core.jit import njit
from mbsrail.physics import suspension
from mbsrail.physics.profile_contact import contact_loads
from mbsrail.physics.route import (
    Route,
    cant_angle,
    cant_rate_jump,
    first_boundary_after,
    frame_offsets,
    route_in,
    section_of,
)
from mbsrail.physics.speed import SpeedLaw, kinematics
from mbsrail.physics.track import AlignmentGrid, track_at, track_under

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


class SparseColumns(NamedTuple):
    """Two (n_dof, bodies) matrices' columns by their nonzero entries: column i owns the entries
    start[i]:start[i + 1] at the rows ``row`` (a column has one or two: a full loop over n_dof
    rows cost more than the curve terms' arithmetic)."""

    start: np.ndarray
    row: np.ndarray
    k: np.ndarray
    c: np.ndarray


def sparse_columns(Kc: np.ndarray, Cc: np.ndarray) -> SparseColumns:
    start, row = [0], []
    for i in range(Kc.shape[1]):
        row += [k for k in range(Kc.shape[0]) if Kc[k, i] != 0.0 or Cc[k, i] != 0.0]
        start.append(len(row))
    r = np.array(row, dtype=np.int64)
    col = np.repeat(np.arange(Kc.shape[1]), np.diff(start))
    return SparseColumns(np.array(start, dtype=np.int64), r, Kc[r, col].astype(float), Cc[r, col].astype(float))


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
    # K's and C's columns for the roll of a body without a roll DOF (the wheelsets' frames in the
    # twist, :func:`mbsrail.physics.suspension.roll_columns`), by their nonzero entries (:func:`sparse_columns`)
    roll: SparseColumns
    upper: np.ndarray  # (bodies,) the body each body's elements hang from (-1: none)
    # the vertical elements' response to the second-order roll of a pair of frames
    # (:func:`mbsrail.physics.suspension.pair_roll_columns`' G_k, G_c), by their nonzero entries
    pair: SparseColumns
    linear: LinearTerms  # where the curve terms linear in the state act


class LinearTerms(NamedTuple):
    """The curve terms linear in the state as a sparse matrix, F[row] += value x[col], its values
    set once per time by :func:`curve_forces` from ``w.lin`` (bodies, 3) of the entry's body:
    kind 0 (the CoM's radius on y) lin[b, 0]; kind 1 (the frames' second-order roll, on alpha)
    lin[b, 1] G_k + lin[b, 2] G_c; kind 2 (the same, on alpha') lin[b, 1] G_c, with G_k, G_c the
    pair columns' entry ``m``."""

    row: np.ndarray
    col: np.ndarray
    body: np.ndarray
    kind: np.ndarray
    m: np.ndarray


def linear_terms(iy: np.ndarray, ialpha: np.ndarray, upper: np.ndarray, pair: SparseColumns, n_dof: int) -> LinearTerms:
    e: list[tuple[int, int, int, int, int]] = []
    for b in range(iy.size):
        if iy[b] >= 0:
            e.append((iy[b], iy[b], b, 0, 0))
        if upper[b] >= 0 and ialpha[b] >= 0:
            for m in range(pair.start[b], pair.start[b + 1]):
                e += [(pair.row[m], ialpha[b], b, 1, m), (pair.row[m], n_dof + ialpha[b], b, 2, m)]
    a = np.array(e, dtype=np.int64).reshape(-1, 5)
    return LinearTerms(*(a[:, c].copy() for c in range(5)))


def curve_bodies(model) -> CurveBodies:
    lay, vd = model.layout, model.vehicle
    x = [c[0] for c in vd.com]
    lead = lay.bodies.index(lay.wheelsets[0])
    frame = lay.bodies.index("carbody")

    upper, Gk, Gc = suspension.pair_roll_columns(vd)
    pair = sparse_columns(Gk, Gc)

    def index(dof):
        return np.array([lay.dof.get(f"{b}/{dof}", -1) for b in lay.bodies], dtype=np.int64)

    iy, ialpha = index("y"), index("alpha")
    return CurveBodies(np.array([xi - x[lead] for xi in x]), np.array([xi - x[frame] for xi in x]), frame,
                       iy, index("phi"), ialpha, np.array(vd.mass, dtype=float),
                       np.array([j[0] for j in vd.inertia]), np.array([j[2] for j in vd.inertia]),
                       np.array([c[2] for c in vd.com]),
                       np.array([lay.bodies.index(w) for w in lay.wheelsets], dtype=np.int64),
                       np.diag(suspension.gravity_stiffness(vd)).copy(), float(vd.g),
                       float(model.cant_pivot == "inner_rail"), sparse_columns(*suspension.roll_columns(vd)),
                       upper, pair, linear_terms(iy, ialpha, upper, pair, lay.n_dof))


# each live Model's System, by identity: a Model is frozen and nothing writes to its arrays, and
# building one cost about 1.3 ms (mostly the curve bodies' columns; cProfile of reference.simulate
# on ref.yaml, 2026-12-21), twice per reference run (of some 70 ms) and once per Jacobian
_SYSTEMS: dict[int, System] = {}


def system(model) -> System:
    """The :class:`System` of an assembled model, built once per model (it lives as long as the model)."""
    key = id(model)
    sy = _SYSTEMS.get(key)
    if sy is None:
        start, cols = suspension_pattern(model.K, model.C)
        sy = System(model.minv, model.K, model.C, start, cols, model.contact, model.law, model.track, model.s_body,
                    reference_table(model.layout), model.route, curve_bodies(model))
        _SYSTEMS[key] = sy
        weakref.finalize(model, _SYSTEMS.pop, key, None)
    return sy


class Work(NamedTuple):
    """Scratch arrays of one right-hand side evaluation (allocated once per caller)."""

    F: np.ndarray  # (n_state,) generalised forces, the spin moments at the omega rows
    f_other: np.ndarray  # (wheelsets,)
    zetad: np.ndarray
    zetadd: np.ndarray
    frame_yaw: np.ndarray  # (wheelsets,) the yaw rate of each wheelset's track frame [rad/s]
    geo: np.ndarray  # (n_state,) curve offsets [q_geo, dq_geo/dt] (:func:`curve_geometry`)
    fc: np.ndarray  # (n_state,) the curve terms' state-free generalised forces (first n_dof, :func:`curve_forces`)
    lin: np.ndarray  # (bodies, 3) the coefficients of the curve terms linear in the state (:func:`curve_forces`)
    lval: np.ndarray  # (linear terms,) their values in the state's sparse matrix (:class:`LinearTerms`)
    # (bodies, 7): kappa cos phi_t (the curvature in the track plane) and its d/ds, phi_t, dphi_t/ds,
    # d2phi_t/ds2, sin and cos phi_t
    route_at: np.ndarray
    # (4,) X, V and A of the last curve_forces (NaN: none yet), and the section all bodies were in
    # then if it has constant curvature and cant (NaN: none such)
    last: np.ndarray
    sec: np.ndarray  # (bodies,) the route section under each body at the last curve_forces (a look-up's guess)


@njit
def make_work(n_state, n_wheelsets, n_bodies, n_linear):
    return Work(np.empty(n_state), np.empty(n_wheelsets), np.empty(n_wheelsets), np.empty(n_wheelsets),
                np.zeros(n_wheelsets), np.zeros(n_state), np.zeros(n_state), np.zeros((n_bodies, 3)),
                np.zeros(n_linear), np.zeros((n_bodies, 7)), np.full(4, np.nan), np.zeros(n_bodies, dtype=np.int64))


def work(sy: System) -> Work:
    """The scratch arrays of the right-hand side of the system ``sy`` (:func:`system`)."""
    n, nw = sy.minv.size, sy.tab.shape[0]
    return make_work(2 * n + nw, nw, sy.bodies.xs.size, sy.bodies.linear.row.size)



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
    """Curved track's geometry at the distance X: the route under every body (``w.route_at``),
    each wheelset's frame yaw rate (``w.frame_yaw``) and the offsets q_geo of the bodies seen from
    the frame body and their rates (``w.geo`` = [q_geo, dq_geo/dt], n_dof each), by
    :func:`curve_forces` (at A = 0 unless it ran at this X and V already: the geometry does not
    depend on A)."""
    if not (w.last[0] == X and w.last[1] == V):
        curve_forces(X, V, 0.0, sy, w)


@njit(inline="always")
def _twist_roll(V, c, iphi, ra, start, row, kr, cr, F):
    """:func:`twist_roll_forces` from the frame body c, the roll indices ``iphi``, the route under
    the bodies ``ra`` and the roll columns' entries (start, row, kr, cr: :class:`SparseColumns`)."""
    for i in range(iphi.size):
        if iphi[i] >= 0 or i == c:
            continue
        roll, rate = -(ra[i, 2] - ra[c, 2]), -V * (ra[i, 3] - ra[c, 3])
        if roll == 0.0 and rate == 0.0:
            continue
        for m in range(start[i], start[i + 1]):
            F[row[m]] -= kr[m] * roll + cr[m] * rate


@njit(inline="always")
def twist_roll_forces(V, sy, w, F):
    """Add into F (n_dof) the element forces of the twist's roll of every body without a roll DOF
    (the wheelsets): -(K_r roll + C_r roll'), the roll -(phi_t(s_i) - phi_t(s_frame)) in the
    seed's sense, as :func:`curve_geometry` gives the bodies with one."""
    b = sy.bodies
    _twist_roll(V, b.frame, b.iphi, w.route_at, b.roll.start, b.roll.row, b.roll.k, b.roll.c, F)


@njit
def curve_forces(X, V, A, sy, w):
    """The terms curved track adds at the distance X, speed V and acceleration A (CURVING.md
    sec. 2; derivation in docs/guide/curves.md), every body described in its own local track frame
    at its own arc length s_i = X + xs_i (y from the centreline, alpha from the local tangent, phi
    from the local track plane). The state-free part goes into ``w.fc``, the coefficients of the
    two terms linear in the state into ``w.lin``; :func:`rhs_given` adds both, and calls this once
    per time (RK4's second and third stages share theirs):

    - the suspension deflections between bodies at different s: body i as seen from the frame
      body's (the carbody's) local frame sits at y_i + Y_i + z_i dphi_i, phi_i - dphi_i,
      alpha_i + Theta_i (Y, Theta: :func:`mbsrail.physics.route.frame_offsets`, the versines
      and the yaw offsets, from the curvature in the track plane k = kappa cos phi_t;
      dphi_i = phi_t(s_i) - phi_t(s_frame), the cant's twist, a seed roll of -dphi_i about the
      rail-level centreline since h > 0 lowers the +y side), so the elements act on q + q_geo and
      q' + dq_geo/dt: being linear, -K (q + q_geo) - C (q' + dq_geo/dt) is straight track's
      -K q - C q' plus ``w.fc``'s -(K q_geo + C dq_geo/dt); the wheelsets' frames roll with the
      twist (:func:`twist_roll_forces`), and the gravity terms of K act on each body's own roll q
      only (they are added back for q_geo: K_g is diagonal);
    - to second order in the heading difference dpsi between a body's frame and that of the
      body it hangs from, the vertical elements' share of the frames' relative turn about the
      vertical: frame i is frame p turned by dpsi about the vertical, in p's canted axes the axis
      (0, -sin phi_t, cos phi_t); with body i yawed by alpha_i in its frame that lowers i's point
      at lateral y by eps y, eps = sin phi_t (cos phi_t dpsi^2 / 2 + dpsi alpha_i), a roll of
      -eps for the vertical springs and dampers (G_k, G_c of
      :func:`mbsrail.physics.suspension.pair_roll_columns`); dpsi = (Theta_i - Theta_p) / cos phi_t,
      the cant the pair's mean. Its dpsi^2 part is in ``w.fc``, the coefficients of alpha_i and
      alpha_i' in ``w.lin[:, 1:3]``;
    - on every body's y the in-plane lateral acceleration of its frame: the cant deficiency
      -m (V^2 kappa cos phi_t - g sin phi_t), and - m z (V^2 phi_t'' + A phi_t') from the
      frame's roll acceleration at the CoM's height z; the centripetal acceleration the CoM
      lacks by running y cos phi_t + z sin phi_t nearer the curve's centre than the centreline,
      +m (V kappa)^2 cos phi_t (y cos phi_t + z sin phi_t) (its y part's coefficient in
      ``w.lin[:, 0]``); on phi +J_x (V^2 phi_t'' + A phi_t'), on alpha -J_z (V^2 k' + A k) (the
      frame's roll and yaw accelerations);
    - per wheelset the frame's yaw rate V k (``w.frame_yaw``, read by :func:`wheelrail`) and the
      gyroscopic moment of the frame's roll rate, +J_yw (V/r0) V phi_t' on alpha (the spin
      J_yw V/r0 about +y turned at -V phi_t' about x);
    - ``track.route.cant_pivot: inner_rail``: the centreline moves l_r (1 - cos phi_t) towards
      the curve's centre, which the wheelsets see as alignment (:func:`pivot_alignment`).

    One flat function on purpose: an inlined helper with loops that takes a tuple of arrays (``sy``,
    ``w``, ``sy.bodies``) makes numba incref and decref each of its arrays at every call (atomic
    operations, not always pruned), which cost more than the curve terms' arithmetic when the
    right-hand side called them at every stage (tools/bench_route.py). Not inlined: it runs once
    per time, and inlined into :func:`rhs`, itself inlined into the RK4 kernel's four stages, it
    made the kernel's first compilation take 4.7 min instead of 1.1 min. Its callers skip it where
    :func:`curve_terms_held` says its terms are those of the last call."""
    r, b = sy.route, sy.bodies
    rs, xs, last, sec = r.s, b.xs, w.last, w.sec
    last[0], last[1], last[2] = X, V, A
    # every array in a local first: each attribute taken from a tuple inside a loop costs numba a
    # reference count's increment and decrement
    spacing = r.spacing
    xc, iy, iphi, ialpha, upper = b.xc, b.iy, b.iphi, b.ialpha, b.upper
    mass, Jx, Jz, z, Kg, g, wheelset, c = b.m, b.Jx, b.Jz, b.z, b.Kg, b.g, b.wheelset, b.frame
    pst, prow, pk, pc = b.pair.start, b.pair.row, b.pair.k, b.pair.c
    rst, rrow, rk, rc = b.roll.start, b.roll.row, b.roll.k, b.roll.c
    lbody, lm, lkind = b.linear.body, b.linear.m, b.linear.kind
    K, C, kst, kcols = sy.K, sy.C, sy.start, sy.cols
    spin = sy.cc.J_yw * V / sy.cc.r0 * V
    ra, geo, fc, lin, lval, frame_yaw = w.route_at, w.geo, w.fc, w.lin, w.lval, w.frame_yaw
    nb, n = xs.size, sy.minv.size
    ph = pdh = pddh = np.nan  # the cant of the last cant_angle: bodies in one curve share it
    phi, dphi, ddphi, sp, cp = 0.0, 0.0, 0.0, 0.0, 1.0
    for i in range(nb):
        si = X + xs[i]
        sec[i] = section_of(si, rs, sec[i])
        k, dk, h, dh, ddh = route_in(sec[i], si, r)
        if h != ph or dh != pdh or ddh != pddh:
            phi, dphi, ddphi, sp, cp = cant_angle(h, dh, ddh, spacing)
            ph, pdh, pddh = h, dh, ddh
        # the curvature in the track plane, kappa cos(phi_t) (the rest, kappa sin(phi_t), bends the
        # track out of its plane): the frames' yaw offsets, versines and yaw rate are about the
        # track's normal; a horizontal turn d psi seen in a canted frame is d psi cos(phi_t) of yaw
        ra[i, 0], ra[i, 1] = k * cp, dk * cp - k * sp * dphi
        ra[i, 2], ra[i, 3], ra[i, 4], ra[i, 5], ra[i, 6] = phi, dphi, ddphi, sp, cp
    u = sec[0]  # one section of constant curvature and cant under every body: the next call may keep these terms
    held = u < 0 or u >= r.k0.size or (r.k0[u] == r.k1[u] and r.h0[u] == r.h1[u])
    for i in range(nb):
        held = held and sec[i] == u
    last[3] = float(u) if held else np.nan
    for j in range(wheelset.size):  # each wheelset's frame yaw rate about the track's normal, read by wheelrail
        frame_yaw[j] = V * ra[wheelset[j], 0]
    for i in range(2 * n):
        geo[i] = 0.0
    for i in range(nb):
        if i == c:
            continue
        Y, Th, dY, dTh = frame_offsets(X + xs[c], xc[i], r, ra[c, 0], ra[i, 0], sec[c] if xc[i] >= 0.0 else sec[i])
        # the cant turns body i's frame by -(phi_t(s_i) - phi_t(s_c)) about x in the seed's roll
        # sense (h > 0 lowers the +y side, physics.route), a seed roll of -tw
        tw, dtw = ra[i, 2] - ra[c, 2], ra[i, 3] - ra[c, 3]
        if iy[i] >= 0:
            geo[iy[i]] = Y + z[i] * tw
            geo[n + iy[i]] = V * (dY + z[i] * dtw)
        if iphi[i] >= 0:
            geo[iphi[i]] = -tw
            geo[n + iphi[i]] = -V * dtw
        if ialpha[i] >= 0:
            geo[ialpha[i]] = Th
            geo[n + ialpha[i]] = V * dTh
    suspension_forces_into(K, C, geo, kst, kcols, fc)  # -(K q_geo + C dq_geo/dt)
    for i in range(n):
        fc[i] += Kg[i] * geo[i]
    _twist_roll(V, c, iphi, ra, rst, rrow, rk, rc, fc)
    for i in range(nb):  # the frames' second-order roll between a body and the one it hangs from
        lin[i, 1] = lin[i, 2] = 0.0
        p = upper[i]
        if p < 0:
            continue
        sp, cp = 0.5 * (ra[i, 5] + ra[p, 5]), 0.5 * (ra[i, 6] + ra[p, 6])
        if sp == 0.0:
            continue
        ia, ja = ialpha[i], ialpha[p]
        dpsi, dpsi_t = (geo[ia] - geo[ja]) / cp, (geo[n + ia] - geo[n + ja]) / cp
        e0, e0_t = sp * 0.5 * cp * dpsi * dpsi, sp * cp * dpsi * dpsi_t  # eps and eps' at alpha_i = 0
        lin[i, 1], lin[i, 2] = sp * dpsi, sp * dpsi_t  # eps = e0 + lin1 alpha, eps' = e0' + lin2 alpha + lin1 alpha'
        for m in range(pst[i], pst[i + 1]):
            fc[prow[m]] += e0 * pk[m] + e0_t * pc[m]
    V2 = V * V
    for i in range(nb):
        k, dk, dphi, ddphi, sp, cp = ra[i, 0], ra[i, 1], ra[i, 3], ra[i, 4], ra[i, 5], ra[i, 6]
        roll_acc = V2 * ddphi + A * dphi
        lin[i, 0] = 0.0
        if iy[i] >= 0:
            fc[iy[i]] += -mass[i] * (V2 * k - g * sp) - mass[i] * z[i] * roll_acc  # k = kappa cos phi_t
            # the CoM is y cos phi_t + z sin phi_t nearer the curve's centre than the centreline:
            # its centripetal acceleration is that much smaller, (V kappa)^2 per metre
            fc[iy[i]] += mass[i] * V2 * (k / cp) * k * (z[i] * sp)
            lin[i, 0] = mass[i] * V2 * (k / cp) * k * cp
        if iphi[i] >= 0:
            fc[iphi[i]] += Jx[i] * roll_acc
        if ialpha[i] >= 0:
            fc[ialpha[i]] -= Jz[i] * (V2 * dk + A * k)
    for j in range(wheelset.size):
        i = wheelset[j]
        fc[ialpha[i]] += spin * ra[i, 3]
    for e in range(lval.size):  # the terms linear in the state, as a sparse matrix (LinearTerms)
        i, m, kind = lbody[e], lm[e], lkind[e]
        if kind == 0:
            lval[e] = lin[i, 0]
        elif kind == 1:
            lval[e] = lin[i, 1] * pk[m] + lin[i, 2] * pc[m]
        else:
            lval[e] = lin[i, 1] * pc[m]


@njit(inline="always")
def curve_terms_held(X, V, A, xs, rs, last):
    """Whether the curve terms at (X, V, A) are those :func:`curve_forces` left in the work
    arrays at its last call (``last``: ``w.last``; ``xs``: the bodies' arc lengths, ``rs``: the
    route's section boundaries), which then become the terms of X. They are where every body is
    in the section of constant curvature and cant that held all of them then (a circular curve,
    the straight between curves: the offsets are k x^2 / 2 and k x, their rates zero) at the
    same speed and acceleration, bit for bit what a new call would give. Most of a route's
    calls are spared so (tools/bench_route.py --calls). The check is made here, in the caller,
    and not at the top of :func:`curve_forces`: a call passes some 60 arrays, whose references
    numba counts at every call, so that a call that kept the terms would still cost much of one
    that computes them."""
    if X == last[0] and V == last[1] and A == last[2]:
        return True
    if not (V == last[1] and A == last[2] and last[3] == last[3]):
        return False
    u = int(last[3])
    for i in range(xs.size):
        if section_of(X + xs[i], rs, u) != u:
            return False
    last[0] = X
    return True


@njit(inline="always")
def pivot_alignment(V, A, wheelset, ra, spacing, zeta, zetad, zetadd):
    """``track.route.cant_pivot: inner_rail``: the centreline under each wheelset moves
    l_r (1 - cos phi_t) towards the curve's centre (l_r = spacing / 2), added to the alignment
    zeta and its time derivatives; ``wheelset``: each wheelset's body index, ``ra``: the route
    under the bodies (:func:`curve_forces`)."""
    half = 0.5 * spacing
    V2 = V * V
    for j in range(wheelset.size):
        i = wheelset[j]
        dphi, ddphi, sp, cp = ra[i, 3], ra[i, 4], ra[i, 5], ra[i, 6]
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
def unpacked(sy, w):
    """The arrays the right-hand side reads at every evaluation, taken out of ``sy``
    (:class:`System`) and ``w`` (:class:`Work`) once per compiled loop: three plain tuples, the
    track look-up's (along), the straight model's (given) and the curve terms' (curve), which
    :func:`rhs_xva` unpacks at no cost. Taking each from the named tuples at every evaluation
    (``sy.bodies.xs``, ``sy.track.z0``, ...) cost the RK4 kernel 7 % on straight track (an A/B of
    the kernel in one process, 2026-12-22)."""
    tr, r, b = sy.track, sy.route, sy.bodies
    along = (sy.law, sy.s_body, tr.z0, tr.z1, tr.z2, tr.dx, w.zetad, w.zetadd)
    given = (sy.minv, sy.K, sy.C, sy.start, sy.cols, sy.cc, sy.tab, w.F, w.f_other, w.frame_yaw)
    curve = (b.xs, r.s, w.last, w.fc, w.lval, b.linear.row, b.linear.col, b.pivot, w.route_at, r.spacing, b.wheelset)
    return along, given, curve


@njit(inline="always")
def given_arrays(X, V, A, x, xdot, loads, zeta, zetad, zetadd, P, curved):
    """dx/dt with the alignment under each wheelset given (and the vehicle's reference point at
    the distance X along the route), from the arrays ``P`` (:func:`unpacked`); fills ``loads``
    as a by-product. ``curved``: add the curve terms, which :func:`curve_forces` has left in the
    work arrays for this time (the caller's part: :func:`rhs`). Compiled loops pass ``curved``
    as a constant: the curve terms' code, even where it never ran, cost straight track 8 %."""
    minv, K, C, start, cols, cc, tab, F, f_other, frame_yaw = P[1]
    suspension_forces_into(K, C, x, start, cols, F)
    n = minv.size
    if curved:  # the curve terms of this time: the state-free ones and those linear in it
        _, _, _, fc, lval, lrow, lcol, pivot, route_at, spacing, wheelset = P[2]
        for i in range(n):
            F[i] += fc[i]
        for e in range(lval.size):
            F[lrow[e]] += lval[e] * x[lcol[e]]
        if pivot != 0.0:
            pivot_alignment(V, A, wheelset, route_at, spacing, zeta, zetad, zetadd)
    for j in range(tab.shape[0]):
        F[tab[j, W_SPIN]] = 0.0
        f_other[j] = F[tab[j, W_FY]]
    wheelrail(V, A, x, x, x, False, tab, f_other, cc, zeta, zetad, zetadd, frame_yaw, F, loads)
    for i in range(n):
        xdot[i] = x[n + i]
        xdot[n + i] = F[i] * minv[i]
    for j in range(tab.shape[0]):
        xdot[tab[j, W_SPIN]] = F[tab[j, W_SPIN]] / cc.J_yw


@njit(inline="always")
def rhs_xva(X, V, A, x, xdot, loads, zeta, P, curved):
    """dx/dt with the vehicle's reference point at the distance X, at speed V and acceleration A
    (:func:`mbsrail.physics.speed.kinematics` of the time), from the arrays ``P``
    (:func:`unpacked`): the track look-up, then :func:`given_arrays`. The form the compiled loops
    call (the RK4 kernel, the Jacobian): they unpack ``P`` once, compile once for straight and
    once for curved track, and bring the curve terms up to date themselves, as :func:`rhs` does,
    in their own body. ``sy`` and ``w`` are not passed here on purpose: handing those named tuples
    (some 60 arrays) to an inlined function in a loop counted each array's references at each
    evaluation, which cost curved track 17 % (an A/B of the kernel, 2026-12-22)."""
    law, s_body, z0, z1, z2, dx, zetad, zetadd = P[0]
    track_at(X, V, A, s_body, z0, z1, z2, dx, zeta, zetad, zetadd)
    given_arrays(X, V, A, x, xdot, loads, zeta, zetad, zetadd, P, curved)


@njit(inline="always")
def rhs_given(X, V, A, x, sy, zeta, zetad, zetadd, xdot, loads, w):
    """dx/dt with the alignment under each wheelset given (:func:`given_arrays`)."""
    curved = sy.route.curved != 0.0
    if curved and not curve_terms_held(X, V, A, sy.bodies.xs, sy.route.s, w.last):
        curve_forces(X, V, A, sy, w)
    given_arrays(X, V, A, x, xdot, loads, zeta, zetad, zetadd, unpacked(sy, w), curved)


@njit(inline="always")
def rhs(t, x, sy, xdot, loads, zeta, w):
    """dx/dt at time t; fills ``loads`` (wheelsets, N_LOAD) and ``zeta`` (wheelsets,) as by-products.
    The one right-hand side for a caller that evaluates it now and then: the speed law, the track
    look-up, then :func:`rhs_given` (the curve terms of this time, kept where
    :func:`curve_terms_held` allows, and :func:`given_arrays`), as :func:`rhs_xva` in the loops."""
    X, V, A = kinematics(t, sy.law)
    track_under(X, V, A, sy.s_body, sy.track, zeta, w.zetad, w.zetadd)
    rhs_given(X, V, A, x, sy, zeta, w.zetad, w.zetadd, xdot, loads, w)


@njit
def straight_system(minv, K, C, cc, tab):
    """The :class:`System` on straight track with the alignment given (what :func:`rhs_given`
    reads of it: M^-1, K, C, the contact and the index table ``tab``), for linearisation with
    respect to the track; with :func:`make_work` (x.size, wheelsets, 1, 0), built once per
    Jacobian rather than per evaluation."""
    start, cols = suspension_pattern(K, C)
    z1 = np.zeros(1)
    i1 = np.zeros(1, dtype=np.int64)
    straight = Route(np.array([0.0, 1.0]), z1, z1, z1, z1, z1, 1.5, 0.0)
    none = SparseColumns(np.zeros(2, dtype=np.int64), i1, z1, z1)
    i0 = np.zeros(0, dtype=np.int64)
    nobody = CurveBodies(z1, z1, 0, i1, i1, i1, z1, z1, z1, z1, i1, z1, 9.81, 0.0, none, i1 - 1, none,
                         LinearTerms(i0, i0, i0, i0, i0))
    return System(minv, K, C, start, cols, cc, SpeedLaw(z1, z1, z1, z1), AlignmentGrid(z1, z1, z1, 1.0), z1, tab,
                  straight, nobody)


@njit
def rhs_at(x, V, minv, K, C, cc, zeta, zetad, zetadd, xdot, loads, tab):
    """dx/dt at speed V (no acceleration) with the alignment under each wheelset given:
    ``zeta`` and its time derivatives ``zetad``, ``zetadd`` (linearisation with respect to
    the track); ``tab`` the state's index table (:func:`reference_table`). Only what
    :func:`rhs_given` reads of a :class:`System` is needed (:func:`straight_system`)."""
    w = make_work(x.size, zeta.size, 1, 0)
    rhs_given(0.0, V, 0.0, x, straight_system(minv, K, C, cc, tab), zeta, zetad, zetadd, xdot, loads, w)
