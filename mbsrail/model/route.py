"""The scene's ``track.route`` (sections or a CSV file) as a :class:`mbsrail.physics.route.Route`,
with errors naming the key; the sections' names and extents for the outputs."""
from __future__ import annotations

import warnings

import numpy as np

from mbsrail.physics import route as rt
from mbsrail.scene.schema import MAX_CANT, MIN_RADIUS, Scene, SceneError
from mbsrail.scene.yamlio import clip

JUMP_TOL = 1e-12  # 1/m and m: what counts as continuous between two sections


def _section_ends(sections) -> list[tuple[float, float, float, float]]:
    """(kappa0, kappa1, h0, h1) of each section: straights 0, curves their own values, transitions
    from the previous section's end to the next one's start (0 before the first, after the last)."""
    fixed: list[tuple[float, float] | None] = []
    for sec in sections:
        if sec.type == "straight":
            fixed.append((0.0, 0.0))
        elif sec.type == "curve":
            sign = 1.0 if sec.direction == "left" else -1.0
            fixed.append((sign / sec.radius, sign * sec.cant))
        else:
            fixed.append(None)
    ends = []
    for i, f in enumerate(fixed):
        if f is not None:
            ends.append((f[0], f[0], f[1], f[1]))
            continue
        prev = fixed[i - 1] if i > 0 else (0.0, 0.0)
        nxt = fixed[i + 1] if i + 1 < len(fixed) else (0.0, 0.0)
        if prev is None or nxt is None:
            raise SceneError(f"track.route.sections[{i if prev is None else i + 1}]: two transitions in a row; "
                             "a transition runs between a straight or curve and the next one")
        ends.append((prev[0], nxt[0], prev[1], nxt[1]))
    return ends


def _from_sections(r, vehicle_length: float) -> tuple[rt.Route, list[dict]]:
    ends = _section_ends(r.sections)
    s = np.concatenate([[0.0], np.cumsum([sec.length for sec in r.sections])])
    for i, sec in enumerate(r.sections):
        if sec.type == "curve" and sec.length < vehicle_length:
            raise SceneError(
                f"track.route.sections[{i}]: a curve of {sec.length:g} m is shorter than the vehicle "
                f"({vehicle_length:g} m between its outer wheelsets), so no wheelset set ever runs the curve "
                "itself; make it at least that long")
        if i and not r.allow_jumps:
            (k_prev, h_prev), (k_now, h_now) = ends[i - 1][1::2], ends[i][0::2]
            if abs(k_now - k_prev) > JUMP_TOL or abs(h_now - h_prev) > JUMP_TOL:
                raise SceneError(
                    f"track.route.sections[{i}]: the curvature or cant jumps from {k_prev:.6g} 1/m, "
                    f"{h_prev * 1e3:.4g} mm to {k_now:.6g} 1/m, {h_now * 1e3:.4g} mm at s = {s[i]:g} m; insert a "
                    "section of type: transition, or set track.route.allow_jumps: true")
    if not r.allow_jumps and (abs(ends[0][0]) > JUMP_TOL or abs(ends[0][2]) > JUMP_TOL):
        raise SceneError("track.route.sections[0]: the route starts in a curve, but the vehicle starts on straight "
                         "track; begin with a straight or a transition, or set track.route.allow_jumps: true")
    k0, k1, h0, h1 = (np.array(a) for a in zip(*ends))
    shape = [rt.SHAPES[sec.shape] if sec.type == "transition" else rt.LINEAR for sec in r.sections]
    names = []
    for i, sec in enumerate(r.sections):
        label = sec.type if sec.type != "curve" else f"curve R{sec.radius:g} {sec.direction}"
        names.append({"name": f"{i + 1}: {label}", "type": sec.type, "s_start_m": float(s[i]),
                      "s_end_m": float(s[i + 1])})
    return rt.from_sections(s, k0, k1, h0, h1, shape, r.rail_spacing), names


def _from_file(r) -> tuple[rt.Route, list[dict]]:
    key = f"track.route.file '{clip(r.file)}'"
    try:
        with warnings.catch_warnings():  # an empty file: numpy warns, the row check below says it
            warnings.simplefilter("ignore")
            data = np.loadtxt(r.file, delimiter=",", ndmin=2, comments="#")
    except UnicodeDecodeError:
        raise SceneError(f"{key} is not a text (CSV) file") from None
    except ValueError as exc:
        raise SceneError(f"{key}: expected three numeric CSV columns (s m, curvature 1/m, cant m; header lines "
                         f"start with #): {clip(str(exc))}") from None
    except OSError as exc:
        raise SceneError(f"{key}: cannot read it: {exc.strerror or exc}") from None
    if data.shape[0] < 2 or data.shape[1] != 3:
        raise SceneError(f"{key}: need >= 2 rows of exactly three columns 's, curvature, cant'")
    s, k, h = data[:, 0], data[:, 1], data[:, 2]
    if not np.isfinite(data).all():
        raise SceneError(f"{key}: contains NaN or infinite values")
    if np.any(np.diff(s) <= 0):
        i = int(np.flatnonzero(np.diff(s) <= 0)[0])
        raise SceneError(f"{key}: s must increase strictly (row {i + 2}: {s[i + 1]:g} m after {s[i]:g} m)")
    if np.abs(k).max() > 1.0 / MIN_RADIUS:
        i = int(np.argmax(np.abs(k)))
        raise SceneError(f"{key}: curvature {k[i]:.6g} 1/m at s = {s[i]:g} m is a radius below the minimum "
                         f"{MIN_RADIUS:g} m")
    if np.abs(h).max() > MAX_CANT:
        i = int(np.argmax(np.abs(h)))
        raise SceneError(f"{key}: cant {h[i]:g} m at s = {s[i]:g} m is above the maximum {MAX_CANT:g} m "
                         "(cant is in metres)")
    if not r.allow_jumps and (abs(k[0]) > JUMP_TOL or abs(h[0]) > JUMP_TOL):
        raise SceneError(f"{key}: the route starts in a curve (first row: {k[0]:.6g} 1/m, {h[0]:g} m), but the "
                         "vehicle starts on straight track; start with curvature 0 and cant 0, or set "
                         "track.route.allow_jumps: true")
    n = s.size - 1
    route = rt.from_sections(s, k[:-1], k[1:], h[:-1], h[1:], np.zeros(n), r.rail_spacing)
    return route, [{"name": "file", "type": "file", "s_start_m": float(s[0]), "s_end_m": float(s[-1])}]


def build_route(scene: Scene, vehicle_length: float) -> tuple[rt.Route, dict]:
    """The route of the scene and what the summary records of it."""
    r = scene.track.route
    if r is None:
        return rt.straight(), {"route": "straight"}
    route, names = _from_sections(r, vehicle_length) if r.sections is not None else _from_file(r)
    k_max = float(np.abs(np.concatenate([route.k0, route.k1])).max())
    cant_angle = np.arcsin(np.concatenate([route.h0, route.h1]) / route.spacing)
    info: dict = {"route": "sections" if r.sections is not None else "file", "route_sections": names,
                  "route_length_m": float(route.s[-1] - route.s[0]), "route_max_curvature_1_m": k_max,
                  "route_max_cant_angle_rad": float(np.abs(cant_angle).max()), "cant_pivot": r.cant_pivot}
    if k_max > 0:
        info["route_min_radius_m"] = 1.0 / k_max
    return route, info
