"""The track's design geometry (the route) as functions of the arc length s: curvature kappa(s)
[1/m] and cant h(s) [m], the cant angle phi_t = asin(h / (2 l_r)) (CURVING.md sec. 1); the
lateral irregularity (:mod:`.track`) lies on top of it.

Sign convention: y points left (wheel 1's side) and z up, so a curve to the left has
kappa > 0 (its centre on the +y side); the cant is signed like the curve it banks: h > 0 raises
the right (-y) rail and tilts the track plane towards +y. Then the in-plane lateral acceleration
a track-following body feels is -(V^2 kappa cos phi_t - g sin phi_t) (CURVING.md sec. 2).

A :class:`Route` is a list of sections [s_i, s_{i+1}), each with kappa and h going from their
start to their end values along a shape f(xi), xi = (s - s_i) / L_i: linear (straight, circular
curve, clothoid transition, CSV rows; GENSYS transition type 'R') or Bloss's cubic 3 xi^2 -
2 xi^3 (zero slope at both ends, so the cant rate and the frame's yaw acceleration do not jump).
Before its start and beyond its end the route keeps its end values.

The offsets between bodies at different arc lengths (:func:`frame_offsets`) are what a
track-following model needs of the geometry: seen from a reference body's own local frame at
s_ref, the track centreline at s_ref + x lies Y(x) = int_0^x (x - u) kappa(s_ref + u) du to the
side (the versine, kappa x^2 / 2 on a circle) with a heading Theta(x) = int_0^x kappa, kappa
the curvature in the track plane. Both are integrated piece by piece between the section
boundaries, so they are exact for every section shape, also where the span holds a section end.
(Until issue 19's tight curve they were taken with kappa linear between the two bodies: at a
70 m clothoid's ends into 300 m that was 2.6 mm off for a bogie 9.5 m from the carbody, and
1.4 mm and 0.29 mrad off between a wheelset and its bogie, whose offsets were each taken from
the carbody: tools/curving_numbers.py.)
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from mbsrail.core.jit import njit

LINEAR, BLOSS = 0, 1
SHAPES = {"clothoid": LINEAR, "bloss": BLOSS}


class Route(NamedTuple):
    """Sections [s[i], s[i + 1]) (all float arrays, so numba can take the tuple)."""

    s: np.ndarray  # (n + 1,) section boundaries [m]
    k0: np.ndarray  # (n,) curvature at each section's start and end [1/m]
    k1: np.ndarray
    h0: np.ndarray  # (n,) cant at each section's start and end [m]
    h1: np.ndarray
    shape: np.ndarray  # (n,) LINEAR or BLOSS
    spacing: float  # rail spacing 2 l_r [m]
    curved: float  # 1.0 where any curvature or cant is nonzero: 0.0 skips every curve term


def straight(spacing: float = 1.5) -> Route:
    """Straight, level track: the route of every scene without ``track.route``."""
    z = np.zeros(1)
    return Route(np.array([0.0, 1.0]), z, z, z, z, z, float(spacing), 0.0)


def from_sections(s: np.ndarray, k0, k1, h0, h1, shape, spacing: float) -> Route:
    k0, k1, h0, h1 = (np.asarray(a, dtype=float) for a in (k0, k1, h0, h1))
    curved = 1.0 if (np.any(k0 != 0) or np.any(k1 != 0) or np.any(h0 != 0) or np.any(h1 != 0)) else 0.0
    return Route(np.asarray(s, dtype=float), k0, k1, h0, h1, np.asarray(shape, dtype=float), float(spacing), curved)


@njit(inline="always")
def _shape(kind, xi):
    """(f, df/dxi, d2f/dxi2) of a section's shape at xi in [0, 1]."""
    if kind == BLOSS:
        return xi * xi * (3.0 - 2.0 * xi), 6.0 * xi * (1.0 - xi), 6.0 - 12.0 * xi
    return xi, 1.0, 0.0


@njit(inline="always")
def _bisect(nodes, s, hi):
    """lo with nodes[lo] <= s < nodes[lo + 1] in [0, hi) (numba's searchsorted costs 10x here)."""
    lo = 0
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if nodes[mid] <= s:
            lo = mid
        else:
            hi = mid
    return lo


@njit(inline="always")
def section_of(s, nodes, guess):
    """The section i holding arc length s among the section boundaries ``nodes`` (a route's
    ``s``): nodes[i] <= s < nodes[i + 1], -1 at or before the route's start, n (the number of
    sections) at or beyond its end; ``guess`` is tried first (a body's section of the previous
    call: the look-up is then two comparisons, not a bisection). It takes the array, not the
    Route: an inlined helper with a loop that takes a tuple of arrays made numba count references
    to every array of it at each call, which cost 5x the look-up (tools/bench_route.py)."""
    n = nodes.size - 1
    if s <= nodes[0]:
        return -1
    if s >= nodes[n]:
        return n
    if 0 <= guess < n and nodes[guess] <= s < nodes[guess + 1]:
        return guess
    return _bisect(nodes, s, n)


@njit(inline="always")
def route_in(i, s, r):
    """:func:`route_at` at arc length s in its section i (:func:`section_of`)."""
    n = r.k0.size
    if i < 0:
        return r.k0[0], 0.0, r.h0[0], 0.0, 0.0
    if i >= n:
        return r.k1[n - 1], 0.0, r.h1[n - 1], 0.0, 0.0
    L = r.s[i + 1] - r.s[i]
    f, df, ddf = _shape(r.shape[i], (s - r.s[i]) / L)
    dk, dh = r.k1[i] - r.k0[i], r.h1[i] - r.h0[i]
    return r.k0[i] + dk * f, dk * df / L, r.h0[i] + dh * f, dh * df / L, dh * ddf / (L * L)


@njit(inline="always")
def route_at(s, r):
    """(kappa, dkappa/ds, h, dh/ds, d2h/ds2) at arc length s."""
    return route_in(section_of(s, r.s, -1), s, r)


@njit(inline="always")
def first_boundary_after(s, r):
    """The index of the first section boundary r.s[k] > s (r.s.size if none)."""
    if s < r.s[0]:
        return 0
    return _bisect(r.s, s, r.s.size) + 1


@njit(inline="always")
def cant_rate_jump(r, k):
    """The jump of dphi_t/ds at the section boundary r.s[k] (the route's start and end included,
    where the cant holds still beyond): nonzero at a clothoid's or a CSV row's kink in the cant,
    zero at a Bloss transition's ends (its slope is zero there)."""
    n = r.k0.size
    before = 0.0
    if k > 0:
        _, d, _ = _shape(r.shape[k - 1], 1.0)
        before = (r.h1[k - 1] - r.h0[k - 1]) * d / (r.s[k] - r.s[k - 1])
    after = 0.0
    if k < n:
        _, d, _ = _shape(r.shape[k], 0.0)
        after = (r.h1[k] - r.h0[k]) * d / (r.s[k + 1] - r.s[k])
    if after == before:
        return 0.0
    h = r.h0[k] if k < n else r.h1[n - 1]
    return cant_angle(h, after, 0.0, r.spacing)[1] - cant_angle(h, before, 0.0, r.spacing)[1]


@njit(inline="always")
def cant_angle(h, dh, ddh, spacing):
    """(phi_t, dphi_t/ds, d2phi_t/ds2, sin phi_t, cos phi_t) of the cant h = spacing sin(phi_t)
    and its s-derivatives."""
    if h == 0.0 and dh == 0.0 and ddh == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 1.0
    c = math.sqrt(spacing * spacing - h * h)
    ic = 1.0 / c
    d1 = dh * ic
    return math.asin(h / spacing), d1, (ddh + d1 * d1 * h) * ic, h / spacing, c / spacing


GAUSS3 = ((-math.sqrt(0.6), 5.0 / 9.0), (0.0, 8.0 / 9.0), (math.sqrt(0.6), 5.0 / 9.0))  # (node, weight) on [-1, 1]


@njit(inline="always")
def _plane_curvature_in(i, s, rs, k0, k1, h0, h1, shape, spacing):
    """kappa cos phi_t at s inside section i (-1: before the route, n: beyond it, where the
    route keeps its end values) of the route's arrays, without looking the section up."""
    n = k0.size
    if i < 0:
        k, h = k0[0], h0[0]
    elif i >= n:
        k, h = k1[n - 1], h1[n - 1]
    else:
        f = _shape(shape[i], (s - rs[i]) / (rs[i + 1] - rs[i]))[0]
        k, h = k0[i] + (k1[i] - k0[i]) * f, h0[i] + (h1[i] - h0[i]) * f
    c = h / spacing
    return k * math.sqrt(1.0 - c * c)  # cos(phi_t), cant_angle's without its asin


@njit(inline="always")
def plane_curvature(s, r):
    """kappa cos phi_t at s: the curvature in the track plane (the yaw of a canted frame per metre)."""
    k, _, h, _, _ = route_at(s, r)
    c = h / r.spacing
    return k * math.sqrt(1.0 - c * c)


@njit(inline="always")
def frame_offsets(s_ref, x, r, k_ref, k_end, guess=-1):
    """(Y, Theta, dY/ds_ref, dTheta/ds_ref): the track centreline at s_ref + x seen from the
    local frame at s_ref (module docstring), Y = int_0^x (x - u) k(s_ref + u) du and Theta =
    int_0^x k with k the curvature in the track plane (:func:`plane_curvature`; ``k_ref`` and
    ``k_end`` its values at s_ref and s_ref + x), and their rates as the frame moves along,
    dY/ds_ref = Theta - x k(s_ref) and dTheta/ds_ref = k(s_ref + x) - k(s_ref). Three-point Gauss
    on each piece between section boundaries: exact for kappa of every shape (a cubic at most,
    the integrand a quartic) but for the cant's cos phi_t, which is no polynomial on a Bloss
    cubic (its error there 2e-9 m at 300 m: tests/engines/test_curving.py); in closed form,
    Y = k x^2 / 2 and Theta = k x, where s_ref and s_ref + x lie in one section of constant
    curvature and cant (most of a route, and a third of the curve terms' cost there). ``guess``:
    the section of the lower end, min(s_ref, s_ref + x), if known (:func:`section_of`)."""
    rs, k0, k1, h0, h1, shape, spacing = r.s, r.k0, r.k1, r.h0, r.h1, r.shape, r.spacing  # locals: see section_of
    a, b = (s_ref, s_ref + x) if x >= 0.0 else (s_ref + x, s_ref)
    end = s_ref + x
    i0 = section_of(a, rs, guess)  # the first boundary after a (first_boundary_after's, from a's section)
    k = i0 + 1 if i0 >= 0 or a < rs[0] else 1
    if k >= rs.size or rs[k] >= b:  # one piece: where the section's curvature and cant hold still
        i, n = k - 1, k0.size  # (a circular curve, straight track, beyond the route's ends), Y and
        if i < 0 or i >= n or (k0[i] == k1[i] and h0[i] == h1[i]):  # Theta in closed form
            kc = _plane_curvature_in(i, a, rs, k0, k1, h0, h1, shape, spacing)
            th = kc * x
            return 0.5 * th * x, th, th - x * k_ref, k_end - k_ref
    th, Y = 0.0, 0.0
    lo = a
    while lo < b:
        hi = rs[k] if k < rs.size and rs[k] < b else b
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        for g, wt in GAUSS3:
            sg = mid + half * g
            kg = _plane_curvature_in(k - 1, sg, rs, k0, k1, h0, h1, shape, spacing) * wt * half
            th += kg
            Y += (end - sg) * kg
        lo = hi
        k += 1
    if x < 0.0:
        th, Y = -th, -Y
    return Y, th, th - x * k_ref, k_end - k_ref


def uncompensated(V, kappa, phi_t, g: float):
    """The in-plane lateral acceleration a body's track frame imposes, V^2 kappa cos(phi_t) -
    g sin(phi_t) [m/s2] (CURVING.md sec. 2), signed like kappa (scalars or arrays)."""
    return V * V * kappa * np.cos(phi_t) - g * np.sin(phi_t)


@njit
def _evaluate_into(r, s, kappa, cant):
    for i in range(s.size):
        kappa[i], _, cant[i], _, _ = route_at(s[i], r)


def evaluate(r: Route, s: np.ndarray) -> dict[str, np.ndarray]:
    """kappa [1/m], h [m] and phi_t [rad] at the arc lengths ``s`` (outputs, figures, tests),
    by one compiled loop over :func:`route_at`."""
    s = np.asarray(s, dtype=float)
    flat = np.ascontiguousarray(s.ravel())
    k, h = np.empty(flat.size), np.empty(flat.size)
    _evaluate_into(r, flat, k, h)
    return {"kappa": k.reshape(s.shape), "cant": h.reshape(s.shape),
            "phi_t": np.arcsin(h / r.spacing).reshape(s.shape)}


def plan_view(r: Route, s0: float, s1: float, step: float = 1.0) -> dict[str, np.ndarray]:
    """The centreline in plan view between the arc lengths s0 < s1, for drawing it: at nodes s
    (every section boundary inside, at most ``step`` apart) the heading theta = int kappa ds and
    the position x = int cos(theta) ds, y = int sin(theta) ds, all zero at s0 (x along the tangent
    there, y to the left), and kappa. Simpson's rule on each node interval: theta exact where
    kappa is a cubic (every shape, between boundaries), x and y to O(step^4 kappa^4) per metre."""
    inner = r.s[(r.s > s0) & (r.s < s1)]
    edges = np.unique(np.concatenate([[s0, s1], inner]))
    s = np.concatenate([np.linspace(a, b, max(1, math.ceil((b - a) / step)) + 1)[:-1]
                        for a, b in zip(edges[:-1], edges[1:])] + [[s1]])
    h = np.diff(s)
    quarter = s[:-1, None] + h[:, None] * np.array([0.25, 0.5, 0.75])
    k = evaluate(r, s)["kappa"]
    kq = evaluate(r, quarter)["kappa"]
    # inside a section kappa is its cubic: Simpson on [a, a + h/2] and on [a, b] is exact
    dth_mid = h / 12.0 * (k[:-1] + 4.0 * kq[:, 0] + kq[:, 1])
    dth = h / 6.0 * (k[:-1] + 4.0 * kq[:, 1] + k[1:])
    theta = np.concatenate([[0.0], np.cumsum(dth)])
    th_mid = theta[:-1] + dth_mid
    x = np.concatenate([[0.0], np.cumsum(h / 6.0 * (np.cos(theta[:-1]) + 4.0 * np.cos(th_mid) + np.cos(theta[1:])))])
    y = np.concatenate([[0.0], np.cumsum(h / 6.0 * (np.sin(theta[:-1]) + 4.0 * np.sin(th_mid) + np.sin(theta[1:])))])
    return {"s": s, "x": x, "y": y, "theta": theta, "kappa": k}


class PoseTable(NamedTuple):
    """The centreline's plan-view pose at nodes s (see :func:`pose_table`), for engines that move
    bodies along the route in inertial coordinates (the Exudyn engine on curved track)."""

    s: np.ndarray  # (n,) nodes [m], increasing
    x: np.ndarray  # (n,) position along the tangent at s[0] [m]
    y: np.ndarray  # (n,) position to its left [m]
    theta: np.ndarray  # (n,) heading [rad]
    kappa: np.ndarray  # (n,) curvature [1/m]


def pose_table(r: Route, s0: float, s1: float, step: float = 0.5) -> PoseTable:
    """The plan view (:func:`plan_view`) between s0 and s1 as a table for :func:`pose_at`."""
    p = plan_view(r, s0, s1, step)
    return PoseTable(p["s"], p["x"], p["y"], p["theta"], p["kappa"])


@njit(inline="always")
def _hermite(u, L, f0, d0, f1, d1):
    """Cubic Hermite interpolation on [0, L] at u from the end values and slopes."""
    t = u / L
    t2 = t * t
    t3 = t2 * t
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * f0 + (t3 - 2.0 * t2 + t) * L * d0
            + (-2.0 * t3 + 3.0 * t2) * f1 + (t3 - t2) * L * d1)


@njit(inline="always")
def pose_at(s, p):
    """(x, y, theta) of the centreline at arc length s inside the table: cubic Hermite between
    its nodes with the exact slopes (cos theta, sin theta, kappa), so the error is O(step^4 kappa^3)
    in position and O(step^4 kappa'') in heading (below 1e-9 m and rad at 0.5 m steps on a 150 m
    radius: tests/engines/test_exudyn_curve.py)."""
    lo = _bisect(p.s, s, p.s.size - 1)
    L = p.s[lo + 1] - p.s[lo]
    u = s - p.s[lo]
    th0, th1 = p.theta[lo], p.theta[lo + 1]
    return (_hermite(u, L, p.x[lo], math.cos(th0), p.x[lo + 1], math.cos(th1)),
            _hermite(u, L, p.y[lo], math.sin(th0), p.y[lo + 1], math.sin(th1)),
            _hermite(u, L, th0, p.kappa[lo], th1, p.kappa[lo + 1]))
