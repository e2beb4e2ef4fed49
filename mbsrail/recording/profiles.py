"""The viewer on real profiles (issue 13): the wheel and rail profiles in the 3D view, the contact
points on them, and the wheelset roll from the contact-geometry table.

Only for ``contact.geometry: profiles``. The table is the run's own (same inputs, same cache);
the drawing is true to scale in the cross-section of each wheelset (profiles and contact points
in millimetres), while the wheelsets and rails themselves move with the view's magnified lateral
displacement, as everything else in the 3D view.
"""
from __future__ import annotations

import numpy as np

from mbsrail.recording.shapes import (
    carbody_arc_length,
    in_local_frame,
    local_frames,
    plan_of,
    table,
    vehicle_layout,
)

PROFILE_POINTS = 60  # points per drawn profile (decimated: the view shows shapes, not microns)
WHEEL_PROFILE_COLOR = (40, 40, 40)
RAIL_PROFILE_COLOR = (110, 110, 110)
CONTACT_COLOR = (255, 0, 160)

def _section(side, which: str, sign: float, n: int = PROFILE_POINTS):
    """(lateral, vertical) points of a placed wheel (wheelset frame, axle at 0) or rail (track
    frame) profile on one side; ``sign`` = +1 left, -1 right."""
    if which == "wheel":
        s = np.linspace(side.wheel.y_min, side.wheel.y_max, n)
        F = side.wheel.eval(s)[0]
        return sign * (side.b_w + s), -(side.r0 + F)
    Y = np.linspace(side.rail.y_min, side.rail.y_max, n)
    D = side.rail.eval(Y)[0]
    return sign * (side.y_r + Y), side.z_r - D


def log_static_profiles(rec, scene) -> None:
    """Each wheelset's two wheel profiles (in its own frame, at its contact cross-section)."""
    import rerun as rr  # lazy: rerun 1.8 s at import (tools/import_costs.py)

    _df, L, R = table(scene)
    strips = []
    for side, sign in ((L, 1.0), (R, -1.0)):
        y, z = _section(side, "wheel", sign)
        strips.append(np.column_stack([np.zeros_like(y), y, z]).astype(np.float32))
    for j in range(1, vehicle_layout(scene).n_wheelsets + 1):
        rec.log(f"/scene3d/wheelset{j}/profiles", rr.LineStrips3D(strips, colors=[WHEEL_PROFILE_COLOR] * 2,
                                                                  radii=[0.004] * 2), static=True)


def log_motion_profiles(rec, scene, t: np.ndarray, channels: dict, x_of: dict, magnify: float) -> None:
    """Per sample: the rail profiles under each wheelset (moved with the magnified alignment) and
    the contact points on the wheel (wheelset frame, from the table at y - zeta)."""
    import rerun as rr  # lazy: rerun 1.8 s at import (tools/import_costs.py)

    if t.size == 0:
        return
    df, L, R = table(scene)
    times = [rr.TimeColumn("message_log_time", duration=np.asarray(t, dtype=np.float64))]
    yt = df["y"].to_numpy()
    rails = [_section(side, "rail", sign) for side, sign in ((L, 1.0), (R, -1.0))]
    n = t.size
    for j in range(1, vehicle_layout(scene).n_wheelsets + 1):
        x = x_of[f"wheelset{j}"]
        zeta = channels[f"wheelset{j}/zeta"]
        u = channels[f"wheelset{j}/y_rel"]
        pts = np.empty((n, 2, PROFILE_POINTS, 3), dtype=np.float32)
        plan = plan_of(scene)
        for k, (ry, rz) in enumerate(rails):
            if plan is None:
                pts[:, k, :, 0] = x
                pts[:, k, :, 1] = ry[None, :] + magnify * zeta[:, None]
                pts[:, k, :, 2] = rz[None, :]
            else:  # in the wheelset's local track frame on the curve (mbsrail/recording/shapes.py)
                frame = local_frames(plan, carbody_arc_length(scene, channels), [x - x_of["carbody"]])
                lateral = ry[None, :] + magnify * zeta[:, None]
                for i, v in enumerate(in_local_frame(frame, lateral, np.broadcast_to(rz[None, :], lateral.shape))):
                    pts[:, k, :, i] = v
        rec.send_columns(f"/scene3d/rail_profiles/wheelset{j}", indexes=times, columns=[
            *rr.LineStrips3D.columns(strips=pts.reshape(n * 2, PROFILE_POINTS, 3)).partition(np.full(n, 2)),
            *rr.LineStrips3D.columns(radii=np.full(n, 0.004, dtype=np.float32), colors=np.tile(
                np.array([*RAIL_PROFILE_COLOR, 255], dtype=np.uint8), (n, 1))),
        ])
        # contact points relative to the axle, turned into the (rolled) wheelset frame: on the
        # drawn wheel profile
        z_axle = np.interp(u, yt, df["z"].to_numpy())
        phi = np.interp(u, yt, df["phi"].to_numpy())
        c, s = np.cos(phi), np.sin(phi)
        cp = np.empty((n, 2, 3), dtype=np.float32)
        for k, X in enumerate(("L", "R")):
            dy = np.interp(u, yt, df[f"Yc_{X}"].to_numpy()) - u
            dz = np.interp(u, yt, df[f"Zc_{X}"].to_numpy()) - z_axle
            cp[:, k, 0] = 0.0
            cp[:, k, 1] = c * dy + s * dz
            cp[:, k, 2] = -s * dy + c * dz
        rec.send_columns(f"/scene3d/wheelset{j}/contacts", indexes=times, columns=[
            *rr.Points3D.columns(positions=cp.reshape(n * 2, 3)).partition(np.full(n, 2)),
            *rr.Points3D.columns(radii=np.full(n, 0.02, dtype=np.float32), colors=np.tile(
                np.array([*CONTACT_COLOR, 255], dtype=np.uint8), (n, 1))),
        ])
