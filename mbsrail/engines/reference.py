"""The hand-coded reference engine: seed eqs (3.1)-(3.3) as one compiled right-hand side.

State x = [q, q', omega] (:mod:`mbsrail.core.coordinates`). The right-hand side is the assembled model's
(:func:`mbsrail.model.rhs.rhs`: M q'' + C q' + K q = contact loads, J_yw omega' = M_spin, the
speed law and the track look-up inside), integrated by fixed-step RK4 inside numba or by a
scipy ``solve_ivp`` method; both run in chunks so that progress is shown and a failure or an
interruption keeps what was computed.
"""
from __future__ import annotations

import math

import numpy as np

from mbsrail.analyses import curving
from mbsrail.core.channels import floor_channels
from mbsrail.core.coordinates import N_LOAD
from mbsrail.core.jit import njit
from mbsrail.core.results import Status
from mbsrail.engines.base import EngineFunctions, Failure, Samples, derail_bound, step_limit_over_speeds, steps_of
from mbsrail.errors import RunFailed
from mbsrail.model import Model
from mbsrail.model.linear import LinearModel, second_order_form
from mbsrail.model.rhs import (
    R_Y,
    System,
    curve_forces,
    curve_terms_held,
    frame_kicks,
    make_work,
    reference_table,
    rhs,
    rhs_at,
    rhs_xva,
    system,
    unpacked,
    work,
)
from mbsrail.physics.route import cant_rate_jump
from mbsrail.physics.speed import kinematics
from mbsrail.scene.schema import SceneError

NAME = "reference"
# kernel status codes (numba returns ints): 0 fine, 1 non-finite state, 2 + j wheelset j derailed
STATUS_OK, STATUS_NAN, STATUS_DERAIL = 0, 1, 2


@njit
def _check(x, tab, zeta, bound):
    """0 if fine, 1 for a non-finite state, 2 + j if wheelset j is beyond the derailment bound
    (``tab``: the state's index table)."""
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return STATUS_NAN
    for j in range(zeta.size):
        if abs(x[tab[j, R_Y]] - zeta[j]) > bound:
            return STATUS_DERAIL + j
    return STATUS_OK


def _rk4_kernel(curved: bool):
    """The RK4 kernel compiled for straight (``curved`` False) or curved track: :func:`rk4_chunk`.
    Before each new time of a step (t, t + h/2, the next step's t) it brings the curve terms up to
    date itself, as :func:`mbsrail.model.rhs.rhs` does: written out here, in the loop's own body,
    where ``sy`` and ``w`` are its arguments (through an inlined helper it cost curved track 17 %,
    :func:`mbsrail.model.rhs.rhs_xva` says why)."""

    @njit
    def kernel(x, t0, h, n_steps, every, sy, bound, out_x, out_xd, out_loads, out_zeta, out_start):
        n = x.size
        # every buffer is allocated here, once per chunk: the step loop allocates nothing
        k1s = np.empty(n)
        k2 = np.empty(n)
        k3 = np.empty(n)
        k4 = np.empty(n)
        xs = np.empty(n)
        nw = sy.tab.shape[0]
        w = make_work(n, nw, sy.bodies.xs.size, sy.bodies.linear.row.size)
        loads_s = np.empty((nw, N_LOAD))
        zeta_s = np.empty(nw)
        P = unpacked(sy, w)  # the arrays every evaluation reads, out of their named tuples once
        tab, law = sy.tab, sy.law
        bxs, rs, last = P[2][0], P[2][1], P[2][2]  # what the check of the curve terms reads
        row = out_start
        X0 = kinematics(t0, law)[0]  # the distance at the start of each step (the kicks' interval)
        for s in range(n_steps):
            t = t0 + s * h
            # a sampled step evaluates its first stage straight into the output rows
            sample = s % every == 0
            k1 = out_xd[row] if sample else k1s
            loads = out_loads[row] if sample else loads_s
            zeta = out_zeta[row] if sample else zeta_s
            X, V, A = kinematics(t, law)
            if curved and not curve_terms_held(X, V, A, bxs, rs, last):
                curve_forces(X, V, A, sy, w)
            rhs_xva(X, V, A, x, k1, loads, zeta, P, curved)
            if sample:
                for i in range(n):
                    out_x[row, i] = x[i]
                row += 1
            st = _check(x, tab, zeta, bound)
            if st != STATUS_OK:
                return st, s, row
            for i in range(n):
                xs[i] = x[i] + 0.5 * h * k1[i]
            X, V, A = kinematics(t + 0.5 * h, law)  # the second and third stages' time
            if curved and not curve_terms_held(X, V, A, bxs, rs, last):
                curve_forces(X, V, A, sy, w)
            rhs_xva(X, V, A, xs, k2, loads_s, zeta_s, P, curved)
            for i in range(n):
                xs[i] = x[i] + 0.5 * h * k2[i]
            rhs_xva(X, V, A, xs, k3, loads_s, zeta_s, P, curved)
            for i in range(n):
                xs[i] = x[i] + h * k3[i]
            # on curved track the last stage is at the next step's own time t0 + (s + 1) h, which t + h
            # misses by round-off, so that the two share their curve terms (curve_terms_held keeps those
            # of the last time); straight track keeps t + h, bit for bit its results of before
            X, V, A = kinematics(t0 + (s + 1) * h if curved else t + h, law)
            if curved and not curve_terms_held(X, V, A, bxs, rs, last):
                curve_forces(X, V, A, sy, w)
            rhs_xva(X, V, A, xs, k4, loads_s, zeta_s, P, curved)
            for i in range(n):
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            if curved:  # the intervals [X0, X1] of consecutive steps join exactly
                X1, V1, _ = kinematics(t + h, law)
                frame_kicks(X0, X1, V1, sy, x)
                X0 = X1
        return STATUS_OK, n_steps, row

    return kernel


# ``curved`` a constant of each kernel: the curve terms' code in the loop, even where never run,
# cost straight track 8 % of the kernel's time (an A/B of the kernel in one process, 2026-12-22)
_RK4 = (_rk4_kernel(False), _rk4_kernel(True))


def _on_curves(sy: System) -> int:
    """Which of a kernel pair (straight, curved) serves the system ``sy``."""
    return int(sy.route.curved != 0.0)


def rk4_chunk(x: np.ndarray, t0: float, h: float, n_steps: int, every: int, sy: System, bound: float,
              out_x: np.ndarray, out_xd: np.ndarray, out_loads: np.ndarray, out_zeta: np.ndarray,
              out_start: int) -> tuple[int, int, int]:
    """Advance ``n_steps`` RK4 steps from (t0, x) in place, writing an output sample every
    ``every`` steps (the first at t0) from row ``out_start``. Returns (status, steps done, rows)."""
    return _RK4[_on_curves(sy)](x, t0, h, n_steps, every, sy, bound, out_x, out_xd, out_loads,
                                             out_zeta, out_start)


def evaluate(model: Model, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(x', loads (wheelsets, N_LOAD), zeta (wheelsets,)) at one state: for linearisation, tests and the Exudyn check."""
    lay = model.layout
    xd = np.empty(lay.n_state)
    loads = np.empty((lay.n_wheelsets, N_LOAD))
    zeta = np.empty(lay.n_wheelsets)
    sy = system(model)
    rhs(float(t), np.ascontiguousarray(x, dtype=float), sy, xd, loads, zeta, work(sy))
    return xd, loads, zeta


def _rhs_given(model: Model, x: np.ndarray, zeta: np.ndarray, zetad: np.ndarray, zetadd: np.ndarray) -> np.ndarray:
    lay = model.layout
    xd = np.empty(lay.n_state)
    loads = np.empty((lay.n_wheelsets, N_LOAD))
    rhs_at(np.ascontiguousarray(x, dtype=float), model.V, model.minv, model.K, model.C, model.contact,
           np.ascontiguousarray(zeta, dtype=float), np.ascontiguousarray(zetad, dtype=float),
           np.ascontiguousarray(zetadd, dtype=float), xd, loads, reference_table(lay))
    return xd


def jacobian(model: Model, x: np.ndarray | None = None, t: float = -1.0, eps: float = 1e-7) -> np.ndarray:
    """Central-difference Jacobian of the right-hand side at ``x`` (default: centred running).
    ``t < 0`` keeps every wheelset before the track's start, i.e. on the design alignment, at
    the speed law's first speed."""
    n = model.layout.n_state
    x = np.zeros(n) if x is None else np.ascontiguousarray(x, dtype=float)
    J = np.empty((n, n))
    _fd_jacobian(float(t), x, float(eps), system(model), J)
    return J


def _jacobian_kernel(curved: bool):
    """:func:`_fd_jacobian` compiled for straight or curved track (as :func:`_rk4_kernel`)."""

    @njit
    def kernel(t, x, eps, sy, J):
        """The loop of :func:`jacobian` compiled: 76 right-hand sides without 76 Python calls into
        numba (a linearisation 0.7 -> 0.2 ms; a stability study point makes four), all at time t."""
        n = x.size
        xp, xm = x.copy(), x.copy()
        fp, fm = np.empty(n), np.empty(n)
        nw = sy.tab.shape[0]
        loads = np.empty((nw, N_LOAD))
        zeta = np.empty(nw)
        w = make_work(n, nw, sy.bodies.xs.size, sy.bodies.linear.row.size)
        P = unpacked(sy, w)
        X, V, A = kinematics(t, sy.law)
        if curved:  # one time: the curve terms once
            curve_forces(X, V, A, sy, w)
        for i in range(n):
            step = eps * max(1.0, abs(x[i]))
            xp[i] = x[i] + step
            xm[i] = x[i] - step
            rhs_xva(X, V, A, xp, fp, loads, zeta, P, curved)
            rhs_xva(X, V, A, xm, fm, loads, zeta, P, curved)
            for r in range(n):
                J[r, i] = (fp[r] - fm[r]) / (2 * step)
            xp[i] = x[i]
            xm[i] = x[i]

    return kernel


_JACOBIAN = (_jacobian_kernel(False), _jacobian_kernel(True))


def _fd_jacobian(t: float, x: np.ndarray, eps: float, sy: System, J: np.ndarray) -> None:
    _JACOBIAN[_on_curves(sy)](t, x, eps, sy, J)


def input_matrices(model: Model, eps: float = 1e-7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """d x'/d zeta_j, d x'/d zeta_j', d x'/d zeta_j'' (n_state, wheelsets) each, about centred
    running: central differences of the right-hand side with the alignment under each wheelset given."""
    n, nw = model.layout.n_state, model.layout.n_wheelsets
    x0 = np.zeros(n)
    out = []
    for which in range(3):
        E = np.empty((n, nw))
        for j in range(nw):
            args = [np.zeros(nw), np.zeros(nw), np.zeros(nw)]
            args[which][j] = eps
            plus = _rhs_given(model, x0, *args)
            args[which][j] = -eps
            E[:, j] = (plus - _rhs_given(model, x0, *args)) / (2 * eps)
        out.append(E)
    return out[0], out[1], out[2]


def linearize(model: Model) -> LinearModel:
    """The vehicle linearised about centred running on the design alignment (Polach's tangent at
    zero creepage, flange inactive), with the alignment input matrices. On a curved route: about
    the quasi-static state in the route's sharpest curve (:mod:`mbsrail.analyses.curving`), at
    the model's speed, without input matrices (the frequency engine does not run curves)."""
    if model.curved:
        return _linearize_in_curve(model)
    A = jacobian(model)
    M, C, K = second_order_form(A, model.mass, model.contact.J_yw)
    return LinearModel(speed_kmh=model.run.speed_kmh, engine=NAME, M=M, C=C, K=K, A=A,
                       E=input_matrices(model), layout=model.layout)


def _linearize_in_curve(model: Model) -> LinearModel:
    radius, cant = curving.design_curve(model.route)
    try:
        st = curving.solve(model, radius, cant, model.V)
    except curving.CurvingError as exc:
        raise RunFailed(f"linearisation in the curve: {exc}") from None
    m = curving.curve_model(model, radius, cant, model.V)
    lay = m.layout
    x = np.concatenate([st.q, np.zeros(lay.n_dof), st.omega])
    A = jacobian(m, x, t=0.0)
    M, C, K = second_order_form(A, m.mass, m.contact.J_yw)
    return LinearModel(speed_kmh=model.run.speed_kmh, engine=NAME, M=M, C=C, K=K, A=A, E=None, layout=lay)


def stability(model: Model) -> dict:
    """RK4 step limit of the reference Jacobian (:func:`mbsrail.engines.base.step_limit_over_speeds`)."""
    return step_limit_over_speeds(model, jacobian)


def check_supported(model: Model) -> None:
    """The reference engine runs every time-domain scene, except solve_ivp on a route whose cant
    has kinks: their impulses (:func:`mbsrail.model.rhs.frame_kicks`) are applied between RK4 steps."""
    if model.curved and model.run.integrator != "rk4" and any(
            cant_rate_jump(model.route, k) != 0.0 for k in range(model.route.s.size)):
        raise SceneError(
            f"simulation.integrator = '{model.run.integrator}': on this track.route the cant has kinks (clothoid "
            "transitions or route-file rows), whose impulses only the fixed-step RK4 applies; use integrator: rk4, "
            "or shape: bloss transitions")


def _samples(model: Model, t, xs, xds, loads, zeta) -> Samples:
    lay = model.layout
    n = lay.n_dof
    qdd = xds[:, n:2 * n]
    h_floor = model.run.floor_height
    floor = floor_channels(qdd, model.floor, h_floor, lay)
    return Samples(t=t, q=xs[:, :n], omega=xs[:, 2 * n:], floor=floor, loads=loads, zeta=zeta, layout=lay)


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
        self.sy = system(model)
        self.bound = derail_bound(model)
        self.done = 0
        self.info: dict = {}

    def advance(self, n_steps: int) -> tuple[Samples, Failure | None]:
        h, every = self.h, self.every
        n_out = n_steps // every + 2
        lay = self.model.layout
        out_x = np.zeros((n_out, lay.n_state))
        out_xd = np.zeros((n_out, lay.n_state))
        out_loads = np.zeros((n_out, lay.n_wheelsets, N_LOAD))
        out_zeta = np.zeros((n_out, lay.n_wheelsets))
        first = self.done
        st, steps, row = rk4_chunk(self.x, first * h, h, n_steps, every, self.sy, self.bound,
                                   out_x, out_xd, out_loads, out_zeta, 0)
        self.done += steps
        self.info["steps"] = self.done
        failure = None
        if st != STATUS_OK:
            failure = _kernel_failure(self.model, st, self.done * h)
        elif self.done == self.n_steps and self.n_steps % every == 0:  # the sample at t = duration
            out_xd[row], out_loads[row], out_zeta[row] = evaluate(self.model, self.done * h, self.x)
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
        sim = model.run
        self.h, self.every, self.n_steps = steps_of(model)
        self.dt_out = self.every * self.h
        self.x = model.x0.copy()
        self.sy = system(model)
        lay = model.layout
        self.w = work(self.sy)
        self.wheelset_y = list(lay.wheelset_y)
        self.bound = derail_bound(model)
        self.done = 0
        self.sim = sim
        self.info: dict = {"nfev": 0}
        self._xd = np.empty(lay.n_state)
        self._loads = np.empty((lay.n_wheelsets, N_LOAD))
        self._zeta = np.empty(lay.n_wheelsets)

    def _f(self, t, x):
        rhs(t, x, self.sy, self._xd, self._loads, self._zeta, self.w)
        return self._xd.copy()

    def _derail(self, t, x):
        rhs(t, x, self.sy, self._xd, self._loads, self._zeta, self.w)
        return self.bound - float(np.max(np.abs(x[self.wheelset_y] - self._zeta)))

    _derail.terminal = True  # type: ignore[attr-defined]

    def advance(self, n_steps: int) -> tuple[Samples, Failure | None]:
        from scipy.integrate import solve_ivp  # lazy: scipy.integrate 880 ms at import (tools/import_costs.py)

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
                rhs(t_ev, x_ev, self.sy, self._xd, self._loads, self._zeta, self.w)
                j = int(np.argmax(np.abs(x_ev[self.wheelset_y] - self._zeta)))
                failure = Failure(Status.DERAILED, float(t_ev), j + 1)
            elif sol.status < 0:
                failure = Failure(Status.DIVERGED, float(k0 * self.dt_out), detail=f"solve_ivp: {sol.message}")
            else:
                self.x = sol.y[:, -1].copy()
        self.done += n_steps
        t = np.concatenate(ts) if ts else np.zeros(0)
        rows = np.concatenate(xs) if xs else np.zeros((0, self.model.layout.n_state))
        return rows_to_samples(self.model, t, rows), failure


def rows_to_samples(model: Model, t: np.ndarray, xs: np.ndarray) -> Samples:
    """Outputs (accelerations, loads, alignment) re-evaluated at stored states."""
    lay = model.layout
    sy = system(model)
    w = work(sy)
    n = t.size
    xs = np.ascontiguousarray(xs)
    out_xd = np.empty((n, lay.n_state))
    out_loads = np.empty((n, lay.n_wheelsets, N_LOAD))
    out_zeta = np.empty((n, lay.n_wheelsets))
    for r in range(n):
        if np.all(np.isfinite(xs[r])):
            rhs(t[r], xs[r], sy, out_xd[r], out_loads[r], out_zeta[r], w)
        else:
            out_xd[r], out_loads[r], out_zeta[r] = np.nan, np.nan, np.nan
    return _samples(model, t, xs, out_xd, out_loads, out_zeta)


def start(model: Model):
    return RK4Stepper(model) if model.run.integrator == "rk4" else ScipyStepper(model)


ENGINE = EngineFunctions(NAME, check_supported, stability, start, linearize)
simulate = ENGINE.simulate
