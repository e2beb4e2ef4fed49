"""Where the bodies are (the scene's vehicle type's body table, :data:`mbsrail.layout.LAYOUTS`;
the seed's 7): their reference positions from the scene and their poses from channels.

Frame ``vehicle``: travels with the vehicle along the track's design centre line, origin on the
rail plane below the carbody centre, x forward (the front bogie at +a_c), y lateral, z up. Body
poses in it are float32-friendly (metres, not kilometres of track position).

Heights above the rail plane: wheelset axle r_0, bogie frame CoM r_0 + h_b1, carbody CoM
r_0 + h_b1 + h_b2 + h_c (DOMAIN.md: 2.21 m for Table 1); a two-axle vehicle's carbody CoM
r_0 + h_c, its wheelsets at +-a_c. Orientation: yaw alpha about z after
roll phi about x. The wheelset roll follows from its lateral position on the rails (seed):
phi_w = gamma_0 / (e_0 - r_0 gamma_0) (y_w - zeta).
"""
from __future__ import annotations

import numpy as np

from ..layout import LAYOUTS, Layout
from .schema import POSE_KEYS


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


def wheelset_roll_factor(scene) -> float:
    c = scene.contact
    return c.gamma_0 / (c.e_0 - c.r_0 * c.gamma_0)


def body_angles(scene, channels: dict, body: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(y, phi, alpha) arrays of one body from the run's channels."""
    y = channels[f"{body}/y"]
    alpha = channels[f"{body}/alpha"]
    if body.startswith("wheelset") and getattr(scene.contact, "geometry", "circular") == "profiles":
        from .profiles import wheelset_roll  # the table's roll (issue 13)

        phi = wheelset_roll(scene, y - channels[f"{body}/zeta"])
    elif body.startswith("wheelset"):
        phi = wheelset_roll_factor(scene) * (y - channels[f"{body}/zeta"])
    else:
        phi = channels[f"{body}/phi"]
    return y, phi, alpha


def pose_matrix(scene, channels: dict, magnify: float = 1.0) -> np.ndarray:
    """Poses of the bodies as an (n, bodies * 7) matrix: per body (in :func:`bodies_of` order) the
    columns tx, ty, tz, qx, qy, qz, qw (``POSE_KEYS``).

    ``magnify`` multiplies lateral displacement, roll and yaw (1 for the log; the viewer uses
    more, real motions being millimetres and milliradians)."""
    ref = reference_positions(scene)
    bodies = bodies_of(scene)
    ypa = np.array([body_angles(scene, channels, body) for body in bodies])  # (bodies, 3, n)
    n = ypa.shape[2]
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


def poses(scene, channels: dict, magnify: float = 1.0) -> dict[tuple[str, str], np.ndarray]:
    """:func:`pose_matrix` as a dict keyed (body, 'tx'|'ty'|'tz'|'qx'|'qy'|'qz'|'qw')."""
    mat = pose_matrix(scene, channels, magnify)
    keys = [(b, k) for b in bodies_of(scene) for k in POSE_KEYS]
    return {key: mat[:, i] for i, key in enumerate(keys)}
