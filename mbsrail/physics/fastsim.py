"""FASTSIM: Kalker's simplified theory of rolling contact (Kalker 1982, "A fast algorithm for the
simplified theory of rolling contact", VSD 11), a second creep law independent of Polach's.

The tangential displacement difference is u = L p (per component), with the flexibilities of the
simplified theory chosen so that its linear limit is Kalker's linear theory (DOMAIN.md sec. 2):

    L1 = 8a / (3 C11 G),   L2 = 8a / (3 C22 G),   L3 = pi a sqrt(a/b) / (4 C23 G).

(Integrating the adhesion traction p = -(1/L) int_x^{a(y)} w dx over the ellipse gives
T_x = -(8 a^2 b / 3 L1) nu_x = -G a b C11 nu_x, T_y = -G a b C22 nu_y - G (ab)^1.5 C23 nu_s.)
Each strip y (n strips across 2b) is marched from the leading edge x = a(y) to the trailing edge
in n elements; the traction at each element centre is the adhesion increment of the rigid slip
w = (nu_x/L1 - nu_s y/L3, nu_y/L2 + nu_s x/L3), clipped to the traction bound mu p_z. The normal
pressure is Kalker's parabolic one, p_z ~ 1 - (x/a)^2 - (y/b)^2, scaled so that the grid carries
exactly N (full sliding then gives exactly mu N). With centre points the translational linear
limit is exact along each strip; the strip (y) quadrature leaves an O(1/n^2) error.

Sign convention as :func:`.polach.polach_creep`: forces on the wheel, opposing the creepages.
"""
from __future__ import annotations

import math

from mbsrail.core.jit import njit


@njit
def fastsim_creep(nu_x, nu_y, nu_s, normal_force, a, b, mu, G, C11, C22, C23, n):
    """FASTSIM creep forces (T_x, T_y) [N] of one wheel on an n x n grid (n strips, n elements).

    Same arguments as :func:`.polach.polach_creep` (without K_S), plus the grid size n.
    """
    if normal_force <= 0.0:
        return 0.0, 0.0
    m = int(n)
    L1 = 8.0 * a / (3.0 * C11 * G)
    L2 = 8.0 * a / (3.0 * C22 * G)
    L3 = math.pi * a * math.sqrt(a / b) / (4.0 * C23 * G)
    kx = nu_x / L1
    ky = nu_y / L2
    ks = nu_s / L3
    dy = 2.0 * b / m
    # the bound at (x, y) is c (a(y)^2 - x^2); the centre-point sum of a(y)^2 - x^2 over a strip
    # is a(y)^3 (4/3) (1 + 1/(2 m^2)) (midpoint rule of a parabola), so c makes sum(mu p_z) = mu N
    s3 = 0.0
    for j in range(m):
        eta = -1.0 + (j + 0.5) * 2.0 / m
        r = math.sqrt(1.0 - eta * eta)
        s3 += r * r * r
    s3 *= a * a * a * dy * (4.0 / 3.0) * (1.0 + 0.5 / (m * m))
    c = mu * normal_force / s3
    Fx = 0.0
    Fy = 0.0
    for j in range(m):
        y = -b + (j + 0.5) * dy
        eta = y / b
        ay = a * math.sqrt(1.0 - eta * eta)
        dx = 2.0 * ay / m
        wx = kx - ks * y  # x-slip does not vary along the strip
        px = 0.0
        py = 0.0
        sx = 0.0
        sy = 0.0
        x_prev = ay
        for i in range(m):
            x = ay - (i + 0.5) * dx
            h = x_prev - x  # dx/2 to the first centre, then dx
            px -= wx * h
            py -= (ky + ks * 0.5 * (x + x_prev)) * h  # w_y linear in x: exact increment
            g = c * (ay * ay - x * x)
            pp = px * px + py * py
            if pp > g * g:
                f = g / math.sqrt(pp)
                px *= f
                py *= f
            sx += px
            sy += py
            x_prev = x
        Fx += sx * dx
        Fy += sy * dx
    return Fx * dy, Fy * dy
