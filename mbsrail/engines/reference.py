"""The hand-coded reference engine: seed eqs (3.1)-(3.3) as one compiled right-hand side.

State x = [q (17), q' (17), omega (4)], q as :data:`mbsrail.physics.suspension.DOF_NAMES`.
M q'' + C q' + K q = contact loads (suspension matrices with E4; loads from
:func:`mbsrail.physics.wheelrail.wheelset_loads`, which the Exudyn engine calls too), and
J_yw omega' = M_spin (eq. 3.3c). Integrated by fixed-step RK4 inside numba, or by a scipy
``solve_ivp`` method; both run in chunks so that progress is shown and a failure or an
interruption keeps what was computed.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from .._jit import njit
from ..channels import floor_acceleration, floor_points
from ..layout import N_DOF, N_LOAD, N_STATE, WHEELSET_Y
from ..linear import LinearModel, second_order_form
from ..model import Model
from ..physics.profile_contact import contact_loads
from ..physics.track import alignment_at
from ..results import Status
from .base import EngineFunctions, Failure, Samples, derail_bound, rk4_stability_limit, steps_of

NAME = "reference"
NQ = N_DOF
# kernel status codes (numba returns ints): 0 fine, 1 non-finite state, 2 + j wheelset j derailed
STATUS_OK, STATUS_NAN, STATUS_DERAIL = 0, 1, 2


if numba.config.DISABLE_JIT:
    # plain-Python import (the benchmark's baseline): the vectorised numpy a user would write
    def suspension_forces(K, C, q, qd):
        return -(K @ q) - (C @ qd)
else:
    @njit
    def suspension_forces(K, C, q, qd):
        """-K q - C q' by explicit loops: no temporaries in the compiled hot path."""
        F = np.empty(q.size)
        for i in range(q.size):
            acc = 0.0
            for k in range(q.size):
                acc -= K[i, k] * q[k] + C[i, k] * qd[k]
            F[i] = acc
        return F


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
    return start, cols


@njit
def suspension_forces_into(K, C, x, start, cols, F):
    """:func:`suspension_forces` of q = x[:17], q' = x[17:34] into F, over the nonzero entries only.
    Bit for bit the dense sums: a skipped term is 0 q + 0 q' = 0 (the state is finite, checked
    every step). K and C are 19 % nonzero, so this is 5x less work, and it allocates nothing."""
    for i in range(NQ):
        acc = 0.0
        for m in range(start[i], start[i + 1]):
            k = cols[m]
            acc -= K[i, k] * x[k] + C[i, k] * x[NQ + k]
        F[i] = acc


@njit
def _add_contact(j, x, F, z, zd, zdd, V, cc, loads, xdot):
    """Wheel/rail loads of wheelset j (alignment z and its time derivatives under it) into the
    generalised forces F, the load table and the spin-rate derivative."""
    q = x[:NQ]
    qd = x[NQ:2 * NQ]
    iy = 9 + 2 * j
    ia = iy + 1
    ipb = 4 + 3 * (j // 2)
    res = contact_loads(q[iy], qd[iy], q[ia], qd[ia], x[2 * NQ + j], z, zd, zdd, q[ipb], qd[ipb], F[iy], V, cc)
    for k in range(N_LOAD):
        loads[j, k] = res[k]
    F[iy] += res[0]
    F[ia] += res[1]
    xdot[2 * NQ + j] = res[2] / cc.J_yw


@njit
def _finish(x, F, minv, xdot):
    for i in range(NQ):
        xdot[i] = x[NQ + i]
        xdot[NQ + i] = F[i] * minv[i]


@njit
def rhs(t, x, V, minv, K, C, cc, z0, z1, z2, dx, offsets, xdot, loads, zeta):
    """dx/dt of the 38 states at time t (alignment looked up at x_j = V t - offset_j); fills
    ``loads`` (4, N_LOAD) and ``zeta`` (4,) as by-products."""
    F = suspension_forces(K, C, x[:NQ], x[NQ:2 * NQ])
    _rhs_given_suspension(t, x, V, minv, cc, z0, z1, z2, dx, offsets, xdot, loads, zeta, F)


@njit
def _rhs_given_suspension(t, x, V, minv, cc, z0, z1, z2, dx, offsets, xdot, loads, zeta, F):
    """The rest of :func:`rhs` once F holds the suspension forces (overwritten with the totals)."""
    for j in range(4):
        z, dz, ddz = alignment_at(V * t - offsets[j], z0, z1, z2, dx)
        zeta[j] = z
        _add_contact(j, x, F, z, V * dz, V * V * ddz, V, cc, loads, xdot)
    _finish(x, F, minv, xdot)


@njit
def rhs_at(x, V, minv, K, C, cc, zeta, zetad, zetadd, xdot, loads):
    """dx/dt of the 38 states with the alignment under each wheelset given: ``zeta`` (4,) [m]
    and its time derivatives ``zetad``, ``zetadd`` (linearisation with respect to the track,
    time-varying speed)."""
    F = suspension_forces(K, C, x[:NQ], x[NQ:2 * NQ])
    for j in range(4):
        _add_contact(j, x, F, zeta[j], zetad[j], zetadd[j], V, cc, loads, xdot)
    _finish(x, F, minv, xdot)


@njit
def _check(x, loads, zeta, bound):
    """0 if fine, 1 for a non-finite state, 2 + j if wheelset j is beyond the derailment bound."""
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return STATUS_NAN
    for j in range(4):
        if abs(x[9 + 2 * j] - zeta[j]) > bound:
            return STATUS_DERAIL + j
    return STATUS_OK


@njit
def rk4_chunk(x, t0, h, n_steps, every, V, minv, K, C, cc, z0, z1, z2, dx, offsets, bound,
              out_x, out_xd, out_loads, out_zeta, out_start):
    """Advance ``n_steps`` RK4 steps from (t0, x) in place, writing an output sample every
    ``every`` steps (the first at t0) from row ``out_start``. Returns (status, steps done, rows)."""
    n = x.size
    # every buffer is allocated here, once per chunk: the step loop allocates nothing
    k1s = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    xs = np.empty(n)
    F = np.empty(NQ)
    loads_s = np.empty((4, N_LOAD))
    zeta_s = np.empty(4)
    start, cols = suspension_pattern(K, C)
    row = out_start
    for s in range(n_steps):
        t = t0 + s * h
        # a sampled step evaluates its first stage straight into the output rows
        sample = s % every == 0
        k1 = out_xd[row] if sample else k1s
        loads = out_loads[row] if sample else loads_s
        zeta = out_zeta[row] if sample else zeta_s
        suspension_forces_into(K, C, x, start, cols, F)
        _rhs_given_suspension(t, x, V, minv, cc, z0, z1, z2, dx, offsets, k1, loads, zeta, F)
        if sample:
            for i in range(n):
                out_x[row, i] = x[i]
            row += 1
        st = _check(x, loads, zeta, bound)
        if st != STATUS_OK:
            return st, s, row
        for i in range(n):
            xs[i] = x[i] + 0.5 * h * k1[i]
        suspension_forces_into(K, C, xs, start, cols, F)
        _rhs_given_suspension(t + 0.5 * h, xs, V, minv, cc, z0, z1, z2, dx, offsets, k2, loads_s, zeta_s, F)
        for i in range(n):
            xs[i] = x[i] + 0.5 * h * k2[i]
        suspension_forces_into(K, C, xs, start, cols, F)
        _rhs_given_suspension(t + 0.5 * h, xs, V, minv, cc, z0, z1, z2, dx, offsets, k3, loads_s, zeta_s, F)
        for i in range(n):
            xs[i] = x[i] + h * k3[i]
        suspension_forces_into(K, C, xs, start, cols, F)
        _rhs_given_suspension(t + h, xs, V, minv, cc, z0, z1, z2, dx, offsets, k4, loads_s, zeta_s, F)
        for i in range(n):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return STATUS_OK, n_steps, row


def _args(model: Model) -> tuple:
    g = model.track
    return (model.V, model.minv, model.K, model.C, model.contact, g.z0, g.z1, g.z2, g.dx, model.offsets)


def evaluate(model: Model, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x', loads (4, N_LOAD), zeta (4,)) at one state: for linearisation, tests and the Exudyn check."""
    xd = np.empty(N_STATE)
    loads = np.empty((4, N_LOAD))
    zeta = np.empty(4)
    rhs(float(t), np.ascontiguousarray(x, dtype=float), *_args(model), xd, loads, zeta)
    return xd, loads, zeta


def _rhs_given(model: Model, x: np.ndarray, zeta: np.ndarray, zetad: np.ndarray, zetadd: np.ndarray) -> np.ndarray:
    xd = np.empty(N_STATE)
    loads = np.empty((4, N_LOAD))
    rhs_at(np.ascontiguousarray(x, dtype=float), model.V, model.minv, model.K, model.C, model.contact,
           np.ascontiguousarray(zeta, dtype=float), np.ascontiguousarray(zetad, dtype=float),
           np.ascontiguousarray(zetadd, dtype=float), xd, loads)
    return xd


def jacobian(model: Model, x: np.ndarray | None = None, t: float = -1.0, eps: float = 1e-7) -> np.ndarray:
    """Central-difference Jacobian of the right-hand side at ``x`` (default: centred running).
    ``t < 0`` keeps every wheelset before the track's start, i.e. on the design alignment."""
    x = np.zeros(N_STATE) if x is None else np.ascontiguousarray(x, dtype=float)
    J = np.empty((N_STATE, N_STATE))
    _fd_jacobian(float(t), x, float(eps), *_args(model), J)
    return J


@njit
def _fd_jacobian(t, x, eps, V, minv, K, C, cc, z0, z1, z2, dx, offsets, J):
    """The loop of :func:`jacobian` compiled: 76 right-hand sides without 76 Python calls into
    numba (a linearisation 0.7 -> 0.2 ms; a stability study point makes four)."""
    n = x.size
    xp, xm = x.copy(), x.copy()
    fp, fm = np.empty(n), np.empty(n)
    loads = np.empty((4, N_LOAD))
    zeta = np.empty(4)
    for i in range(n):
        step = eps * max(1.0, abs(x[i]))
        xp[i] = x[i] + step
        xm[i] = x[i] - step
        rhs(t, xp, V, minv, K, C, cc, z0, z1, z2, dx, offsets, fp, loads, zeta)
        rhs(t, xm, V, minv, K, C, cc, z0, z1, z2, dx, offsets, fm, loads, zeta)
        for r in range(n):
            J[r, i] = (fp[r] - fm[r]) / (2 * step)
        xp[i] = x[i]
        xm[i] = x[i]


def input_matrices(model: Model, eps: float = 1e-7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """d x'/d zeta_j, d x'/d zeta_j', d x'/d zeta_j'' (38, 4) each, about centred running:
    central differences of the right-hand side with the alignment under each wheelset given."""
    x0 = np.zeros(N_STATE)
    out = []
    for which in range(3):
        E = np.empty((N_STATE, 4))
        for j in range(4):
            args = [np.zeros(4), np.zeros(4), np.zeros(4)]
            args[which][j] = eps
            plus = _rhs_given(model, x0, *args)
            args[which][j] = -eps
            E[:, j] = (plus - _rhs_given(model, x0, *args)) / (2 * eps)
        out.append(E)
    return out[0], out[1], out[2]


def linearize(model: Model) -> LinearModel:
    """The vehicle linearised about centred running on the design alignment (Polach's tangent at
    zero creepage, flange inactive), with the alignment input matrices."""
    A = jacobian(model)
    M, C, K = second_order_form(A, model.mass, model.contact.J_yw)
    return LinearModel(speed_kmh=model.scene.track.speed_kmh, engine=NAME, M=M, C=C, K=K, A=A,
                       E=input_matrices(model))


def stability(model: Model) -> dict:
    """RK4 step limit of the model linearised about centred running, and its fastest eigenvalue."""
    eig = np.linalg.eigvals(jacobian(model))
    # unstable (hunting) modes are the physics, not the integrator: judge the decaying ones
    return {"rk4_step_limit_s": rk4_stability_limit(eig[eig.real <= 0]),
            "max_abs_eigenvalue_1_s": float(np.max(np.abs(eig)))}


def check_supported(model: Model) -> None:
    """The reference engine runs every time-domain scene (a speed profile with RK4 only)."""
    sim = model.scene.simulation
    if model.scene.track.speed_profile is not None and sim.integrator != "rk4":
        from ..scene import SceneError

        raise SceneError(f"track.speed_profile: runs with simulation.integrator = rk4 only (got '{sim.integrator}')")


def _samples(model: Model, t, xs, xds, loads, zeta) -> Samples:
    qdd = xds[:, NQ:2 * NQ]
    h_floor = model.scene.output.floor_height
    floor = {p: floor_acceleration(qdd, xp, h_floor) for p, xp in floor_points(model.scene).items()}
    return Samples(t=t, q=xs[:, :NQ], omega=xs[:, 2 * NQ:], floor=floor, loads=loads, zeta=zeta)


def _kernel_failure(model: Model, status: int, t: float) -> Failure:
    if status == STATUS_NAN:
        return Failure(Status.DIVERGED, t)
    return Failure(Status.DERAILED, t, status - STATUS_DERAIL + 1)


class RK4Stepper:
    """Fixed-step RK4 inside numba (:func:`rk4_chunk`)."""

    def __init__(self, model: Model) -> None:
        self.model = model
        self.h, self.every, self.n_steps = steps_of(model)
        self.x = model.x0.copy()
        self.args = _args(model)
        self.bound = derail_bound(model)
        self.done = 0
        self.info: dict = {}
        from ..physics.speed import profile_of

        self.profile = profile_of(model.scene)  # track.speed_profile: see _profile_kernel
        if self.profile is not None:
            from . import _profile_kernel as pk

            self._pk = pk

    def advance(self, n_steps: int) -> tuple[Samples, Failure | None]:
        h, every = self.h, self.every
        n_out = n_steps // every + 2
        out_x = np.zeros((n_out, N_STATE))
        out_xd = np.zeros((n_out, N_STATE))
        out_loads = np.zeros((n_out, 4, N_LOAD))
        out_zeta = np.zeros((n_out, 4))
        first = self.done
        if self.profile is None:
            st, steps, row = rk4_chunk(self.x, first * h, h, n_steps, every, *self.args, self.bound,
                                       out_x, out_xd, out_loads, out_zeta, 0)
        else:
            pk = self._pk
            st, steps, row = pk.rk4_chunk_profile(self.x, h, n_steps, every,
                                                  *pk.stage_arrays(self.profile, first * h, h, n_steps),
                                                  *self.args[1:], self.bound, out_x, out_xd, out_loads, out_zeta, 0)
        self.done += steps
        self.info["steps"] = self.done
        failure = None
        if st != STATUS_OK:
            failure = _kernel_failure(self.model, st, self.done * h)
        elif self.done == self.n_steps and self.n_steps % every == 0:  # the sample at t = duration
            out_xd[row], out_loads[row], out_zeta[row] = (
                evaluate(self.model, self.done * h, self.x) if self.profile is None else
                self._pk.evaluate_moving(self.model, self.profile, self.done * h, self.x))
            out_x[row] = self.x
            row += 1
        start = -(-first // every)  # the first output row of this chunk
        t = np.arange(start, start + row) * every * h
        return _samples(self.model, t, out_x[:row], out_xd[:row], out_loads[:row], out_zeta[:row]), failure


class ScipyStepper:
    """The same right-hand side under ``scipy.integrate.solve_ivp`` (adaptive, ``max_step =
    step``), restarted at every chunk boundary; a terminal event stops it at a derailment."""

    def __init__(self, model: Model) -> None:
        self.model = model
        sim = model.scene.simulation
        self.h, self.every, self.n_steps = steps_of(model)
        self.dt_out = self.every * self.h
        self.x = model.x0.copy()
        self.args = _args(model)
        self.bound = derail_bound(model)
        self.done = 0
        self.sim = sim
        self.info: dict = {"nfev": 0}
        self._xd = np.empty(N_STATE)
        self._loads = np.empty((4, N_LOAD))
        self._zeta = np.empty(4)

    def _f(self, t, x):
        rhs(t, x, *self.args, self._xd, self._loads, self._zeta)
        return self._xd.copy()

    def _derail(self, t, x):
        rhs(t, x, *self.args, self._xd, self._loads, self._zeta)
        return self.bound - float(np.max(np.abs(x[list(WHEELSET_Y)] - self._zeta)))

    _derail.terminal = True  # type: ignore[attr-defined]

    def advance(self, n_steps: int) -> tuple[Samples, Failure | None]:
        from scipy.integrate import solve_ivp

        k0 = self.done // self.every
        k1 = (self.done + n_steps) // self.every
        t_eval = np.arange(k0 + 1, k1 + 1) * self.dt_out
        ts = [np.zeros(1)] if self.done == 0 else []
        xs = [self.x[None, :].copy()] if self.done == 0 else []
        failure = None
        if t_eval.size:
            derail = self._derail
            sol = solve_ivp(self._f, (k0 * self.dt_out, t_eval[-1]), self.x, method=self.sim.integrator,
                            t_eval=t_eval, max_step=self.sim.step, rtol=self.sim.rtol, atol=self.sim.atol,
                            events=derail)
            self.info["nfev"] += int(sol.nfev)
            ts.append(sol.t)
            xs.append(sol.y.T)
            if sol.status == 1:  # derailed: name the wheelset by its displacement relative to the rail
                t_ev, x_ev = sol.t_events[0][0], sol.y_events[0][0]
                rhs(t_ev, x_ev, *self.args, self._xd, self._loads, self._zeta)
                j = int(np.argmax(np.abs(x_ev[list(WHEELSET_Y)] - self._zeta)))
                failure = Failure(Status.DERAILED, float(t_ev), j + 1)
            elif sol.status < 0:
                failure = Failure(Status.DIVERGED, float(k0 * self.dt_out), detail=f"solve_ivp: {sol.message}")
            else:
                self.x = sol.y[:, -1].copy()
        self.done += n_steps
        t = np.concatenate(ts) if ts else np.zeros(0)
        rows = np.concatenate(xs) if xs else np.zeros((0, N_STATE))
        return rows_to_samples(self.model, t, rows), failure


def rows_to_samples(model: Model, t: np.ndarray, xs: np.ndarray) -> Samples:
    """Outputs (accelerations, loads, alignment) re-evaluated at stored states."""
    args = _args(model)
    n = t.size
    xs = np.ascontiguousarray(xs)
    out_xd = np.empty((n, N_STATE))
    out_loads = np.empty((n, 4, N_LOAD))
    out_zeta = np.empty((n, 4))
    for r in range(n):
        if np.all(np.isfinite(xs[r])):
            rhs(t[r], xs[r], *args, out_xd[r], out_loads[r], out_zeta[r])
        else:
            out_xd[r], out_loads[r], out_zeta[r] = np.nan, np.nan, np.nan
    return _samples(model, t, xs, out_xd, out_loads, out_zeta)


def start(model: Model):
    return RK4Stepper(model) if model.scene.simulation.integrator == "rk4" else ScipyStepper(model)


ENGINE = EngineFunctions(NAME, check_supported, stability, start, linearize)
simulate = ENGINE.simulate
