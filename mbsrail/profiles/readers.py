"""Reading measured profiles: CSV (y, z) and SIMPACK-style ``.prw`` (wheel) / ``.prr`` (rail).

Both give millimetres (the ``.prw``/``.prr`` ``units.len.f`` factor is honoured) in the profile
frame of :mod:`.core` (y toward the field side, z down). CSV: two numeric columns y, z [mm],
separated by commas, semicolons or white space; lines starting with ``#`` and one header line
are skipped. SIMPACK files: ``header.begin ... type = 0|1 ... header.end`` (0 rail, 1 wheel),
then ``spline.begin`` with the processing flags and the points between ``point.begin`` and
``point.end`` (a third column, the weight, is ignored). The flags applied are ``shift.y``,
``shift.z``, ``bound.y/z.min/max`` (when min < max), ``mirror.y``, ``mirror.z``, ``inversion``
and ``units.len.f``; ``rotate`` other than 0 is refused (its sign convention is not documented
here). A wheel's offsets are shifted so that z(0) = 0: the nominal radius is at y = 0.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from mbsrail.profiles.core import Profile, ProfileError, make_profile

SUFFIXES = {".csv": None, ".txt": None, ".dat": None, ".prw": "wheel", ".prr": "rail"}


def read_profile(path: str | Path, kind: str, smoothing: float | None = None) -> Profile:
    """Read a wheel (``kind='wheel'``) or rail profile file; errors name the file."""
    p = Path(path)
    name = str(path)
    if not p.is_file():
        raise ProfileError(f"{name}: no such {kind} profile file")
    suffix = p.suffix.lower()
    if suffix not in SUFFIXES:
        raise ProfileError(f"{name}: unknown profile format '{suffix}'; accepted: {', '.join(SUFFIXES)}")
    try:
        text = p.read_text(errors="strict")
    except (OSError, UnicodeDecodeError) as exc:
        raise ProfileError(f"{name}: cannot read the profile file ({exc})") from None
    if suffix in (".prw", ".prr"):
        y, z, file_kind = _parse_simpack(text, name)
        if file_kind != kind:
            raise ProfileError(f"{name}: header type says {file_kind} profile, but a {kind} profile is expected here")
    else:
        y, z = _parse_csv(text, name)
    y, z = y * 1e-3, z * 1e-3
    if kind == "wheel":
        y, z = _zero_at_tape(y, z, name)
    return make_profile(y, z, kind, name, smoothing=smoothing)


def _zero_at_tape(y, z, name):
    order = np.argsort(y)
    ys, zs = y[order], z[order]
    if not (ys[0] < 0.0 < ys[-1]):
        raise ProfileError(
            f"{name}: a wheel profile must contain y = 0 (the tape circle, where the nominal radius is); "
            f"it spans {ys[0] * 1e3:.2f} .. {ys[-1] * 1e3:.2f} mm"
        )
    return y, z - np.interp(0.0, ys, zs)


_NUM_SPLIT = re.compile(r"[,;\s]+")


def _parse_csv(text: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    rows: list[tuple[float, float]] = []
    header_skipped = False
    for lineno, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = [q for q in _NUM_SPLIT.split(s) if q]
        try:
            vals = [float(q) for q in parts[:2]]
        except ValueError:
            if not rows and not header_skipped:
                header_skipped = True
                continue
            raise ProfileError(f"{name}: line {lineno}: expected two numbers y, z [mm], got {s[:60]!r}") from None
        if len(vals) < 2:
            raise ProfileError(f"{name}: line {lineno}: expected two numbers y, z [mm], got {s[:60]!r}")
        rows.append((vals[0], vals[1]))
    if not rows:
        raise ProfileError(f"{name}: no profile points (expected lines 'y, z' in mm)")
    a = np.array(rows)
    return a[:, 0], a[:, 1]


def _parse_simpack(text: str, name: str) -> tuple[np.ndarray, np.ndarray, str]:
    header: dict[str, str] = {}
    spline: dict[str, str] = {}
    pts: list[tuple[float, float]] = []
    block = None
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("!", 1)[0].strip()
        if not line:
            continue
        low = line.lower()
        if low in ("header.begin", "spline.begin", "point.begin"):
            block = low.split(".")[0]
            continue
        if low in ("header.end", "spline.end", "point.end"):
            block = "spline" if low == "point.end" else None
            continue
        if block == "point":
            parts = line.split()
            try:
                pt = (float(parts[0]), float(parts[1]))
            except (ValueError, IndexError):
                raise ProfileError(f"{name}: line {lineno}: expected a point 'y z [weight]', got {line[:60]!r}") from None
            if not all(np.isfinite(pt)):
                raise ProfileError(f"{name}: line {lineno}: a point must be finite numbers y z, got {line[:60]!r}")
            pts.append(pt)
        elif block in ("header", "spline"):
            if "=" not in line:
                raise ProfileError(f"{name}: line {lineno}: expected 'key = value' in the {block} block, got {line[:60]!r}")
            k, _, v = line.partition("=")
            (header if block == "header" else spline)[k.strip().lower()] = v.strip().strip("'\"")
    if "type" not in header:
        raise ProfileError(f"{name}: no 'type' in a header.begin ... header.end block (0 = rail, 1 = wheel)")
    try:
        kind = {0: "rail", 1: "wheel"}[int(float(header["type"]))]
    except (KeyError, ValueError, OverflowError):  # OverflowError: 'inf'
        raise ProfileError(f"{name}: header type must be 0 (rail) or 1 (wheel), got {header['type']!r}") from None
    if not pts:
        raise ProfileError(f"{name}: no points between point.begin and point.end")

    def num(key: str, default: float) -> float:
        try:
            v = float(spline.get(key, default))
        except ValueError:
            raise ProfileError(f"{name}: spline key '{key}' must be a number, got {spline[key]!r}") from None
        if not np.isfinite(v):
            raise ProfileError(f"{name}: spline key '{key}' must be a finite number, got {spline[key]!r}")
        return v

    a = np.array(pts)
    y, z = a[:, 0] + num("shift.y", 0.0), a[:, 1] + num("shift.z", 0.0)
    if num("rotate", 0.0) != 0.0:
        raise ProfileError(f"{name}: 'rotate' other than 0 is not supported; rotate the points, or use contact.inclination")
    keep = np.ones(y.size, bool)  # both bounds on the shifted points, applied together
    for ax, coord in (("y", y), ("z", z)):
        lo, hi = num(f"bound.{ax}.min", 1.0), num(f"bound.{ax}.max", 0.0)
        if lo < hi:
            keep &= (coord >= lo) & (coord <= hi)
    y, z = y[keep], z[keep]
    if y.size == 0:
        raise ProfileError(f"{name}: no point is left inside bound.y/bound.z; widen the bounds or remove them")
    if num("mirror.y", 0.0) == 1.0:
        y = -y
    if num("mirror.z", 0.0) == 1.0:
        z = -z
    if num("inversion", 0.0) == 1.0:
        y, z = y[::-1], z[::-1]
    f = num("units.len.f", 1000.0)
    if f <= 0:
        raise ProfileError(f"{name}: units.len.f must be positive, got {f}")
    scale = 1000.0 / f  # to mm
    return y * scale, z * scale, kind
