"""CONTACT's contact reference location for one wheel on its rail at a prescribed wheelset pose
(issue 13, the Manchester-benchmark verification; facts and sources in
tests/data/contact_mbench/README.md).

The rigid table of :mod:`.geometry` gives the point of minimum gap. E.A.H. Vollebregt's CONTACT
reports instead a "contact reference location" per patch, "centered within the contact patch
in a weighted sense" (user guide, sec. "Identification of contact patches"). Its module 1
(src/m_wr_locatecp.f90) builds it from the undeformed distance at the wheelset's actual
position, i.e. lowered by the approach that carries the load:

1. The contact locus. For a prismatic rail the smallest vertical distance at a lateral
   position lies where the wheel surface's tangent plane contains the track's rolling
   direction. On a wheel cross-section of radius r(s), rolled and then yawed by psi, that is
   the point at angle theta with sin(theta) = -r'(s) tan(psi) from the lowest point
   (``locus_prismatic``; zero without yaw, large on the flange where r' = tan 70 deg).
2. The vertical gap g(s) = Z_wheel - Z_rail along the locus (``locate_interpen_1d``); the wheel
   is lowered by the approach below first touch, the interpenetration is pen = -g > 0.
3. Interpenetration regions: the contiguous runs with pen > 0.
4. Per region, the weighted centre: weight = integral over x of pen(x, y)^2 with
   pen(x, y) = pen(y) - x^2 / (2 r_nom), i.e. (16/15) pen(y)^(5/2) sqrt(2 r_nom) per unit of
   lateral length (``compute_wgt_center_1d``, squared gap, CONTACT's default ``gapwgt = 0``;
   the constant factor cancels). The centre's x, y and the rail's surface inclination are
   averaged with that weight.
5. Regions closer than ``d_sep`` (distance between their facing ends, in y and z) whose
   average inclinations differ by at most ``a_sep`` are combined into one patch, their centres
   averaged with their total weights (``combine_cpatches``).
6. The reference point is p = (x_c, y_c, Z_rail(y_c)); in the wheel's own frame
   R^T (p - axle centre) = (XCP(W), b + YCP(W), -(r_nom + ZCP(W))), b the wheel's lateral
   position on the axle (``wr_setup_cp``; ZCP(W) counts down).

Frame (SI units), one side as in :class:`.geometry.Side`: ``X`` forward, ``Y`` outward from
the track centre, ``Z`` up, origin on the track centre line in the plane of the rail tops.
Wheelset pose: ``y`` lateral shift toward this wheel, ``roll`` + lifts this wheel, ``yaw`` +
turns the rolling direction toward this wheel's side (this wheel moves back); the orientation
is roll then yaw, R = R_x(roll) R_z(yaw) (CONTACT's roll-yaw-pitch order, user guide sec.
"Wheelset degrees of freedom"; pitch does not change a round wheel). For CONTACT's right wheel:
``y = Y_WS, roll = -ROLL_WS, yaw = YAW_WS``; for its left wheel ``y = -Y_WS, roll = ROLL_WS,
yaw = -YAW_WS`` (CONTACT solves a left wheel as the mirrored right one).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mbsrail.profiles.contact_table import GeometryError, Side

GAP_WEIGHT_EXPONENT = 2.5  # squared gap integrated over x on a parabola: pen(y)^(5/2)


def wheelset_rotation(roll: float, yaw: float) -> np.ndarray:
    """R = R_x(roll) R_z(yaw) in the side frame (wheelset axes -> side axes)."""
    cr, sr, cy, sy = math.cos(roll), math.sin(roll), math.cos(yaw), math.sin(yaw)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rx @ rz


@dataclass(frozen=True)
class Locus:
    """The contact locus on the wheel at one pose, sampled along the wheel profile.

    ``s`` wheel profile coordinate; ``x, y, z`` the locus point in the side frame with the axle
    at height ``z_axle``; ``zr`` the rail surface height at ``y``; ``gap = z - zr`` (> 0 apart);
    ``gamma`` the rail's contact angle at ``y``, atan(-dZ_rail/dY) in the side frame (+ when
    the normal leans toward the track centre, as ``gamma_X`` of the table) [m, rad]."""

    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    zr: np.ndarray
    gap: np.ndarray
    gamma: np.ndarray
    z_axle: float


def contact_locus(side: Side, y: float, roll: float, yaw: float, z_axle: float = 0.0,
                  ds: float = 1e-5) -> Locus:
    """The locus (step 1-2 of the module docstring) on the whole usable wheel profile, sampled
    every ``ds`` along s. Without yaw it is the lowest line of the wheel and ``gap`` is the
    vertical gap of :mod:`.geometry` (the same formula, rolled in the plane of the axle)."""
    wheel, rail = side.wheel, side.rail
    n = max(2, int(math.ceil((wheel.y_max - wheel.y_min) / ds)) + 1)
    s = np.linspace(wheel.y_min, wheel.y_max, n)
    F, F1, _ = wheel.eval(s)
    r = side.r0 + F
    sin_t = -F1 * math.tan(yaw)
    if np.any(np.abs(sin_t) >= 0.5):  # CONTACT clips |x| at r_nom / 2; never reached on S1002
        raise GeometryError("contact locus: the yaw angle is too large for the wheel's flank")
    cos_t = np.sqrt(1.0 - sin_t * sin_t)
    q = np.stack([r * sin_t, side.b_w + s, -r * cos_t])  # wheel point, axle frame
    p = wheelset_rotation(roll, yaw) @ q
    X, Y, Z = p[0], y + p[1], z_axle + p[2]
    if np.any(np.diff(Y) <= 0.0):
        raise GeometryError("contact locus: the wheel profile folds back in the lateral direction")
    D, D1, _ = rail.eval(Y - side.y_r)
    zr = side.z_r - D
    return Locus(s, X, Y, Z, zr, Z - zr, np.arctan(-D1), z_axle)


@dataclass(frozen=True)
class Patch:
    """One contact patch: CONTACT's contact reference location and what it is made of.

    ``x, y, z``: the reference point in the side frame (on the rail surface) [m];
    ``gamma``: weighted contact angle, + toward the track centre [rad];
    ``xw, sw, zw``: the reference point in the wheel frame: longitudinal, lateral (the wheel
    profile coordinate, S of S1002) and vertical, down from the profile origin (CONTACT's
    XCP(W), YCP(W), ZCP(W) of a right wheel): r_nom + zw is the point's depth below the axle in
    the wheel's frame, a radius offset like the profile's F [m];
    ``weight``: integral of pen^(5/2) dy [m^3.5]; ``y_start, y_end``: the lateral extent of the
    interpenetration; ``pen_max``: the largest vertical interpenetration [m];
    ``regions``: how many interpenetration regions were combined into this patch."""

    x: float
    y: float
    z: float
    gamma: float
    xw: float
    sw: float
    zw: float
    weight: float
    y_start: float
    y_end: float
    pen_max: float
    regions: int


@dataclass(frozen=True)
class Location:
    """The patches of one wheel, field side first (decreasing y), at a pose and approach.

    ``z_axle_touch``: the axle height above the rail-top plane at first touch (zero gap);
    ``z_axle = z_axle_touch - approach``; ``regions``: interpenetration regions found before
    combination."""

    patches: tuple[Patch, ...]
    z_axle_touch: float
    z_axle: float
    regions: int


@dataclass
class _Region:
    weight: float
    x: float
    y: float
    gamma: float
    y_start: float
    y_end: float
    z_start: float
    z_end: float
    pen_max: float
    count: int = 1

    def merge(self, o: _Region) -> None:
        t = self.weight + o.weight
        for k in ("x", "y", "gamma"):
            setattr(self, k, (getattr(self, k) * self.weight + getattr(o, k) * o.weight) / t)
        self.weight = t
        if o.y_start < self.y_start:
            self.y_start, self.z_start = o.y_start, o.z_start
        if o.y_end > self.y_end:
            self.y_end, self.z_end = o.y_end, o.z_end
        self.pen_max = max(self.pen_max, o.pen_max)
        self.count += o.count


def _regions(loc: Locus, pen: np.ndarray) -> list[_Region]:
    """Step 3-4: the runs with pen > 0 and their weighted centres (midpoint rule in y)."""
    inside = pen > 0.0
    if inside[0] or inside[-1]:
        raise GeometryError("the interpenetration reaches the end of the wheel profile")
    dy = np.gradient(loc.y)
    w = np.where(inside, np.maximum(pen, 0.0) ** GAP_WEIGHT_EXPONENT * dy, 0.0)
    edges = np.flatnonzero(np.diff(inside.astype(np.int8)))
    out = []
    for a, b in zip(edges[::2] + 1, edges[1::2] + 1):
        sl = slice(a, b)
        tot = float(w[sl].sum())
        out.append(_Region(
            tot, float(np.dot(w[sl], loc.x[sl]) / tot), float(np.dot(w[sl], loc.y[sl]) / tot),
            float(np.dot(w[sl], loc.gamma[sl]) / tot), float(loc.y[a]), float(loc.y[b - 1]),
            float(loc.zr[a]), float(loc.zr[b - 1]), float(pen[sl].max())))
    return out


def _combine(regions: list[_Region], d_sep: float, a_sep: float) -> list[_Region]:
    """Step 5: from the field side inward, merge neighbours closer than ``d_sep`` whose angles
    differ by at most ``a_sep``."""
    regs = sorted(regions, key=lambda g: -g.y)
    i = 0
    while i < len(regs) - 1:
        a, b = regs[i], regs[i + 1]
        dist = math.hypot(a.y_start - b.y_end, a.z_start - b.z_end)
        if dist > d_sep or abs(a.gamma - b.gamma) > a_sep:
            i += 1
            continue
        a.merge(b)
        del regs[i + 1]
    return regs


def locate_contact(side: Side, y: float, roll: float, yaw: float, approach: float, *,
                   d_sep: float = 8e-3, a_sep: float = math.pi / 2, ds: float = 1e-5) -> Location:
    """CONTACT's contact reference location(s) of one wheel at the pose (``y``, ``roll``,
    ``yaw``) lowered by the vertical ``approach`` [m] below first touch.

    ``d_sep``, ``a_sep``: the patch separation thresholds D_SEP and A_SEP (defaults: the
    Manchester-benchmark input, 8 mm and 90 deg); ``ds``: sampling step along the wheel profile.
    The y-position and weights follow CONTACT; the approach is an input (it is what the elastic
    solution for the load gives, see the module docstring)."""
    if approach <= 0.0:
        raise ValueError("the approach must be positive (there is no interpenetration otherwise)")
    loc = contact_locus(side, y, roll, yaw, 0.0, ds)
    z_touch = -float(loc.gap.min())  # raising the axle from 0 to here closes the gap
    z_axle = z_touch - approach
    regions = _regions(loc, -(loc.gap + z_axle))
    n_regions = len(regions)
    R = wheelset_rotation(roll, yaw)
    centre = np.array([0.0, y, z_axle])
    patches = []
    for g in _combine(regions, d_sep, a_sep):
        D = float(side.rail.eval(g.y - side.y_r)[0])
        p = np.array([g.x, g.y, side.z_r - D])
        v = R.T @ (p - centre)
        patches.append(Patch(
            x=float(p[0]), y=float(p[1]), z=float(p[2]), gamma=g.gamma,
            xw=float(v[0]), sw=float(v[1] - side.b_w), zw=float(-v[2] - side.r0),
            weight=g.weight, y_start=g.y_start, y_end=g.y_end, pen_max=g.pen_max, regions=g.count))
    return Location(tuple(patches), z_touch, z_axle, n_regions)
