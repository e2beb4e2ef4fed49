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

from mbsrail.core.coordinates import LOAD, N_LOAD
from mbsrail.core.jit import njit
from mbsrail.model import Model
from mbsrail.model.rhs import make_work, rhs, system
from mbsrail.physics import route as rt

MAX_ITER = 60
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
def _newton(z, n, nw, sy, mass, J_yw, t, tol, max_iter, max_step, limited, loads):
    """Newton's method with a central-difference Jacobian, the step scaled so that no unknown
    of ``limited`` (the wheelsets' lateral positions) moves more than ``max_step``.
    Returns (iterations, largest residual)."""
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
    it = 0
    while True:
        _residual(z, n, nw, sy, mass, J_yw, t, r, loads, zeta, w, x, xd)
        res = np.abs(r).max()
        if res <= tol or it >= max_iter:
            return it, res
        for i in range(m):
            step = 1e-8 * max(1e-3, abs(z[i]))
            zp[:] = z
            zp[i] = z[i] + step
            _residual(zp, n, nw, sy, mass, J_yw, t, rp, loads, zeta, w, x, xd)
            zp[i] = z[i] - step
            _residual(zp, n, nw, sy, mass, J_yw, t, rm, loads, zeta, w, x, xd)
            for k in range(m):
                J[k, i] = (rp[k] - rm[k]) / (2.0 * step)
        dz = np.linalg.solve(J, -r)
        big = 0.0
        for i in limited:
            big = max(big, abs(dz[i]))
        scale = max_step / big if big > max_step else 1.0
        for i in range(m):
            z[i] += scale * dz[i]
        it += 1


def steady_state(model: Model, radius: float, cant: float, speed: float, start: Steady | None = None,
                 tol: float = TOL, max_iter: int = MAX_ITER) -> Steady:
    """The quasi-static state of ``model`` in a constant curve (see :func:`curve_model`), from
    ``start`` (a neighbouring case) or centred running."""
    m = curve_model(model, radius, cant, speed)
    lay = m.layout
    n, nw = lay.n_dof, lay.n_wheelsets
    z = np.zeros(n + nw) if start is None else np.concatenate([start.q, start.omega])
    loads = np.empty((nw, N_LOAD))
    try:
        it, res = _newton(z, n, nw, system(m), m.mass, float(m.contact.J_yw), 0.0, float(tol), int(max_iter),
                          MAX_STEP, np.array(lay.wheelset_y, dtype=np.int64), loads)
    except np.linalg.LinAlgError:  # a singular Jacobian (e.g. a wheel lifted): z holds the last iterate
        it, res = -1, float("nan")
    a_nc = uncompensated(radius, cant, speed, m.route.spacing, m.vehicle.g)
    state = Steady(float(radius), float(cant), float(speed), z[:n].copy(), z[n:].copy(), loads.copy(), int(it),
                   float(res), bool(res <= tol), a_nc)
    return state


def solve(model: Model, radius: float, cant: float, speed: float, start: Steady | None = None,
          steps: int = 6) -> Steady:
    """:func:`steady_state`, by continuation in the curvature when the direct start does not
    converge: ``steps`` cases from a 4x larger radius down to ``radius``, each starting from the
    previous one. Raises :class:`CurvingError` with the last state and the reason."""
    state = steady_state(model, radius, cant, speed, start)
    if state.converged:
        return state
    prev = None
    for f in np.linspace(0.25, 1.0, steps):
        prev = steady_state(model, radius / f, cant * f, speed, prev)
        if not prev.converged:
            break
    if prev is not None and prev.converged:
        return prev
    last = prev if prev is not None else state
    raise CurvingError(reason(state, last), last)


def reason(case: Steady, last: Steady | None = None) -> str:
    """Why a case did not converge, in the user's terms (``last``: where continuation stopped)."""
    last = case if last is None else last
    text = (f"R = {abs(case.radius):g} m, cant {case.cant * 1e3:g} mm, {case.speed * 3.6:g} km/h: no steady "
            + (f"state (Newton: largest residual {case.residual:.3g} N after {case.iterations} iterations"
               if case.iterations >= 0 else "state (the Newton iteration's Jacobian became singular"))
    if last is not case:
        text += f"; continuation from larger radii stopped at R = {abs(last.radius):.0f} m"
    text += ")"
    ysig = np.abs(last.loads[:, LOAD["Y_sigma"]]).max()
    if ysig > 0:
        text += f"; in flange contact ({ysig / 1e3:.1f} kN), the vehicle would climb or overturn"
    return text
