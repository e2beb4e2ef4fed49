"""The one rerun layout, used live and on replay: entity paths, blueprint, geometry, lenses.

Entity paths
    ``/scene3d/<body>``  static geometry (boxes, cylinders) moved by a ``Transform3D`` whose
                         lateral displacement, roll and yaw are magnified by ``magnify``
    ``/scene3d/rails``   the two rails following the alignment under the vehicle (magnified too);
                         on a curved route along the centreline's plan-view curve, canted
                         (:mod:`.geometry`), and further beyond the vehicle so the curve shows
    ``/plots/...``       ``Scalars``: floor accelerations, wheelset displacement on the rails with
                         the flange clearance +-sigma/2, creep forces X/Y, flange forces
    ``/info``            a text panel that states the magnification

Live, the plots are logged from the run's arrays; on replay they come from the MCAP log through
lenses (:func:`replay_lenses`) that turn the flat protobuf fields into ``Scalars`` at the same
paths, so one blueprint serves both. The timeline is ``message_log_time`` (what rerun's MCAP
import calls the log time; a duration since the start of the run).
"""
from __future__ import annotations

import numpy as np

from mbsrail.core.channels import FLOOR_POINTS
from mbsrail.core.coordinates import SEED_LAYOUT, Layout
from mbsrail.recording.profiles import log_motion_profiles, log_static_profiles
from mbsrail.recording.schema import scalar_topics, split_channel
from mbsrail.recording.shapes import (
    bodies_of,
    carbody_arc_length,
    in_local_frame,
    local_frames,
    plan_of,
    poses,
    reference_positions,
    uses_profiles,
    vehicle_layout,
)

APP_ID = "mbsrail"
TIMELINE = "message_log_time"
DEFAULT_MAGNIFY = 50.0
# on a curved route the quasi-static curving deflections (the carbody leaning out by tens of mrad,
# wheelsets against the flange at 10 mrad angle of attack) magnified x50 would lay the vehicle flat
CURVED_MAGNIFY = 10.0
WINDOW_S = 5.0  # the plots show the last WINDOW_S seconds before the time cursor
RAIL_POINTS = 41
CURVED_RAIL_POINTS, CURVED_RAIL_EXTRA = 101, 60.0  # on a curved route: rails 60 m beyond the vehicle's ends

WHEELSET_COLORS = [(230, 25, 75), (60, 180, 75), (0, 130, 200), (245, 130, 48)]
FLOOR_COLORS = [(145, 30, 180), (230, 25, 75), (0, 130, 200)]
CLEARANCE_COLOR = (120, 120, 120)
BODY_COLORS = {"carbody": (70, 130, 180), "bogie": (255, 200, 40), "wheelset": (200, 60, 60)}
RAIL_COLOR = (90, 90, 90)


def plot_entities(lay: Layout = SEED_LAYOUT) -> list[tuple[str, list[str], list[str], list[tuple[int, int, int]]]]:
    """(entity path, channels, series names, colours) of every plotted entity of the vehicle
    ``lay``. All channels of one entity come from one MCAP topic (one lens each)."""
    out = [("/plots/floor", [f"floor/{p}/a_y" for p in FLOOR_POINTS], [f"{p} a_y [m/s²]" for p in FLOOR_POINTS],
            FLOOR_COLORS)]
    numbers = range(1, lay.n_wheelsets + 1)  # wheelset j is "wheelset<j>"
    for j in numbers:
        c = WHEELSET_COLORS[j - 1]
        out.append((f"/plots/y_rel/wheelset{j}", [f"wheelset{j}/y_rel"], [f"wheelset {j} y−ζ [m]"], [c]))
    for j in numbers:
        c = WHEELSET_COLORS[j - 1]
        r, g, b = (int(0.5 * (v + 255)) for v in c)
        light = (r, g, b)
        chans = [f"wheelset{j}/wheel{k}/{q}" for q in ("X", "Y") for k in (1, 2)]
        out.append((f"/plots/creep/wheelset{j}", chans, [f"ws{j} {q}{k} [N]" for q in ("X", "Y") for k in (1, 2)],
                    [c, c, light, light]))
    for j in numbers:
        c = WHEELSET_COLORS[j - 1]
        out.append((f"/plots/flange/wheelset{j}", [f"wheelset{j}/wheel{k}/flange" for k in (1, 2)],
                    [f"ws{j} wheel{k} flange [N]" for k in (1, 2)], [c, c]))
    return out


def default_magnify(scene) -> float:
    """The 3D view's magnification when none is asked for: :data:`CURVED_MAGNIFY` on a curved route."""
    return DEFAULT_MAGNIFY if scene is None or plan_of(scene) is None else CURVED_MAGNIFY


def blueprint(magnify: float = DEFAULT_MAGNIFY):
    import rerun.blueprint as rrb  # lazy: rerun.blueprint 830 ms at import (tools/import_costs.py)

    window = rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.cursor_relative(seconds=-WINDOW_S),
                                  end=rrb.TimeRangeBoundary.cursor_relative())

    def plot(origin: str, name: str):
        return rrb.TimeSeriesView(origin=origin, name=name, time_ranges=window,
                                  plot_legend=rrb.PlotLegend(corner="LeftTop", visible=True))

    view3d = rrb.Spatial3DView(
        origin="/scene3d", name=f"vehicle: lateral, roll and yaw ×{magnify:g}",
        eye_controls=rrb.EyeControls3D(position=[17.0, -15.0, 3.0], look_target=[2.0, 0.0, 1.0], eye_up=[0, 0, 1]),
        background=(235, 235, 240))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(view3d, rrb.TextDocumentView(origin="/info", name="about"), row_shares=[6, 1]),
            rrb.Vertical(
                plot("/plots/floor", "floor lateral acceleration [m/s²]"),
                plot("/plots/y_rel", "wheelset on the rails y − ζ [m], flange contact at ±σ/2"),
                plot("/plots/creep", "creep forces X, Y [N]"),
                plot("/plots/flange", "flange forces [N]"),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(state="collapsed"),
        collapse_panels=True,
    )


# ------------------------------------------------------------------------------------------------
# what is logged


def log_geometry(rec, scene, root: str = "/scene3d") -> None:
    """The static body geometry (carbody box, bogie frames, wheelsets: the scene's body table) at
    ``<root>/<body>``, in the body frames that :func:`log_motion`'s transforms move."""
    import rerun as rr  # lazy: rerun 1.8 s at import (tools/import_costs.py)

    v, c = scene.vehicle, scene.contact
    lay = vehicle_layout(scene)
    half_width = 1.45
    rec.log(f"{root}/carbody", rr.Boxes3D(half_sizes=[[v.a_c + 3.5, half_width, 1.35]], centers=[[0, 0, 0.45]],
                                          colors=[BODY_COLORS["carbody"]], fill_mode="solid"), static=True)
    for b in lay.bogies:
        rec.log(f"{root}/{b}", rr.Boxes3D(half_sizes=[[v.a_b + 0.5, v.b_b + 0.15, 0.12]],
                                            colors=[BODY_COLORS["bogie"]], fill_mode="solid"), static=True)
    axis_y = [[-np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)]] * 3  # cylinder axis z -> y
    for w in lay.wheelsets:
        rec.log(f"{root}/{w}", rr.Cylinders3D(
            centers=[[0, c.e_0, 0], [0, -c.e_0, 0], [0, 0, 0]], lengths=[0.14, 0.14, 2 * c.e_0],
            radii=[c.r_0, c.r_0, 0.08], quaternions=axis_y, colors=[BODY_COLORS["wheelset"]] * 3,
            fill_mode="solid"), static=True)
    if uses_profiles(scene):  # issue 13: the real wheel profiles
        log_static_profiles(rec, scene)


def log_static(rec, scene, magnify: float = DEFAULT_MAGNIFY, note: str = "") -> None:
    """Geometry in the body frames, series names/colours, the text panel."""
    import rerun as rr  # lazy: rerun 1.8 s at import (tools/import_costs.py)

    c = scene.contact
    rec.log("/scene3d", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    log_geometry(rec, scene, "/scene3d")
    for entity, _chans, names, colors in plot_entities(vehicle_layout(scene)):
        rec.log(entity, rr.SeriesLines(names=names, colors=colors), static=True)
    rec.log("/plots/y_rel/flange_clearance", rr.SeriesLines(names=["+σ/2", "−σ/2"], colors=[CLEARANCE_COLOR] * 2,
                                                             widths=[2.0, 2.0]), static=True)
    text = (f"**{scene.name}** at {scene.track.speed_kmh:g} km/h ({scene.simulation.engine} engine)\n\n"
            f"3D view: lateral displacements, roll and yaw angles are magnified **×{magnify:g}** "
            f"(real ones are millimetres and milliradians); lengths are true. Rails follow the alignment "
            f"ζ (magnified alike). Flange clearance σ = {c.sigma * 1e3:g} mm: contact at |y − ζ| = σ/2. "
            f"Plots show the last {WINDOW_S:g} s before the time cursor.")
    if plan_of(scene) is not None:
        text += ("\n\nCurved route: the rails follow the centreline's curve and cant, each body stands at its "
                 "own arc length, and the magnification applies to its motion about its place by the geometry "
                 "(a carbody or bogie on the chord of its supports), so curvature and cant are true to scale.")
    if note:
        text += f"\n\n{note}"
    rec.log("/info", rr.TextDocument(text, media_type="text/markdown"), static=True)


def rail_offsets(scene, X: np.ndarray) -> np.ndarray:
    """Distance along the track of vehicle-frame points X behind the leading wheelset [m]."""
    lay = vehicle_layout(scene)
    return lay.body_x(scene.vehicle.a_c, scene.vehicle.a_b)[lay.wheelsets[0]] - X


def alignment_under_vehicle(scene, t: np.ndarray, channels: dict, track=None,
                            curved: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(X (m,), zeta (n, m)): the alignment at points X of the vehicle frame at times t. With the
    model's alignment grid ``track`` it is exact; without it, it is interpolated between the
    wheelsets' logged zeta (and held beyond them). ``curved``: over the longer stretch of a curved
    route, at the arc lengths of the logged channel ``wheelset1/s``."""
    ref = reference_positions(scene)
    ws = vehicle_layout(scene).wheelsets
    extra, points = (CURVED_RAIL_EXTRA, CURVED_RAIL_POINTS) if curved else (4.0, RAIL_POINTS)
    x_front, x_rear = ref[ws[0]][0] + extra, ref[ws[-1]][0] - extra
    X = np.linspace(x_rear, x_front, points)
    if track is not None:
        lead = channels[f"{ws[0]}/s"][:, None] if curved else scene.speed * np.asarray(t)[:, None]
        s = lead - rail_offsets(scene, X)[None, :]
        grid_x = np.arange(track.z0.size) * track.dx
        z = np.interp(s, grid_x, track.z0)
        return X, np.where(s > 0, z, 0.0)
    xs = np.array([ref[w][0] for w in ws[::-1]])
    zs = np.stack([channels[f"{w}/zeta"] for w in ws[::-1]], axis=1)
    return X, np.stack([np.interp(X, xs, row) for row in zs])


def log_motion(rec, scene, t: np.ndarray, channels: dict, magnify: float = DEFAULT_MAGNIFY, track=None) -> None:
    """The magnified body poses and the rails at times t (one send_columns per entity)."""
    import rerun as rr  # lazy: rerun 1.8 s at import (tools/import_costs.py)

    if t.size == 0:
        return
    times = [rr.TimeColumn(TIMELINE, duration=np.asarray(t, dtype=np.float64))]
    p = poses(scene, channels, magnify)
    for body in bodies_of(scene):
        tr = np.stack([p[(body, k)] for k in ("tx", "ty", "tz")], axis=1)
        q = np.stack([p[(body, k)] for k in ("qx", "qy", "qz", "qw")], axis=1)
        rec.send_columns(f"/scene3d/{body}", indexes=times,
                         columns=rr.Transform3D.columns(translation=tr, quaternion=q))
    plan = plan_of(scene)
    X, zeta = alignment_under_vehicle(scene, t, channels, track, curved=plan is not None)
    n, m = zeta.shape
    e0 = scene.contact.e_0
    pts = np.empty((n, 2, m, 3), dtype=np.float32)
    if plan is None:
        pts[..., 0] = X
        pts[:, 0, :, 1] = e0 + magnify * zeta
        pts[:, 1, :, 1] = -e0 + magnify * zeta
        pts[..., 2] = 0.0
    else:  # along the curve, canted (mbsrail/recording/shapes.py)
        frame = local_frames(plan, carbody_arc_length(scene, channels), X - reference_positions(scene)["carbody"][0])
        for k, side in enumerate((e0, -e0)):
            for i, v in enumerate(in_local_frame(frame, side + magnify * zeta, np.zeros_like(zeta))):
                pts[:, k, :, i] = v
    rec.send_columns("/scene3d/rails", indexes=times, columns=[
        *rr.LineStrips3D.columns(strips=pts.reshape(n * 2, m, 3)).partition(np.full(n, 2)),
        *rr.LineStrips3D.columns(radii=np.full(n, 0.05, dtype=np.float32), colors=np.tile(
            np.array([*RAIL_COLOR, 255], dtype=np.uint8), (n, 1))),
    ])
    if uses_profiles(scene):  # issue 13: rail profiles under the wheelsets, contact points
        log_motion_profiles(rec, scene, t, channels, {b: x for b, (x, _z) in reference_positions(scene).items()},
                            magnify)
    half = 0.5 * scene.contact.sigma
    rec.send_columns("/plots/y_rel/flange_clearance", indexes=times,
                     columns=rr.Scalars.columns(scalars=np.tile([half, -half], (n, 1))))


def log_plots(rec, t: np.ndarray, channels: dict, lay: Layout = SEED_LAYOUT) -> None:
    """The plotted scalars from the run's arrays (live); replay gets them from the lenses."""
    import rerun as rr  # lazy: rerun 1.8 s at import (tools/import_costs.py)

    if t.size == 0:
        return
    times = [rr.TimeColumn(TIMELINE, duration=np.asarray(t, dtype=np.float64))]
    for entity, chans, _names, _colors in plot_entities(lay):
        rec.send_columns(entity, indexes=times,
                         columns=rr.Scalars.columns(scalars=np.stack([channels[c] for c in chans], axis=1)))


def replay_lenses(stream, channels: list[str], lay: Layout = SEED_LAYOUT):
    """Apply to rerun's MCAP import of a run log: the plotted fields become ``Scalars`` at the
    entities of :func:`plot_entities` (the imported struct columns are kept as well)."""
    from rerun.chunk import DeriveLens  # lazy: rerun.chunk 1.1 s at import (tools/import_costs.py)

    type_of = {t.topic: t.type_name for t in scalar_topics(channels)}
    by_topic: dict[str, list] = {}
    for entity, chans, _names, _colors in plot_entities(lay):
        topic = "/" + split_channel(chans[0])[0]
        fields = [split_channel(c)[1] for c in chans]
        lens = DeriveLens(f"{type_of[topic]}:message", output_entity=entity).to_scalars(*fields)
        by_topic.setdefault(topic, []).append(lens)
    for topic, lenses in by_topic.items():
        stream = stream.lenses(lenses, output_mode="forward_all", content=topic)
    return stream
