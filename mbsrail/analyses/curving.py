"""Quasi-static curving: the steady state of the vehicle in the body of a constant curve, every
velocity zero (GENSYS's QUASI analysis, CURVING.md sec. 2), found by Newton's method on the
model's one right-hand side (:func:`mbsrail.model.rhs.rhs`).

The unknowns are the coordinates q and the wheelsets' spin-rate perturbations omega (the
steady rolling on the curve); the residual is the generalised force M q'' and the spin moment
J_yw omega' at q' = 0. Flange contact makes the residual stiff and kinked (100 MN/m beyond the
clearance), so each Newton step is limited (:data:`MAX_STEP`) and a case that does not
converge from the straight-track start is approached by continuation from a larger radius
(:func:`sweep`), as one does by hand with GENSYS.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mbsrail.core.coordinates import N_LOAD
from mbsrail.core.jit import njit
from mbsrail.model import Model
from mbsrail.model.rhs import make_work, rhs, system
from mbsrail.physics import route as rt

MAX_ITER = 60
PTC_ITER = 150  # pseudo-transient steps where Newton does not converge (0.1-0.2 ms each)
TOL = 1e-6  # N (and N m): the residual's largest entry; 1e-10 of the wheel load
MAX_STEP = 1e-3  # m: the largest change of a wheelset's lateral position per Newton step (the flange clearance is 6 mm)
ARC = 1e5  # m: the constant curve the steady state sits in, the vehicle at its middle
NORMAL_FORCE_TOL = 1e-12  # relative to Q0 (see curve_model)


class CurvingError(Exception):
    """A steady state that did not converge; ``state`` holds the last iterate."""

    def __init__(self, message: str, state: Steady):
        super().__init__(message)
        self.state = state


@dataclass(frozen=True)
class Steady:
    """The quasi-static state of one case and its wheel/rail loads."""

    radius: float  # m (signed: > 0 left)
    cant: float  # m
    speed: float  # m/s
    q: np.ndarray  # (n_dof,)
    omega: np.ndarray  # (wheelsets,)
    loads: np.ndarray  # (wheelsets, N_LOAD)
    iterations: int  # -1: stopped at a singular Jacobian
    residual: float  # largest |residual| entry [N, N m]
    converged: bool
    a_nc: float  # uncompensated lateral acceleration in the track plane [m/s2]


def curve_model(model: Model, radius: float, cant: float, speed: float) -> Model:
    """``model`` in the body of a constant curve of radius ``radius`` (signed: > 0 turns left)
    and cant ``cant`` (signed like the curve), at the constant speed ``speed`` [m/s]."""
    k, h = (1.0 / radius if np.isfinite(radius) else 0.0), cant
    one = np.ones(1)
    route = rt.from_sections(np.array([-ARC, ARC]), k * one, k * one, h * one, h * one, np.zeros(1),
                             model.route.spacing)
    # the normal forces to 1e-12 Q0 and up to 200 iterations: at the default 1e-6 Q0 the
    # iteration's stopping point is noise of order 1e5 N/m in the finite differences of Newton's
    # Jacobian and of the linearisation (centred running hides it by symmetry; a curve does not)
    contact = model.contact._replace(tol=NORMAL_FORCE_TOL, max_iter=max(model.contact.max_iter, 200.0))
    return replace(model.at_speed(speed), route=route, contact=contact)


def design_curve(route: rt.Route) -> tuple[float, float]:
    """(radius, cant) of the route's sharpest curve (its largest |kappa|; ties: the first), the
    curve that linearisations of a curved scene are made in; radius is signed (> 0 left) and
    infinite on a canted straight."""
    k = np.concatenate([route.k0, route.k1])
    h = np.concatenate([route.h0, route.h1])
    i = int(np.argmax(np.abs(k))) if np.any(k != 0) else int(np.argmax(np.abs(h)))
    return (1.0 / k[i] if k[i] != 0 else np.inf), float(h[i])


def uncompensated(radius: float, cant: float, speed: float, spacing: float, g: float) -> float:
    """a_nc of a case [m/s2], positive outwards (:func:`mbsrail.physics.route.uncompensated` with
    the case's sign; a canted straight counts as a left curve)."""
    phi = float(np.arcsin(cant / spacing))
    if not np.isfinite(radius):
        return float(rt.uncompensated(speed, 0.0, phi, g))
    return float(np.sign(radius) * rt.uncompensated(speed, 1.0 / radius, phi, g))


@njit
def _residual(z, n, nw, sy, mass, J_yw, t, out, loads, zeta, w, x, xd):
    """The steady-state residual at the unknowns z = [q, omega]: M q'' and J_yw omega' at q' = 0."""
    for i in range(n):
        x[i] = z[i]
        x[n + i] = 0.0
    for j in range(nw):
        x[2 * n + j] = z[n + j]
    rhs(t, x, sy, xd, loads, zeta, w)
    for i in range(n):
        out[i] = xd[n + i] * mass[i]
    for j in range(nw):
        out[n + j] = xd[2 * n + j] * J_yw


@njit
def _jacobian(z, n, nw, sy, mass, J_yw, t, loads, zeta, w, x, xd, zp, rp, rm, J):
    """The residual's central-difference Jacobian at z into J."""
    m = z.size
    for i in range(m):
        step = 1e-8 * max(1e-3, abs(z[i]))
        zp[:] = z
        zp[i] = z[i] + step
        _residual(zp, n, nw, sy, mass, J_yw, t, rp, loads, zeta, w, x, xd)
        zp[i] = z[i] - step
        _residual(zp, n, nw, sy, mass, J_yw, t, rm, loads, zeta, w, x, xd)
        for k in range(m):
            J[k, i] = (rp[k] - rm[k]) / (2.0 * step)


@njit
def _limit(dz, limited, max_step):
    """The factor that keeps every unknown of ``limited`` within ``max_step`` of its value."""
    big = 0.0
    for i in limited:
        big = max(big, abs(dz[i]))
    return max_step / big if big > max_step else 1.0


@njit
def _newton(z, n, nw, sy, mass, J_yw, t, tol, max_iter, max_step, limited, loads, transient):
    """Newton's method with a central-difference Jacobian, the step scaled so that no unknown
    of ``limited`` (the wheelsets' lateral positions) moves more than ``max_step``.

    ``transient``: pseudo-transient continuation instead (Kelley & Keyes, SIAM J. Numer. Anal.
    35, 1998): each step solves (J - D / dt) dz = -r, D = |diag J|, a backward-Euler step of
    D z' = r(z) that is Newton's as dt grows; dt doubles after a step that lowers the residual
    and halves after one that does not, and a backtracking line search (Armijo, on |r|^2) keeps
    every step from raising it much. Slower than plain Newton, but it does not cycle where the
    contact forces bend sharply (two-point contact on profile tables). Returns (iterations,
    largest residual)."""
    m = n + nw
    zeta = np.empty(nw)
    w = make_work(2 * n + nw, nw, sy.bodies.xs.size, sy.bodies.linear.row.size)
    x = np.empty(2 * n + nw)
    xd = np.empty(2 * n + nw)
    r = np.empty(m)
    rp = np.empty(m)
    rm = np.empty(m)
    J = np.empty((m, m))
    zp = z.copy()
    zt = z.copy()
    dt = 1.0
    _residual(z, n, nw, sy, mass, J_yw, t, r, loads, zeta, w, x, xd)
    it = 0
    while True:
        res = np.abs(r).max()
        if res <= tol or it >= max_iter:  # loads holds those of z: its residual was the last evaluated
            return it, res
        _jacobian(z, n, nw, sy, mass, J_yw, t, loads, zeta, w, x, xd, zp, rp, rm, J)
        if transient:
            for i in range(m):
                J[i, i] -= abs(J[i, i]) / dt
        dz = np.linalg.solve(J, -r)
        scale = _limit(dz, limited, max_step)
        if not transient:
            for i in range(m):
                z[i] += scale * dz[i]
            _residual(z, n, nw, sy, mass, J_yw, t, r, loads, zeta, w, x, xd)
        else:
            merit = np.dot(r, r)
            while True:
                for i in range(m):
                    zt[i] = z[i] + scale * dz[i]
                _residual(zt, n, nw, sy, mass, J_yw, t, rp, loads, zeta, w, x, xd)
                if np.dot(rp, rp) <= (1.0 - 1e-4 * scale) * merit or scale < 1e-4:
                    break
                scale *= 0.5
            z[:] = zt
            dt = min(2.0 * dt, 1e12) if np.abs(rp).max() < res else max(0.5 * dt, 1e-3)
            r[:] = rp
        it += 1


def steady_state(model: Model, radius: float, cant: float, speed: float, start: Steady | None = None,
                 tol: float = TOL, max_iter: int = MAX_ITER, transient: bool = True) -> Steady:
    """The quasi-static state of ``model`` in a constant curve (see :func:`curve_model`), from
    ``start`` (a neighbouring case) or centred running: Newton's method, and where it does not
    converge (or meets a singular Jacobian) pseudo-transient continuation from the same start
    (:func:`_newton`, up to :data:`PTC_ITER` steps; ``transient=False``: Newton alone)."""
    m = curve_model(model, radius, cant, speed)
    lay = m.layout
    n, nw = lay.n_dof, lay.n_wheelsets
    z0 = np.zeros(n + nw) if start is None else np.concatenate([start.q, start.omega])
    loads = np.empty((nw, N_LOAD))
    args = (n, nw, system(m), m.mass, float(m.contact.J_yw), 0.0, float(tol))
    limited = np.array(lay.wheelset_y, dtype=np.int64)
    attempts = [(False, max_iter)] + ([(True, PTC_ITER)] if transient and PTC_ITER > 0 else [])
    for ptc, iters in attempts:
        z = z0.copy()
        try:
            it, res = _newton(z, *args, int(iters), MAX_STEP, limited, loads, ptc)
        except np.linalg.LinAlgError:  # a singular Jacobian (e.g. a wheel lifted): z holds the last iterate
            it, res = -1, float("nan")
        if res <= tol:
            break
    a_nc = uncompensated(radius, cant, speed, m.route.spacing, m.vehicle.g)
    return Steady(float(radius), float(cant), float(speed), z[:n].copy(), z[n:].copy(), loads.copy(), int(it),
                  float(res), bool(res <= tol), a_nc)


def solve(model: Model, radius: float, cant: float, speed: float, start: Steady | None = None,
          first: float = 0.25, smallest: float = 1.0 / 64.0) -> Steady:
    """:func:`steady_state`, by continuation in the load when the direct start does not converge:
    the curvature and the cant scaled by f, from f = ``first`` (a 4x larger radius) up to 1, each
    case starting from the last converged one. The step in f doubles after a case that converges
    and halves after one that does not, down to ``smallest`` (adaptive continuation: a fixed
    ladder of 6 cases failed wherever the state moves fast, as where a flange comes into contact).
    Raises :class:`CurvingError` with the last state and the reason."""
    state = steady_state(model, radius, cant, speed, start)
    if state.converged:
        return state
    f, step = 0.0, first
    prev = last = None
    while f < 1.0 and step >= smallest:
        g = min(1.0, f + step)
        case = steady_state(model, radius / g, cant * g, speed, prev)
        last = case
        if case.converged:
            f, prev = g, case
            step *= 2.0
        else:
            step *= 0.5
    if f >= 1.0 and prev is not None:
        return prev
    last = state if last is None else last
    raise CurvingError(reason(state, last), last)


def reason(case: Steady, last: Steady | None = None) -> str:
    """Why the solver found no steady state, in the user's terms (``last``: where continuation
    stopped); what the last iterate means for the vehicle is :mod:`.curving_cases`' to say."""
    last = case if last is None else last
    if case.iterations >= 0:
        text = (f"no steady state found (largest residual {case.residual:.3g} N after {case.iterations} "
                "iterations of Newton and pseudo-transient continuation")
    else:
        text = "no steady state found (the Jacobian became singular"
    if last is not case:
        text += f"; continuation in the load stopped at R = {abs(last.radius):.0f} m"
    return text + ")"
