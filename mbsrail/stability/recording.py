"""The modes as an .rrd: each oscillating mode shape animated and magnified on the 3D vehicle of
the viewer's layout (:mod:`mbsrail.recording.blueprint`, :mod:`mbsrail.recording.shapes`), one
entity path per mode, ``/modes/<nn>_<name>/<body>``.

A mode is shown at a common, slowed-down pace (one cycle per ``CYCLE_S`` of the timeline
``mode_phase``) so that all of them can be compared side by side; its real frequency and damping
ratio are in its label and in the text panel. The shape is scaled so that its largest displacement
component is ``AMPLITUDE`` (m or rad), then magnified like the run viewer's.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from mbsrail.analyses.modes import ModeInfo
from mbsrail.model.linear import Modes
from mbsrail.recording.blueprint import APP_ID, log_geometry
from mbsrail.recording.schema import POSE_KEYS
from mbsrail.recording.shapes import bodies_of, poses, vehicle_layout

TIMELINE = "mode_phase"
CYCLE_S = 2.0
FRAMES = 48
AMPLITUDE = 0.01
MAGNIFY = 40.0
SPACING_X, SPACING_Y, COLUMNS = 32.0, 8.0, 4


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_")


def mode_channels(scene, shape: np.ndarray, t: np.ndarray) -> dict[str, np.ndarray]:
    """Channels (body/y, phi, alpha, wheelset zeta = 0) of Re(shape e^(2 pi i t / CYCLE_S))."""
    lay = vehicle_layout(scene)
    s = np.asarray(shape[: lay.n_dof], dtype=complex)
    s = s / np.max(np.abs(s)) * AMPLITUDE
    ph = np.exp(2j * np.pi * t / CYCLE_S)
    ch = {name: (s[i] * ph).real for i, name in enumerate(lay.dof_names)}
    for w in lay.wheelsets:
        ch[f"{w}/zeta"] = np.zeros_like(t)
    return ch


def shown_modes(table: list[ModeInfo]) -> list[ModeInfo]:
    """The oscillating modes below 30 Hz (the real creep and spin modes have no shape to animate)."""
    return [m for m in table if 0 < m.frequency_hz < 30.0 and "(real)" not in m.name and "spin" not in m.name]


def write_modes_rrd(path: Path, scene, modes: Modes, table: list[ModeInfo], speed_kmh: float, engine: str) -> Path:
    import rerun as rr  # lazy: rerun 1.8 s at import (tools/import_costs.py)
    import rerun.blueprint as rrb  # lazy: rerun.blueprint 830 ms at import (tools/import_costs.py)

    rec = rr.RecordingStream(APP_ID, recording_id=f"modes-{scene.name}-{speed_kmh:g}")
    bp = rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial3DView(origin="/modes", name="mode shapes (magnified)", background=(235, 235, 240)),
        rrb.TextDocumentView(origin="/info", name="modes"), column_shares=[4, 1]),
        rrb.TimePanel(state="collapsed"), collapse_panels=True)
    rec.save(str(path), default_blueprint=bp)
    t = np.arange(2 * FRAMES) * (CYCLE_S / FRAMES)  # two cycles
    times = [rr.TimeColumn(TIMELINE, duration=t)]
    rec.log("/modes", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    shown = shown_modes(table)
    lines = [f"**{scene.name}**, modes at {speed_kmh:g} km/h ({engine} engine). "
             f"Each mode is animated at one cycle per {CYCLE_S:g} s (not its real frequency), largest "
             f"component {AMPLITUDE * 1e3:g} mm or mrad, lateral displacements and angles magnified "
             f"×{MAGNIFY:g}.", ""]
    for n, m in enumerate(shown):
        root = f"/modes/{n:02d}_{_slug(m.name)}"
        row, col = divmod(n, COLUMNS)
        rec.log(root, rr.Transform3D(translation=[col * SPACING_X, -row * SPACING_Y, 0.0]), static=True)
        label = f"{n:02d} {m.name}: {m.frequency_hz:.2f} Hz, ζ = {m.damping_ratio:.3f}"
        rec.log(f"{root}/label", rr.Points3D([[0.0, 0.0, 4.2]], labels=[label], radii=[0.05],
                                             show_labels=True), static=True)
        log_geometry(rec, scene, root)
        p = poses(scene, mode_channels(scene, modes.vectors[:, m.index], t), MAGNIFY)
        for body in bodies_of(scene):
            tr = np.stack([p[(body, k)] for k in POSE_KEYS[:3]], axis=1)
            q = np.stack([p[(body, k)] for k in POSE_KEYS[3:]], axis=1)
            rec.send_columns(f"{root}/{body}", indexes=times,
                             columns=rr.Transform3D.columns(translation=tr, quaternion=q))
        lines.append(f"- {label}; dominant: {', '.join(m.dominant_dofs())}")
    rec.log("/info", rr.TextDocument("\n".join(lines), media_type="text/markdown"), static=True)
    rec.flush()
    return Path(path)
