"""Where the bodies are (the scene's vehicle type's body table, :data:`mbsrail.core.coordinates.LAYOUTS`;
the seed's 7): their reference positions from the scene and their poses from channels.

Frame ``vehicle``: travels with the vehicle along the track's design centre line, origin on the
rail plane below the carbody centre, x forward (the front bogie at +a_c), y lateral, z up. Body
poses in it are float32-friendly (metres, not kilometres of track position).

Heights above the rail plane: wheelset axle r_0, bogie frame CoM r_0 + h_b1, carbody CoM
r_0 + h_b1 + h_b2 + h_c (DOMAIN.md: 2.21 m for Table 1); a two-axle vehicle's carbody CoM
r_0 + h_c, its wheelsets at +-a_c. Orientation: yaw alpha about z after
roll phi about x. The wheelset roll follows from its lateral position on the rails (seed):
phi_w = gamma_0 / (e_0 - r_0 gamma_0) (y_w - zeta).

On a curved route (``track.route``, :class:`Plan`) the frame ``vehicle`` is the local track
frame at the carbody's arc length, levelled: its x along the centreline's tangent there. Each
body stands at its own arc length on the centreline's plan-view curve
(:func:`mbsrail.physics.route.plan_view`), turned by the local heading, rolled by the local cant
(the track plane tilts down towards +y for cant > 0), then displaced and turned by its own y,
phi and alpha (which the model measures in that local track frame). The frame ``vehicle``
itself moves in the frame ``track`` (origin on the centreline at s = 0, x along its tangent).
Without a route every pose is computed as before, bit for bit.
"""
from __future__ import annotations

import numpy as np

from mbsrail.core.coordinates import LAYOUTS, Layout
from mbsrail.model import scene_law
from mbsrail.model.route import build_route
from mbsrail.physics import route as rt
from mbsrail.physics.speed import evaluate as speed_evaluate
from mbsrail.recording.schema import POSE_KEYS
from mbsrail.scene.schema import scene_hash

PLAN_STEP = 1.0  # m between the plan-view nodes (Hermite between them: sub-micrometre on R >= 150 m)
PLAN_MARGIN = 200.0  # m of centreline drawn beyond the vehicle's ends at the start and end of the run


def vehicle_layout(scene) -> Layout:
    """The body table of the scene's vehicle type."""
    return LAYOUTS[getattr(scene.vehicle, "type", "bogie_coach")]


def bodies_of(scene) -> tuple[str, ...]:
    return vehicle_layout(scene).bodies


def reference_positions(scene) -> dict[str, tuple[float, float]]:
    """(x, z) of each body's reference point in the vehicle frame [m]."""
    v, c = scene.vehicle, scene.contact
    lay = vehicle_layout(scene)
    z_w = c.r_0
    if lay.bogies:
        z_b = z_w + v.h_b1
        z_c = z_b + v.h_b2 + v.h_c
    else:  # the carbody directly on the axles
        z_b, z_c = z_w, z_w + v.h_c
    z = {"carbody": z_c, "bogie": z_b, "wheelset": z_w}
    x = lay.body_x(v.a_c, v.a_b)
    return {b.name: (x[b.name], z[b.kind]) for b in lay.table}


# the wheelset roll on real profiles comes from the contact-geometry table (issue 13), the run's own
_tables: dict[str, tuple] = {}


def uses_profiles(scene) -> bool:
    return getattr(scene.contact, "geometry", "circular") == "profiles"


def table(scene):
    """(geometry table, left Side, right Side) of the scene, built or read from the run's cache."""
    # lazy: scipy.interpolate/optimize and pandas (tools/import_costs.py), for profile scenes only
    from mbsrail.profiles.contact_table import default_cache, geometry_table, input_hash, place, setup_from_scene

    setup = setup_from_scene(scene)
    key = input_hash(setup)
    if key not in _tables:
        df, _ = geometry_table(setup, cache_dir=default_cache())
        _tables[key] = (df, *place(setup))
    return _tables[key]


def wheelset_roll(scene, u: np.ndarray) -> np.ndarray:
    """Wheelset roll [rad] at u = y_w - zeta from the table (instead of the seed's linear factor)."""
    df = table(scene)[0]
    return np.interp(u, df["y"].to_numpy(), df["phi"].to_numpy())


def wheelset_roll_factor(scene) -> float:
    c = scene.contact
    return c.gamma_0 / (c.e_0 - c.r_0 * c.gamma_0)


def body_angles(scene, channels: dict, body: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(y, phi, alpha) arrays of one body from the run's channels."""
    y = channels[f"{body}/y"]
    alpha = channels[f"{body}/alpha"]
    if body.startswith("wheelset") and getattr(scene.contact, "geometry", "circular") == "profiles":
        phi = wheelset_roll(scene, y - channels[f"{body}/zeta"])
    elif body.startswith("wheelset"):
        phi = wheelset_roll_factor(scene) * (y - channels[f"{body}/zeta"])
    else:
        phi = channels[f"{body}/phi"]
    return y, phi, alpha


class Plan:
    """The scene's route in plan view over the run's extent, for drawing: heading, position and
    cant of the centreline at any arc length (cubic Hermite between :data:`PLAN_STEP` nodes, the
    derivatives being cos/sin theta and kappa, so the nodes' exactness carries over)."""

    def __init__(self, scene, route: rt.Route) -> None:
        lay = vehicle_layout(scene)
        v = scene.vehicle
        length = float(lay.wheelset_offsets(v.a_c, v.a_b)[-1])
        law = scene_law(scene.speed, scene.track.speed_law)
        s_end = float(speed_evaluate(law, [scene.simulation.duration])[0][0])
        self.route = route
        p = rt.plan_view(route, -length - PLAN_MARGIN, s_end + PLAN_MARGIN, PLAN_STEP)
        self.s, self.kappa = p["s"], p["kappa"]
        self.cant_angle = rt.evaluate(route, self.s)["phi_t"]
        # the frame 'track': the plan's values seen from s = 0
        x0, y0, th0 = (float(np.interp(0.0, self.s, p[k])) for k in ("x", "y", "theta"))
        c, sn = np.cos(th0), np.sin(th0)
        self.x = c * (p["x"] - x0) + sn * (p["y"] - y0)
        self.y = -sn * (p["x"] - x0) + c * (p["y"] - y0)
        self.theta = p["theta"] - th0

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, theta, phi_t) at the arc lengths ``s`` (any shape) in the frame ``track``."""
        s = np.asarray(s, dtype=float)
        i = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.s.size - 2)
        h = self.s[i + 1] - self.s[i]
        u = (s - self.s[i]) / h
        h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2

        def herm(f: np.ndarray, df: np.ndarray) -> np.ndarray:
            return h00 * f[i] + h10 * h * df[i] + h01 * f[i + 1] + h11 * h * df[i + 1]

        ct, st = np.cos(self.theta), np.sin(self.theta)
        phi = self.cant_angle[i] + u * (self.cant_angle[i + 1] - self.cant_angle[i])
        return herm(self.x, ct), herm(self.y, st), herm(self.theta, self.kappa), phi


_plans: dict[str, Plan | None] = {}


def plan_of(scene) -> Plan | None:
    """The scene's :class:`Plan`, None on straight, level track (cached per resolved scene)."""

    if getattr(scene.track, "route", None) is None:
        return None
    key = scene_hash(scene)
    if key not in _plans:
        lay = vehicle_layout(scene)
        route, _ = build_route(scene, float(lay.wheelset_offsets(scene.vehicle.a_c, scene.vehicle.a_b)[-1]))
        _plans[key] = Plan(scene, route) if route.curved else None
    return _plans[key]


def carbody_arc_length(scene, channels: dict) -> np.ndarray:
    """Arc length of the carbody centre (the frame ``vehicle``'s origin) from wheelset 1's channel ``s``."""
    ref = reference_positions(scene)
    lead = vehicle_layout(scene).wheelsets[0]
    return channels[f"{lead}/s"] + (ref["carbody"][0] - ref[lead][0])


def local_frames(plan: Plan, s_c: np.ndarray, X) -> tuple[np.ndarray, ...]:
    """(x, y, theta, phi_t), each (n, m): the centreline at arc lengths s_c + X (s_c (n,), X (m,))
    seen from the frame ``vehicle`` at s_c (levelled, x along the tangent)."""
    xc, yc, thc, _ = plan.at(s_c)
    x, y, th, phi = plan.at(np.asarray(s_c)[:, None] + np.asarray(X, dtype=float)[None, :])
    dx, dy = x - xc[:, None], y - yc[:, None]
    c, s = np.cos(thc)[:, None], np.sin(thc)[:, None]
    return c * dx + s * dy, -s * dx + c * dy, th - thc[:, None], phi


def in_local_frame(frame: tuple[np.ndarray, ...], lateral: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, ...]:
    """Points at ``lateral`` (+y left) and ``up`` in the local track frames ``frame`` (from
    :func:`local_frames`), in the frame ``vehicle``: turned by theta, the track plane rolled by
    -phi_t about the tangent (cant > 0 lowers the +y side)."""
    x, y, th, phi = frame
    ly = lateral * np.cos(phi) + up * np.sin(phi)
    lz = -lateral * np.sin(phi) + up * np.cos(phi)
    return x - np.sin(th) * ly, y + np.cos(th) * ly, lz


def vehicle_pose(scene, channels: dict) -> np.ndarray | None:
    """(n, 7) pose (tx, ty, tz, qx, qy, qz, qw) of the frame ``vehicle`` in the frame ``track``;
    None without a curved route."""
    plan = plan_of(scene)
    if plan is None:
        return None
    x, y, th, _ = plan.at(carbody_arc_length(scene, channels))
    z = np.zeros_like(x)
    return np.column_stack([x, y, z, z, z, np.sin(0.5 * th), np.cos(0.5 * th)])


def pose_matrix(scene, channels: dict, magnify: float = 1.0) -> np.ndarray:
    """Poses of the bodies as an (n, bodies * 7) matrix: per body (in :func:`bodies_of` order) the
    columns tx, ty, tz, qx, qy, qz, qw (``POSE_KEYS``).

    ``magnify`` multiplies lateral displacement, roll and yaw (1 for the log; the viewer uses
    more, real motions being millimetres and milliradians)."""
    ref = reference_positions(scene)
    bodies = bodies_of(scene)
    ypa = np.array([body_angles(scene, channels, body) for body in bodies])  # (bodies, 3, n)
    n = ypa.shape[2]
    plan = plan_of(scene)
    if plan is not None:
        return _curved_poses(plan, scene, channels, ypa, magnify)
    half = 0.5 * magnify * ypa[:, 1:]  # (bodies, 2, n): phi/2, alpha/2
    c, s = np.cos(half), np.sin(half)
    cp, ca, sp, sa = c[:, 0], c[:, 1], s[:, 0], s[:, 1]
    out = np.empty((n, len(bodies), len(POSE_KEYS)))
    out[:, :, 0] = [ref[b][0] for b in bodies]
    out[:, :, 1] = (magnify * ypa[:, 0]).T
    out[:, :, 2] = [ref[b][1] for b in bodies]
    # q = q_z(alpha) * q_x(phi)
    out[:, :, 3] = (ca * sp).T
    out[:, :, 4] = (sa * sp).T
    out[:, :, 5] = (sa * cp).T
    out[:, :, 6] = (ca * cp).T
    return out.reshape(n, -1)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (..., 4) as (x, y, z, w)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def _axis_quat(angle: np.ndarray, axis: int) -> np.ndarray:
    q = np.zeros((*np.shape(angle), 4))
    q[..., axis] = np.sin(0.5 * angle)
    q[..., 3] = np.cos(0.5 * angle)
    return q


def chord_reference(plan: Plan, s: np.ndarray, a: float) -> tuple[np.ndarray, np.ndarray]:
    """(y, alpha) of a rigid frame resting on supports at s -+ a on the centreline (the chord's
    midpoint and direction), in the local track frame at s: the body's place by the geometry
    alone (the versine a^2 kappa / 2 on a circle), about which the viewer magnifies its motion."""
    if a == 0.0:
        z = np.zeros(np.shape(s))
        return z, z
    x, y, _th, _phi = local_frames(plan, s, [-a, a])
    return 0.5 * (y[:, 0] + y[:, 1]), np.arctan2(y[:, 1] - y[:, 0], x[:, 1] - x[:, 0])


def _curved_poses(plan: Plan, scene, channels: dict, ypa: np.ndarray, magnify: float) -> np.ndarray:
    """:func:`pose_matrix` on a curved route (module docstring): ypa (bodies, 3, n) of y, phi, alpha.
    The magnification applies to each body's motion about its place by the geometry
    (:func:`chord_reference`: a carbody on its bogies' or axles' centres a_c away, a bogie on its
    wheelsets a_b away, a wheelset on the rails), so the versines themselves stay true."""
    ref = reference_positions(scene)
    bodies = bodies_of(scene)
    lay, v = vehicle_layout(scene), scene.vehicle
    X = [ref[b][0] - ref["carbody"][0] for b in bodies]
    s_c = carbody_arc_length(scene, channels)
    frame = local_frames(plan, s_c, X)  # each (n, bodies)
    half = {"carbody": v.a_c, "bogie": v.a_b, "wheelset": 0.0}
    y, alpha = ypa[:, 0].T.copy(), ypa[:, 2].T.copy()  # (n, bodies)
    for i, b in enumerate(bodies):
        y0, a0 = chord_reference(plan, s_c + X[i], half[lay.body[b].kind])
        y[:, i] = y0 + magnify * (y[:, i] - y0)
        alpha[:, i] = a0 + magnify * (alpha[:, i] - a0)
    up = np.array([ref[b][1] for b in bodies])[None, :]
    tx, ty, tz = in_local_frame(frame, y, up)
    track = _quat_mul(_axis_quat(frame[2], 2), _axis_quat(-frame[3], 0))
    own = _quat_mul(_axis_quat(alpha, 2), _axis_quat(magnify * ypa[:, 1].T, 0))
    q = _quat_mul(track, own)
    out = np.concatenate([np.stack([tx, ty, tz], axis=-1), q], axis=-1)  # (n, bodies, 7)
    return out.reshape(out.shape[0], -1)


def poses(scene, channels: dict, magnify: float = 1.0) -> dict[tuple[str, str], np.ndarray]:
    """:func:`pose_matrix` as a dict keyed (body, 'tx'|'ty'|'tz'|'qx'|'qy'|'qz'|'qw')."""
    mat = pose_matrix(scene, channels, magnify)
    keys = [(b, k) for b in bodies_of(scene) for k in POSE_KEYS]
    return {key: mat[:, i] for i, key in enumerate(keys)}
