"""Where a run's samples go while it runs (MCAP log, live rerun view): issue 4.

A sink has ``write(t, channels)`` (called once per chunk of new output samples) and
``close(summary)`` (called once, also after a failure or an interruption).

- :class:`McapSink` writes ``<run>/run.mcap`` (``scene.output.mcap``, default on), decimated to
  ``scene.output.log_rate``. While the run goes the file is ``run.mcap.partial`` (what a killed
  run leaves, salvaged by ``mbsrail replay``); it is renamed to ``run.mcap`` once finished, so a
  ``run.mcap`` is always complete (issue 9).
- :class:`mbsrail.recording.live.LiveSink` streams to the rerun viewer (``--live``).

Both decimate the engine's output samples to the log rate by sample index, so every chunk and
every engine keeps the same samples: those with ``round(t * output_rate) % every == 0``.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from mbsrail.core.channels import channel_names, curving_channel_names, unit_of
from mbsrail.core.coordinates import SEED_LAYOUT, Layout
from mbsrail.outputs.run_folder import json_safe
from mbsrail.recording.decimate import decimation, keep_mask
from mbsrail.recording.live import LiveSink
from mbsrail.recording.mcap_log import DEFAULT_CHUNK_SIZE, McapLogWriter
from mbsrail.recording.schema import POSE_KEYS, VEHICLE_FRAME
from mbsrail.recording.shapes import plan_of, pose_matrix, vehicle_layout, vehicle_pose
from mbsrail.scene.schema import dump_scene, provenance

MCAP_NAME = "run.mcap"
PARTIAL_SUFFIX = ".partial"
# per wheel: the creep forces X, Y, the vertical load Q and the flange force (N and Y/Q, which
# follow from these, stay in the run's timeseries.parquet)
LOGGED_WHEEL_QUANTITIES = ("X", "Y", "Q", "flange")


def logged_channels(lay: Layout = SEED_LAYOUT, curved: bool = False) -> list[str]:
    """The channels of the MCAP log of the vehicle ``lay``: the states (21 for the seed), the floor
    accelerations, per wheelset the alignment zeta, y - zeta and, per wheel, X/Y/Q and the flange force.
    ``curved`` (a curved route): also per wheelset s, kappa and cant, and the carbody's a_nc (the
    viewer places the bodies on the curve from s); straight runs log exactly what they did before."""

    skip = set() if curved else set(curving_channel_names(lay))

    def logged(c: str) -> bool:
        if c in skip:
            return False
        parts = c.split("/")
        if len(parts) == 3 and parts[1].startswith("wheel"):  # wheelset<j>/wheel<k>/<quantity>
            return parts[2] in LOGGED_WHEEL_QUANTITIES
        return not c.endswith(("/Y_sigma", "/iterations", "/not_converged"))

    return [c for c in channel_names(lay) if logged(c)]


def run_metadata(scene, every: int) -> dict[str, str]:
    prov = provenance(scene)
    return {**{k: str(v) for k, v in prov.items()},
            "log_rate_hz": repr(scene.simulation.output_rate / every),
            "output_rate_hz": repr(scene.simulation.output_rate),
            "units": json.dumps({c: unit_of(c) for c in logged_channels(vehicle_layout(scene),
                                                                        plan_of(scene) is not None)})}


class McapSink:
    """The run log: poses of the 7 bodies (``/tf``) and every channel, in one chunked MCAP file."""

    def __init__(self, scene, path: Path, chunk_size: int | None = None) -> None:
        self.scene = scene
        self.path = Path(path)  # the finished log; written as <path>.partial until close
        self.partial = self.path.with_name(self.path.name + PARTIAL_SUFFIX)
        self.every = decimation(scene)
        lay = vehicle_layout(scene)
        self.curved = plan_of(scene) is not None  # /tf also holds the frame 'vehicle' in the frame 'track'
        self.channels = logged_channels(lay, self.curved)
        self.samples = 0
        self.writer = McapLogWriter(
            self.partial, self.channels, units={c: unit_of(c) for c in self.channels}, bodies=lay.bodies,
            track_frame=self.curved,
            metadata={"run": run_metadata(scene, self.every)},
            attachments=[("scene.yaml", "application/yaml", dump_scene(scene).encode())],
            chunk_size=chunk_size or DEFAULT_CHUNK_SIZE)

        # where each of the writer's double slots comes from in [channels | poses]
        source: dict[str | tuple[str, str], int] = {c: i for i, c in enumerate(self.channels)}
        frames = (VEHICLE_FRAME, *lay.bodies) if self.curved else lay.bodies
        source.update({(b, k): len(self.channels) + i
                       for i, (b, k) in enumerate((b, k) for b in frames for k in POSE_KEYS)})
        self._columns = np.array([source[key] for key in self.writer.double_keys], dtype=np.intp)

    def write(self, t: np.ndarray, channels: dict) -> None:
        m = keep_mask(self.scene, t)
        if not m.any():
            return
        nan = np.full(m.size, np.nan)
        # channels and poses as matrices, put in the writer's column order by one gather
        mat = np.stack([channels.get(c, nan) for c in self.channels], axis=1)[m]
        named = dict(zip(self.channels, mat.T))
        pose = pose_matrix(self.scene, named)
        if self.curved:
            pose = np.concatenate([vehicle_pose(self.scene, named), pose], axis=1)
        full = np.concatenate([mat, pose], axis=1)[:, self._columns]
        self.writer.write(np.rint(np.asarray(t)[m] * 1e9).astype(np.int64), full)
        self.samples += mat.shape[0]

    def close(self, summary: dict) -> None:
        result = {k: str(summary.get(k, "")) for k in ("status", "message", "simulated_s", "wall_time_s")}
        try:
            self.writer.finish(metadata={"result": result},
                               attachments=[("summary.json", "application/json",
                                             json.dumps(json_safe(summary), indent=2).encode())])
            fd = os.open(self.partial, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        except BaseException:
            self.writer.abandon()  # the .partial stays: replay salvages its complete chunks
            raise
        os.replace(self.partial, self.path)


def make_sinks(scene, run_dir: Path, live: bool = False, pace: float | None = None, should_stop=None) -> list:
    """The run's sinks. ``live`` adds the live view paced to ``pace`` (None: unpaced), which keeps
    serving after the run until :func:`serve_after_run`; ``should_stop`` ends its waiting (Ctrl-C)."""
    sinks: list = []
    if scene.output.mcap:
        sinks.append(McapSink(scene, Path(run_dir) / MCAP_NAME))
    if live:

        sinks.append(LiveSink(scene, pace=pace, should_stop=should_stop, keep_serving=True))
    return sinks


def serve_after_run(sinks: list, should_stop) -> None:
    """Keep the live view of a finished run up until ``should_stop()`` (Ctrl-C), then end it."""
    for s in sinks:
        s = getattr(s, "sink", s)  # the stress test's wrapper
        if hasattr(s, "serve_until"):
            s.serve_until(should_stop)
