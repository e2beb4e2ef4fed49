"""One wheel or rail profile: checked points and a smooth, slope-continuous curve z(y).

Profile frame (the same for wheels and rails, and for the SIMPACK/GENSYS files after their own
processing flags): ``y`` lateral, positive toward the **field side** (away from the track
centre), ``z`` positive **down**, both in metres. A wheel's ``z`` is its radius offset F: the
radius at ``y`` is r_nom + z(y), with ``y = 0`` at the tape circle (S1002: S = y, F = z,
PROFILES.md sec. 1). A rail's ``z`` is the depth below its top. The flange and the gauge face are
at negative ``y``. The same profile serves the left and the right side (mirrored by the
preprocessor).

The curve is a C2 cubic spline through the points (or, on request, a smoothing spline), so the
value, slope and curvature are continuous. Outside the usable range it continues as a straight
line with the end slope (the steep ends are trimmed where |dz/dy| > tan 80 deg: no wheel/rail
contact is possible there, and a graph z(y) cannot carry a vertical flank).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline, make_smoothing_spline

from mbsrail.errors import InputError

MIN_POINTS = 20          # fewer points cannot carry a curvature
MAX_MEDIAN_SPACING = 1.0e-3  # [m] median point spacing above which a profile is too coarse
GAP_FACTOR = 20.0        # a spacing this many medians (and > 3 mm) wide is a gap
MIN_GAP = 3.0e-3         # [m]
SPIKE_ANGLE = math.radians(45.0)  # turning angle between neighbouring segments
MAX_SLOPE = math.tan(math.radians(80.0))
RAIL_HEAD_DEPTH = 0.030  # [m] rails are kept down to this depth below their top (the head)
RAIL_GAUGE_SIDE_DEPTH = 0.015  # [m] single-valued at least this far down: below the gauge point
RAIL_FIELD_SIDE_DEPTH = 0.005  # [m]


class ProfileError(InputError):
    """A wheel or rail profile is missing, malformed or unusable; the message names it."""


@dataclass(frozen=True, eq=False)
class Profile:
    """A checked profile. ``y``, ``z``: the usable points [m] (strictly increasing ``y``);
    ``y_raw``, ``z_raw``: every point kept (for plots and the gauge point of a rail)."""

    name: str
    kind: str  # "wheel" | "rail"
    y: np.ndarray
    z: np.ndarray
    y_raw: np.ndarray
    z_raw: np.ndarray
    x: np.ndarray = field(repr=False)   # spline breakpoints
    c: np.ndarray = field(repr=False)   # spline coefficients (4, n), scipy PPoly layout

    @property
    def y_min(self) -> float:
        return float(self.x[0])

    @property
    def y_max(self) -> float:
        return float(self.x[-1])

    def eval(self, y):
        """Value, slope and second derivative at ``y`` (array or scalar), linear beyond the ends."""
        return ppoly_eval(self.x, self.c, y)

    def __call__(self, y):
        return self.eval(y)[0]

    def slope(self, y):
        return self.eval(y)[1]

    def curvature(self, y):
        """Signed curvature z''/(1+z'^2)^1.5 [1/m] of the curve in the (y, z-down) frame."""
        _, d1, d2 = self.eval(y)
        return d2 / (1.0 + d1 * d1) ** 1.5

    def points_mm(self) -> np.ndarray:
        return np.column_stack([self.y_raw, self.z_raw]) * 1e3


def ppoly_eval(x: np.ndarray, c: np.ndarray, t):
    """Value, first and second derivative of a piecewise cubic (scipy PPoly layout), extended
    beyond [x0, xn] by its end tangent lines. Vectorised; much cheaper than PPoly.__call__ x3."""
    t = np.asarray(t, dtype=float)
    tc = np.clip(t, x[0], x[-1])
    i = np.clip(np.searchsorted(x, tc, side="right") - 1, 0, len(x) - 2)
    dt = tc - x[i]
    c0, c1, c2, c3 = c[0, i], c[1, i], c[2, i], c[3, i]
    v = ((c0 * dt + c1) * dt + c2) * dt + c3
    d1 = (3.0 * c0 * dt + 2.0 * c1) * dt + c2
    d2 = 6.0 * c0 * dt + 2.0 * c1
    out = t - tc  # nonzero only beyond the ends: continue on the tangent, no curvature
    if np.any(out != 0.0):
        v = v + d1 * out
        d2 = np.where(out != 0.0, 0.0, d2)
    return v, d1, d2


def _where(name: str, y: float) -> str:
    return f"{name}: at y = {y * 1e3:.3f} mm"


def make_profile(
    y, z, kind: str, name: str, smoothing: float | None = None, max_slope: float = MAX_SLOPE
) -> Profile:
    """Check points (profile frame, metres) and build the smooth curve.

    Raises :class:`ProfileError` naming ``name`` for a profile with too few or too widely spaced
    points, a gap, a spike, or one that is not single-valued in y. ``smoothing`` (optional) is
    the ``lam`` of :func:`scipy.interpolate.make_smoothing_spline` for noisy measured data.
    """
    if kind not in ("wheel", "rail"):
        raise ValueError(f"kind must be 'wheel' or 'rail', got {kind!r}")
    y = np.asarray(y, dtype=float).ravel()
    z = np.asarray(z, dtype=float).ravel()
    if y.shape != z.shape:
        raise ProfileError(f"{name}: y and z have different lengths ({y.size}, {z.size})")
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(z))):
        raise ProfileError(f"{name}: the profile has non-finite coordinates")
    if y.size >= 2 and y[0] > y[-1]:
        y, z = y[::-1].copy(), z[::-1].copy()
    # points closer than 1 um to the previous kept one carry nothing but rounding noise
    if y.size:
        keep = [0]
        for i in range(1, y.size):
            if math.hypot(y[i] - y[keep[-1]], z[i] - z[keep[-1]]) >= 1e-6:
                keep.append(i)
        y, z = y[keep], z[keep]
    if kind == "rail" and y.size:
        # the head only: the contiguous run around the top down to RAIL_HEAD_DEPTH (a full rail
        # section with its foot and the underside of the head is not a graph z(y))
        top = int(np.argmin(z))
        ok = z <= z[top] + RAIL_HEAD_DEPTH
        lo, hi = top, top
        while lo > 0 and ok[lo - 1]:
            lo -= 1
        while hi < y.size - 1 and ok[hi + 1]:
            hi += 1
        y, z = y[lo : hi + 1], z[lo : hi + 1]
        # a rail may turn back below the head (an undercut, or a flank made vertical by the
        # inclination): keep the single-valued run around the top, if it reaches below the gauge point
        top = int(np.argmin(z))
        lo, hi = top, top
        while lo > 0 and y[lo - 1] < y[lo]:
            lo -= 1
        while hi < y.size - 1 and y[hi + 1] > y[hi]:
            hi += 1
        for end, need in ((lo, RAIL_GAUGE_SIDE_DEPTH), (hi, RAIL_FIELD_SIDE_DEPTH)):
            if z[end] < z[top] + need and end not in (0, y.size - 1):
                raise ProfileError(
                    f"{_where(name, y[end])} the profile turns back {(z[end] - z[top]) * 1e3:.1f} mm below the "
                    f"top of the rail (y must increase monotonically along the head to "
                    f"{need * 1e3:.0f} mm below the top): it is not single-valued"
                )
        y, z = y[lo : hi + 1], z[lo : hi + 1]
    if y.size < MIN_POINTS:
        raise ProfileError(f"{name}: too coarse: {y.size} points, at least {MIN_POINTS} are needed")
    dy = np.diff(y)
    bad = np.flatnonzero(dy <= 0.0)
    if bad.size:
        raise ProfileError(
            f"{_where(name, y[bad[0]])} the profile turns back (y must increase monotonically "
            f"along the profile): it is not single-valued"
        )
    ds = np.hypot(dy, np.diff(z))
    med = float(np.median(ds))
    if med > MAX_MEDIAN_SPACING:
        raise ProfileError(
            f"{name}: too coarse: median point spacing {med * 1e3:.2f} mm "
            f"(at most {MAX_MEDIAN_SPACING * 1e3:.1f} mm)"
        )
    gaps = np.flatnonzero(ds > max(MIN_GAP, GAP_FACTOR * med))
    if gaps.size:
        i = gaps[0]
        raise ProfileError(
            f"{_where(name, y[i])} a gap of {ds[i] * 1e3:.2f} mm between points "
            f"(median spacing {med * 1e3:.3f} mm)"
        )
    ang = np.arctan2(np.diff(z), dy)
    turn = np.abs(np.diff(ang))
    spikes = np.flatnonzero(turn > SPIKE_ANGLE)
    if spikes.size:
        i = spikes[0] + 1
        raise ProfileError(
            f"{_where(name, y[i])} a spike: the profile turns by {math.degrees(turn[i - 1]):.0f} deg "
            f"between neighbouring points (at most {math.degrees(SPIKE_ANGLE):.0f})"
        )
    y_raw, z_raw = y.copy(), z.copy()
    # usable part: the longest run where a graph z(y) is well conditioned
    steep_seg = np.abs(np.diff(z) / dy) > max_slope
    flat_pt = np.ones(y.size, bool)
    flat_pt[1:] &= ~steep_seg
    flat_pt[:-1] &= ~steep_seg
    runs = np.flatnonzero(np.diff(np.concatenate([[0], flat_pt.astype(int), [0]])))
    starts, ends = runs[::2], runs[1::2]
    k = int(np.argmax(ends - starts))
    y, z = y[starts[k] : ends[k]], z[starts[k] : ends[k]]
    if y.size < MIN_POINTS:
        raise ProfileError(f"{name}: fewer than {MIN_POINTS} points where the profile is not steeper than 80 deg")
    if smoothing is None:
        spl = CubicSpline(y, z, bc_type="not-a-knot")
        x, c = spl.x, spl.c
    else:
        b = make_smoothing_spline(y, z, lam=smoothing)
        pp = _bspline_to_ppoly(b, y)
        x, c = pp
    return Profile(name, kind, y, z, y_raw, z_raw, np.ascontiguousarray(x), np.ascontiguousarray(c))


def _bspline_to_ppoly(b, y):
    from scipy.interpolate import PPoly  # lazy: scipy.interpolate 1.3 s at import (tools/import_costs.py)

    pp = PPoly.from_spline(b)
    # keep the pieces inside the data range
    m = (pp.x[:-1] >= y[0] - 1e-15) & (pp.x[1:] <= y[-1] + 1e-15) & (np.diff(pp.x) > 0)
    idx = np.flatnonzero(m)
    x = np.concatenate([pp.x[idx], [pp.x[idx[-1] + 1]]])
    return x, pp.c[:, idx]


def incline(profile: Profile, slope: float, name: str | None = None) -> Profile:
    """The rail ``profile`` inclined toward the track centre by ``slope`` (1/40 = 0.025):
    its top tilts to the gauge side, the surface rises toward the field side (PROFILES.md sec. 2;
    CONTACT's ``CANT`` > 0). Rotation about the profile origin; placement is done later from the
    gauge point, so the centre of rotation does not matter."""
    if profile.kind != "rail":
        raise ValueError("only rails are inclined")
    if slope == 0.0:
        return profile
    d = math.atan(slope)
    cs, sn = math.cos(d), math.sin(d)
    # z is down: rotating the up-axis toward -y is y' = y cos + z sin, z' = -y sin + z cos
    y1 = profile.y_raw * cs + profile.z_raw * sn
    z1 = -profile.y_raw * sn + profile.z_raw * cs
    return make_profile(y1, z1, "rail", name or f"{profile.name} inclined 1:{1 / slope:g}")


def rail_top_and_gauge_point(profile: Profile, gauge_height: float = 0.014) -> tuple[float, float]:
    """(z of the top, y of the gauge point) of a rail: the gauge point is the point of the gauge
    face ``gauge_height`` below the top, found on the raw points (the gauge face is near vertical
    there, beyond the usable part of the curve)."""
    zt = float(np.min(profile.z_raw))
    zg = zt + gauge_height
    y, z = profile.y_raw, profile.z_raw
    top = int(np.argmin(z))
    i = top
    while i > 0 and z[i - 1] < zg:
        i -= 1
    if i == 0:
        raise ProfileError(
            f"{profile.name}: the rail profile does not reach {gauge_height * 1e3:.0f} mm below its top "
            "on the gauge side, so its gauge point is undefined"
        )
    # linear between the two raw points that straddle the gauge height
    t = (zg - z[i - 1]) / (z[i] - z[i - 1])
    return zt, float(y[i - 1] + t * (y[i] - y[i - 1]))
