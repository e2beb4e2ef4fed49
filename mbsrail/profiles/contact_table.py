"""Contact-geometry preprocessor: the rigid wheelset on two rails, as a table over its lateral
displacement y (issue 13, item 2).

Model. The wheelset (no yaw) is shifted laterally by ``y`` relative to the track, rolls by
``phi`` and sits at height ``z``; both wheels touch their rails (the vertical constraint):
for each side the smallest vertical distance between the rolled wheel profile and the rail is
zero, and nowhere do they overlap. With no yaw the contact is a plane problem in the cross
section through the axle. ``phi`` is solved by Newton's method (the difference of the two
wheels' gaps is monotonic in ``phi``), the contact point on each side by Newton's method on the
gap's stationarity (parallel tangents = aligned normals), started from the previous ``y`` and
checked against the whole profile; where another part of the wheel would overlap the rail, the
contact jumps there. Jumps are located by bisection to 1e-10 m and the table gets a row on
each side of every jump.

Frames (SI units). Track: ``Y`` toward the left rail (the seed's wheel 1, +y), ``Z`` up,
origin on the track centre line in the plane of the rail tops. Placement (PROFILES.md sec. 1-2):
the gauge (between the gauge points, ``gauge_height`` = 14 mm below the top of each inclined
rail) and the flange-back distance (between the wheels' innermost points, their flange backs),
the nominal radius at each wheel's y = 0. Profiles are those of :mod:`.core`.

Columns of the table (one row per ``y``, sorted; ``X`` is ``L`` or ``R``):

====================  ========================================================================
``y``                 wheelset lateral displacement relative to the track, + toward L [m]
``phi``               wheelset roll, + lifts the left wheel [rad]
``z``                 axle height above the plane of the rail tops [m]; ``dz`` = z - z(y=0)
``dr``                rolling-radius difference r_L - r_R [m]
``r_X``               rolling radius at the contact point [m]
``gamma_X``           contact angle in the track frame, + when the contact normal leans toward
                      the track centre (a coned tread on an inclined rail) [rad]
``gammaw_X``          the same in the wheelset frame: atan(-dF/dy) of the wheel [rad]
                      (gamma_L = gammaw_L + phi, gamma_R = gammaw_R - phi)
``sw_X``              contact point on the wheel profile: its y coordinate [m]
``ur_X``, ``zr_X``    contact point on the rail profile, in the rail's own (not inclined) frame [m]
``Yc_X``, ``Zc_X``    contact point in the track frame [m]
``kw_X``, ``kr_X``    transverse curvature of wheel and rail at the contact, + convex [1/m]
                      (a concave tread is negative); Hertz B = (kw + kr)/2
``kwx_X``             the wheel's curvature in the rolling direction, cos(gammaw)/r [1/m];
                      Hertz A = kwx/2 (straight rail)
``n_X``               contact points on that wheel: 2 when the best second candidate (tread or
                      flange) is within ``two_point_gap`` of the rail
``gap2_X`` ...        that second candidate: gap [m] and ``r2_X``, ``gamma2_X``, ``sw2_X``,
                      ``ur2_X``, ``Yc2_X``, ``Zc2_X``, ``kw2_X``, ``kr2_X`` (NaN where none)
``rise2_X``           the hump of the gap between the contact and that candidate, above the
                      candidate's gap [m]: 0 where the two dips merge into one band
``res_X``             residual at the contact: vertical gap between wheel and rail points [m]
``resn_X``            residual of the normals: difference of the two tangent slopes [-]
``jump``              True on the two rows that bracket a contact jump
====================  ========================================================================

An engine interpolates every column linearly in ``y`` (``np.interp`` on the sorted ``y``; the
two rows at a jump are 1e-10 m apart, so the jump stays sharp). The table's Parquet metadata
holds the hash of its inputs and the inputs themselves.
"""
from __future__ import annotations

import bisect
import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from mbsrail.core.shared_files import replace_shared
from mbsrail.profiles.core import Profile, ProfileError, incline, rail_top_and_gauge_point
from mbsrail.profiles.readers import read_profile
from mbsrail.profiles.standard import standard_rail, standard_wheel

TABLE_VERSION = 2  # bump when the columns or the method change: old cache entries are then unused
FAST = 5e-4  # [m] a contact point moving more than this in one step of y is examined for a jump


def default_cache() -> Path:
    """Where the contact-geometry tables are cached: $MBSRAIL_CACHE/geometry, else ~/.cache/mbsrail/geometry."""
    root = os.environ.get("MBSRAIL_CACHE")
    return (Path(root) if root else Path.home() / ".cache" / "mbsrail") / "geometry"


class _Curve:
    """Scalar evaluation of a Profile's piecewise cubic in pure Python (value, d1, d2), ~20x
    cheaper than numpy for one point; tangent lines beyond the ends, as Profile.eval."""

    def __init__(self, p: Profile):
        self.x = p.x.tolist()
        self.c = list(zip(*(row.tolist() for row in p.c)))
        self.x0, self.x1 = self.x[0], self.x[-1]
        self.n = len(self.x) - 2

    def ev(self, t: float) -> tuple[float, float, float]:
        tc = min(max(t, self.x0), self.x1)
        i = min(max(bisect.bisect_right(self.x, tc) - 1, 0), self.n)
        dt = tc - self.x[i]
        c0, c1, c2, c3 = self.c[i]
        v = ((c0 * dt + c1) * dt + c2) * dt + c3
        d1 = (3.0 * c0 * dt + 2.0 * c1) * dt + c2
        if t != tc:
            return v + d1 * (t - tc), d1, 0.0
        return v, d1, 6.0 * c0 * dt + 2.0 * c1


@dataclass(frozen=True, eq=False)
class Side:
    """One wheel on its rail, placed, in the side frame (Y outward from the track centre, Z up).

    Wheel point in the wheelset frame: (b_w + s, -(r0 + F(s))). Rail surface: Z = z_r - D(Y - y_r)
    with D the (inclined) rail profile. ``cant`` [rad] turns rail coordinates back to the rail's
    own frame."""

    wheel: Profile
    rail: Profile
    b_w: float
    y_r: float
    z_r: float
    r0: float
    cant: float = 0.0
    if TYPE_CHECKING:  # for mypy only: set by __post_init__ (no fields at run time)
        _w: _Curve = field(init=False)
        _r: _Curve = field(init=False)
        _sgrid: np.ndarray = field(init=False)
        _Fgrid: np.ndarray = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "_w", _Curve(self.wheel))
        object.__setattr__(self, "_r", _Curve(self.rail))
        object.__setattr__(self, "_sgrid", self.wheel.y.copy())
        object.__setattr__(self, "_Fgrid", self.wheel.z.copy())


@dataclass(frozen=True, eq=False)
class Setup:
    """The inputs of a table: profiles (rails not yet inclined), track and wheelset [SI]."""

    wheel_L: Profile
    wheel_R: Profile
    rail_L: Profile
    rail_R: Profile
    inclination: float = 1.0 / 40.0
    gauge: float = 1.435
    flangeback: float = 1.360
    r0: float = 0.460
    gauge_height: float = 0.014

    def __post_init__(self) -> None:
        # the flanges sit between the flange backs and the gauge faces: a flange-back distance at
        # or beyond the gauge leaves them no room (the table would be built on a wheelset that
        # cannot stand on the track)
        if not self.flangeback < self.gauge:
            raise ProfileError(f"vehicle.flangeback = {self.flangeback:g} m is not less than track.gauge = "
                               f"{self.gauge:g} m: the wheelset's flanges do not fit between the rails; "
                               f"a flange-back distance is about 75 mm less than the gauge (1.360 m on 1.435 m)")

    def digest(self) -> dict:
        def prof(p: Profile) -> dict:
            # the points and the curve through them (a smoothing changes the curve, not the points)
            h = hashlib.sha256()
            for a in (p.y_raw, p.z_raw, p.x, p.c):
                h.update(np.ascontiguousarray(a).tobytes())
            return {"name": p.name, "points_sha256": h.hexdigest()}

        return {
            "table_version": TABLE_VERSION,
            "wheel_L": prof(self.wheel_L), "wheel_R": prof(self.wheel_R),
            "rail_L": prof(self.rail_L), "rail_R": prof(self.rail_R),
            "inclination": self.inclination, "gauge": self.gauge, "flangeback": self.flangeback,
            "r0": self.r0, "gauge_height": self.gauge_height,
        }


def place(setup: Setup) -> tuple[Side, Side]:
    """Incline the rails and place rails and wheels from gauge, flange-back distance and radius."""
    sides = []
    for wheel, rail in ((setup.wheel_L, setup.rail_L), (setup.wheel_R, setup.rail_R)):
        rail_c = incline(rail, setup.inclination)
        zt, yg = rail_top_and_gauge_point(rail_c, setup.gauge_height)
        s_fb = float(np.min(wheel.y_raw))  # the flange back: the wheel's innermost point
        sides.append(Side(wheel, rail_c, setup.flangeback / 2 - s_fb, setup.gauge / 2 - yg, zt,
                          setup.r0, math.atan(setup.inclination)))
    return sides[0], sides[1]


# --------------------------------------------------------------------------------------------
# one side: gap between the rolled wheel and the rail


def _gap(side: Side, ys: float, ph: float, s: float):
    """Gap g(s) (z_c = 0), dg/ds, d2g/ds2 and the partial dg/dphi at wheel point s."""
    F, F1, F2 = side._w.ev(s)
    cp, sp = math.cos(ph), math.sin(ph)
    A, B = side.b_w + s, side.r0 + F
    Y = ys + cp * A + sp * B
    D, D1, D2 = side._r.ev(Y - side.y_r)
    Yp = cp + sp * F1
    g = sp * A - cp * B - side.z_r + D
    g1 = sp - cp * F1 + D1 * Yp
    g2 = -cp * F2 + D2 * Yp * Yp + D1 * sp * F2
    gphi = cp * A + sp * B + D1 * (-sp * A + cp * B)
    return g, g1, g2, gphi


def _gap_grid(side: Side, ys: float, ph: float) -> np.ndarray:
    cp, sp = math.cos(ph), math.sin(ph)
    A = side.b_w + side._sgrid
    B = side.r0 + side._Fgrid
    Y = ys + cp * A + sp * B
    D = side.rail.eval(Y - side.y_r)[0]
    return sp * A - cp * B - side.z_r + D


def _min_s(side: Side, ys: float, ph: float, s: float) -> tuple[float, float, float]:
    """Newton on dg/ds = 0 from s: (s*, g(s*), dg/dphi)."""
    lo, hi = side.wheel.y_min, side.wheel.y_max
    for _ in range(30):
        g, g1, g2, gphi = _gap(side, ys, ph, s)
        if g2 <= 0.0:  # not a minimum here: step downhill a little
            step = math.copysign(1e-4, g1)
        else:
            step = g1 / g2
            step = max(-2e-3, min(2e-3, step))
        s_new = min(max(s - step, lo - 1e-3), hi + 1e-3)
        if abs(s_new - s) < 1e-14:
            s = s_new
            break
        s = s_new
    g, g1, g2, gphi = _gap(side, ys, ph, s)
    return s, g, gphi


@dataclass
class _Sol:
    y: float
    phi: float
    zc: float
    sL: float
    sR: float


class GeometryError(ProfileError):
    """The wheels do not run on the rails (no solution, or contact beyond a profile's end)."""


def _solve(L: Side, R: Side, y: float, phi: float, sL: float, sR: float) -> _Sol:
    """The wheelset at displacement y, from a start (phi, sL, sR); global overlap checked."""
    for _attempt in range(8):
        for _ in range(50):
            sL, gL, dL = _min_s(L, y, phi, sL)
            sR, gR, dR = _min_s(R, -y, -phi, sR)
            h, dh = gL - gR, dL + dR
            step = h / dh
            step = max(-0.02, min(0.02, step))
            phi -= step
            if abs(step) < 1e-15:
                break
        sL, gL, _ = _min_s(L, y, phi, sL)
        sR, gR, _ = _min_s(R, -y, -phi, sR)
        zc = -0.5 * (gL + gR)
        changed = False
        for side, ys, ph, which in ((L, y, phi, "L"), (R, -y, -phi, "R")):
            gg = _gap_grid(side, ys, ph) + zc
            j = int(np.argmin(gg))
            if gg[j] < -1e-10:
                if which == "L":
                    sL = float(side._sgrid[j])
                else:
                    sR = float(side._sgrid[j])
                changed = True
        if not changed:
            return _Sol(y, phi, zc, sL, sR)
    raise GeometryError(f"no contact solution found at y = {y * 1e3:.3f} mm")


def _start(L: Side, R: Side, y: float) -> _Sol:
    """A first solution without a start: grid minima at phi = 0."""
    sL = float(L._sgrid[int(np.argmin(_gap_grid(L, y, 0.0)))])
    sR = float(R._sgrid[int(np.argmin(_gap_grid(R, -y, 0.0)))])
    return _solve(L, R, y, 0.0, sL, sR)


# --------------------------------------------------------------------------------------------
# the table


def _point(side: Side, ys: float, ph: float, zc: float, s: float) -> dict:
    F, F1, F2 = side._w.ev(s)
    cp, sp = math.cos(ph), math.sin(ph)
    A, B = side.b_w + s, side.r0 + F
    Y = ys + cp * A + sp * B
    Zw = zc + sp * A - cp * B
    u = Y - side.y_r
    D, D1, D2 = side._r.ev(u)
    Zr = side.z_r - D
    # tangent slopes in the side frame: wheel (dZ/dY along s), rail -D'
    Yp, Zp = cp + sp * F1, sp - cp * F1
    slope_w = Zp / Yp
    r = side.r0 + F
    gw = math.atan(-F1)
    cc, sc = math.cos(side.cant), math.sin(side.cant)
    return {
        "r": r, "gamma": math.atan(-D1), "gammaw": gw, "sw": s,
        "ur": u * cc - D * sc, "zr": u * sc + D * cc,
        "Y": Y, "Z": Zr,
        "kw": -F2 / (1.0 + F1 * F1) ** 1.5, "kr": D2 / (1.0 + D1 * D1) ** 1.5,
        "kwx": math.cos(gw) / r,
        "res": Zw - Zr, "resn": slope_w - (-D1),
    }


def _second(side: Side, ys: float, ph: float, zc: float, s1: float) -> tuple[float, dict | None, float]:
    """The best other candidate contact on this wheel: a local minimum of the gap at least 2 mm
    from the contact and separated from it by a rise of the gap (tread vs flange). Returns its
    gap, its point and that rise: the hump of the gap between the two, above the candidate's gap
    (it shrinks to 0 where the two dips merge into one band; the kernel fades the candidate out
    as it does, :data:`mbsrail.physics.profile_contact.RISE_FULL`)."""
    gg = _gap_grid(side, ys, ph) + zc
    sg = side._sgrid
    i1 = int(np.searchsorted(sg, s1))
    loc = np.flatnonzero((gg[1:-1] <= gg[:-2]) & (gg[1:-1] <= gg[2:])) + 1
    best, best_g, best_hump = None, math.inf, math.nan
    for j in loc:
        if abs(sg[j] - s1) < 2e-3 or gg[j] >= best_g:
            continue
        a, b = sorted((i1, int(j)))
        hump = float(np.max(gg[a : b + 1]))
        if hump <= gg[j]:
            continue
        best, best_g, best_hump = j, gg[j], hump
    if best is None:
        return math.nan, None, math.nan
    s2, g, _ = _min_s(side, ys, ph, float(sg[best]))
    if abs(s2 - s1) < 1e-3:
        s2, g = float(sg[best]), float(best_g - zc)
    return g + zc, _point(side, ys, ph, zc, s2), max(best_hump - (g + zc), 0.0)


def _row(L: Side, R: Side, sol: _Sol, two_point_gap: float) -> dict:
    row = {"y": sol.y, "phi": sol.phi, "z": sol.zc}
    pts = {}
    for side, ys, ph, s, X, sign in ((L, sol.y, sol.phi, sol.sL, "L", 1.0), (R, -sol.y, -sol.phi, sol.sR, "R", -1.0)):
        p = _point(side, ys, ph, sol.zc, s)
        pts[X] = p
        for k in ("r", "gamma", "gammaw", "sw", "ur", "zr", "kw", "kr", "kwx", "res", "resn"):
            row[f"{k}_{X}"] = p[k]
        row[f"Yc_{X}"] = sign * p["Y"]
        row[f"Zc_{X}"] = p["Z"]
        g2, p2, rise = _second(side, ys, ph, sol.zc, s)
        row[f"gap2_{X}"] = g2
        row[f"rise2_{X}"] = rise
        for k in ("r", "gamma", "sw", "ur", "kw", "kr"):
            row[f"{k}2_{X}"] = p2[k] if p2 else math.nan
        row[f"Yc2_{X}"] = sign * p2["Y"] if p2 else math.nan
        row[f"Zc2_{X}"] = p2["Z"] if p2 else math.nan
        row[f"n_{X}"] = 2 if (p2 is not None and g2 <= two_point_gap) else 1
    row["dr"] = row["r_L"] - row["r_R"]
    return row


def _check_edges(L: Side, R: Side, sol: _Sol, gauge: float | None, flangeback: float | None) -> None:
    for side, s, ys, ph, X in ((L, sol.sL, sol.y, sol.phi, "left"), (R, sol.sR, -sol.y, -sol.phi, "right")):
        cp, sp = math.cos(ph), math.sin(ph)
        F = side._w.ev(s)[0]
        u = ys + cp * (side.b_w + s) + sp * (side.r0 + F) - side.y_r
        tol = 1e-9
        off_w = s <= side.wheel.y_min + tol or s >= side.wheel.y_max - tol
        off_r = u <= side.rail.y_min + tol or u >= side.rail.y_max - tol
        if off_w or off_r:
            where = "wheel" if off_w else "rail"
            setup = ""
            if gauge is not None:
                setup = f" at track.gauge = {gauge:g} m and vehicle.flangeback = {flangeback:g} m"
            raise GeometryError(
                f"at y = {sol.y * 1e3:.2f} mm the {X} wheel would touch its rail at the end of the "
                f"{where} profile ({side.wheel.name if off_w else side.rail.name}): the wheels do not run "
                f"on the rails{setup}"
            )


def contact_table(
    L: Side, R: Side, y_max: float = 0.012, dy: float = 5e-5, two_point_gap: float = 1e-5,
    gauge: float | None = None, flangeback: float | None = None,
) -> pd.DataFrame:
    """The table over y in [-y_max, y_max] in steps dy (a symmetric grid, k*dy), refined at jumps."""
    n = int(round(y_max / dy))
    grid_pos = [k * dy for k in range(n + 1)]
    rows: list[dict] = []
    sol0 = _start(L, R, 0.0)
    _check_edges(L, R, sol0, gauge, flangeback)
    out: dict[float, tuple[_Sol, bool]] = {0.0: (sol0, False)}
    for sign in (1.0, -1.0):
        prev = sol0
        for k in range(1, n + 1):
            y = sign * grid_pos[k]
            sol = _solve(L, R, y, prev.phi, prev.sL, prev.sR)
            _check_edges(L, R, sol, gauge, flangeback)
            if max(abs(sol.sL - prev.sL), abs(sol.sR - prev.sR)) > FAST:
                a, b = _bisect(L, R, prev, sol)
                if max(abs(a.sL - b.sL), abs(a.sR - b.sR)) > FAST / 10:  # a jump: rows on both sides
                    out[a.y] = (a, True)
                    out[b.y] = (b, True)
                    refine = [(a, -sign, d) for d in (2e-6, 1e-5, 2.5e-5)] + [(b, sign, d) for d in (2e-6, 1e-5, 2.5e-5)]
                else:  # a fast but continuous move: sample the step more finely
                    refine = [(prev, sign, dy * i / 10) for i in range(1, 10)]
                for base, sgn, d in refine:
                    yy = base.y + sgn * d
                    if (yy - prev.y) * (y - yy) > 0:
                        s2 = _solve(L, R, yy, base.phi, base.sL, base.sR)
                        out.setdefault(s2.y, (s2, False))
            out[y] = (sol, False)
            prev = sol
    ys = sorted(out)
    for y in ys:
        sol, jump = out[y]
        r = _row(L, R, sol, two_point_gap)
        r["jump"] = jump
        rows.append(r)
    df = pd.DataFrame(rows)
    i0 = int(np.argmin(np.abs(df["y"].to_numpy())))
    df.insert(3, "dz", df["z"] - df["z"].iloc[i0])
    return df


def _closer_to(m: _Sol, a: _Sol, b: _Sol) -> bool:
    """m's contact points are nearer a's than b's."""
    return abs(m.sL - a.sL) + abs(m.sR - a.sR) <= abs(m.sL - b.sL) + abs(m.sR - b.sR)


def _bisect(L: Side, R: Side, a: _Sol, b: _Sol) -> tuple[_Sol, _Sol]:
    """Shrink [a.y, b.y] around the fastest change of the contact points to 1e-10 m. At a jump,
    a ends on the old branch and b on the new one; for a continuous move they end together."""
    while abs(b.y - a.y) > 1e-10:
        ym = 0.5 * (a.y + b.y)
        m = _solve(L, R, ym, a.phi, a.sL, a.sR)
        if _closer_to(m, a, b):
            a = m
        else:
            b = m
    # b was found from a's branch or an earlier b; resolve it from b's own branch for accuracy
    return a, _solve(L, R, b.y, b.phi, b.sL, b.sR)


# --------------------------------------------------------------------------------------------
# cached tables


def input_hash(setup: Setup, **grid) -> str:
    d = setup.digest() | {"grid": grid}
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def geometry_table(
    setup: Setup, cache_dir: str | Path | None = None, y_max: float = 0.012, dy: float = 5e-5,
    two_point_gap: float = 1e-5,
) -> tuple[pd.DataFrame, dict]:
    """The contact-geometry table of ``setup`` and its info {hash, cached, seconds, path}.

    With ``cache_dir`` the table is read from, or written to, ``cache_dir/geometry-<hash>.parquet``
    (the hash covers the profiles' points, the placement and the grid)."""
    grid = {"y_max": y_max, "dy": dy, "two_point_gap": two_point_gap}
    h = input_hash(setup, **grid)
    path = Path(cache_dir) / f"geometry-{h[:20]}.parquet" if cache_dir is not None else None
    if path is not None and path.is_file():
        df = pd.read_parquet(path)
        if df.attrs.get("input_hash") == h:
            return df, {"hash": h, "cached": True, "seconds": 0.0, "path": str(path)}
    t0 = time.perf_counter()
    L, R = place(setup)
    df = contact_table(L, R, y_max=y_max, dy=dy, two_point_gap=two_point_gap,
                       gauge=setup.gauge, flangeback=setup.flangeback)
    seconds = time.perf_counter() - t0
    df.attrs["input_hash"] = h
    df.attrs["inputs"] = json.dumps(setup.digest() | {"grid": grid}, sort_keys=True)
    info = {"hash": h, "cached": False, "seconds": seconds, "path": str(path) if path else None}
    if path is not None:
        try:
            replace_shared(path, lambda tmp: df.to_parquet(tmp, index=False))
        except OSError as exc:  # the cache is a convenience: a table that cannot be kept is still used
            info["path"] = None
            info["cache_error"] = f"{path.parent}: {exc.strerror or exc}"
    return df, info


# --------------------------------------------------------------------------------------------
# from a scene


def setup_from_scene(scene) -> Setup:
    """The table inputs of a scene's ``contact.wheel/rail/inclination/nominal_radius``,
    ``track.gauge`` and ``vehicle.flangeback`` (one wheel and one rail profile, both sides)."""

    c = scene.contact
    wheel = standard_wheel(c.wheel) or read_profile(c.wheel, "wheel")
    rail = standard_rail(c.rail) or read_profile(c.rail, "rail")
    return Setup(wheel, wheel, rail, rail, inclination=c.inclination, gauge=scene.track.gauge,
                 flangeback=scene.vehicle.flangeback, r0=c.nominal_radius)
