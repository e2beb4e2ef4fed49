"""``mbsrail replay logs/<run>/run.mcap [--web] [--rrd FILE] [--magnify K]``

Opens a run log in the rerun viewer with the layout of the live view (:mod:`.recording.layout`):
rerun's own MCAP import of the file, with lenses that turn the logged fields into plotted
``Scalars``, plus the vehicle geometry and the magnified poses computed from the logged channels.

- no option: the native viewer where a display exists, else the web viewer (as ``--web``)
- ``--web``: serve rerun's embedded web viewer on 127.0.0.1, print its URL, run until Ctrl-C
  (or ``--serve-seconds``)
- ``--rrd FILE``: write a .rrd (with the layout) instead of viewing; with ``--web`` both
- ``--pace X``: play the log back to the viewer at X simulated seconds per wall second (1 real
  time, 0.25 slow motion) with the live view's plots (:func:`..recording.live.play_paced`), then
  serve until Ctrl-C (exit 0); not with ``--rrd``, and it needs the log's scene

A log whose writer was killed is salvaged: every complete chunk is read, and what was lost is
said on stderr (given a run folder without ``run.mcap``, the ``run.mcap.partial`` a killed run
left is used). A file without the MCAP magic bytes is refused as "not an MCAP file". The .rrd
is written under a temporary name and renamed when complete. Exit codes: 0 done, 2 no such
file / not a run log, 3 the .rrd could not be written, 130 interrupted before the .rrd was complete.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
import uuid
from pathlib import Path

from mbsrail.commands import kit
from mbsrail.core.channels import channel_names
from mbsrail.core.coordinates import SEED_LAYOUT
from mbsrail.errors import InputError
from mbsrail.outputs.run_folder import temporary_name
from mbsrail.recording.pace import pace_value
from mbsrail.scene.schema import SceneError, scene_from_dict


def build_parser(prog: str) -> argparse.ArgumentParser:
    p = kit.parser(prog, "Open a run's MCAP log in the rerun viewer.", "logs/ref-20250101-120000 --rrd ref.rrd",
                   scene=None, overrides=None, out=None, quiet=None)
    p.add_argument("log", type=Path, help="logs/<run>/run.mcap (or the run folder)")
    p.add_argument("--web", action="store_true", help="serve the web viewer on 127.0.0.1 and print its URL")
    p.add_argument("--rrd", type=Path, default=None, metavar="FILE", help="write a .rrd with the layout")
    p.add_argument("--magnify", type=float, default=None, help="magnification of lateral motion in the 3D view")
    p.add_argument("--port", type=int, default=None, help="web viewer port (default: a free one)")
    p.add_argument("--pace", type=pace_value, default=None, metavar="X",
                   help="play back at X simulated seconds per wall second (1 real time, 0.25 slow motion)")
    p.add_argument("--serve-seconds", type=float, default=None, help=argparse.SUPPRESS)
    return p


def load(path: Path):
    """(LogData, Scene or None, alignment grid or None) of a run log."""
    from mbsrail.model import build_model  # lazy: numba's compiled model, after the input checks
    from mbsrail.recording.mcap_log import (  # lazy: mcap (0.4 s), after the input checks
        read_log,
    )

    log = read_log(path)
    scene = track = None
    if log.scene is not None:
        try:
            scene = scene_from_dict(log.scene, source=f"{path} (scene.yaml attachment)")
        except SceneError:
            # e.g. a measured alignment file that is not on this machine: drop it, keep the geometry
            data = dict(log.scene)
            data["track"] = {**data.get("track", {}), "irregularity": {"spectrum": "none"}}
            scene = scene_from_dict(data)
        else:
            try:

                track = build_model(scene).track
            except Exception:  # the rails then follow the wheelsets' logged alignment
                track = None
    return log, scene, track


def send(rec, path: Path, log, scene, track, magnify: float) -> None:
    """Everything of one replay into a recording stream."""
    import rerun as rr  # lazy: rerun 1.8 s at import (tools/import_costs.py)
    from rerun.chunk import McapReader  # lazy: rerun.chunk 1.1 s at import (tools/import_costs.py)

    from mbsrail.recording.blueprint import (  # lazy: numba's compiled model, after the input checks
        log_motion,
        log_static,
        replay_lenses,
    )
    from mbsrail.recording.shapes import (  # lazy: numba's compiled model, after the input checks
        vehicle_layout,
    )


    stream = McapReader(path, timeline_type="duration", recover=not log.salvage.complete).stream()
    lay = vehicle_layout(scene) if scene is not None else SEED_LAYOUT  # the log's vehicle
    rr.send_chunks(replay_lenses(stream, channel_names(lay), lay), recording=rec)
    if scene is not None:
        note = "" if log.salvage.complete else "**Salvaged log:** " + log.salvage.describe(log)
        log_static(rec, scene, magnify, note=note)
        log_motion(rec, scene, log.t, log.channels, magnify, track=track)


def _check_paths(log: Path, rrd: Path | None) -> Path:
    """The log to read (a run folder gives its run.mcap, or the run.mcap.partial a killed run
    left), after checking it is an MCAP file and that ``rrd`` can be written (issue 9)."""
    from mbsrail.recording.mcap_log import (  # lazy: mcap (0.4 s), after the input checks
        NotMcapError,
        check_magic,
    )

    path = log
    if log.is_dir() and log.suffix == ".mcap":
        raise InputError(f"'{log}' is a folder, not a run log")
    if log.is_dir():
        path = log / "run.mcap"
        if not path.is_file() and (log / "run.mcap.partial").is_file():
            path = log / "run.mcap.partial"
            print(f"the run in {log} did not finish its log: salvaging {path.name}", file=sys.stderr)
    if path.is_dir():
        raise InputError(f"'{path}' is a folder, not a run log")
    if not path.is_file():
        hint = f" (the run folder {log} has no run.mcap)" if log.is_dir() else ""
        raise InputError(f"no such log '{path}'{hint}")
    try:
        check_magic(path)
    except NotMcapError as exc:
        raise InputError(f"'{path}' is {exc}") from None
    except OSError as exc:
        raise InputError(f"cannot read '{path}': {exc.strerror or exc}") from None
    if rrd is not None:
        if rrd.is_dir():
            raise InputError(f"--rrd {rrd}: is a folder; give a file name, e.g. {rrd / 'run.rrd'}")
        if rrd.exists() and rrd.resolve() == path.resolve():
            raise InputError(f"--rrd {rrd}: is the log being replayed; give another file name")
        parent = rrd.parent
        blocker = next((p for p in [parent, *parent.parents] if p.exists()), None)
        if blocker is not None and not blocker.is_dir():
            raise InputError(f"--rrd {rrd}: '{blocker}' is a file, so no folder can be made below it")
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"--rrd {rrd}: cannot create its folder: {exc.strerror or exc}") from None
        if not os.access(parent, os.W_OK):
            raise InputError(f"--rrd {rrd}: the folder {parent} is not writable")
    return path


def _play_paced(args, log, scene, magnify: float, stop: kit.StopFlag) -> int:
    from mbsrail.recording.live import (  # lazy: numba's compiled model, after the input checks
        play_paced,
    )
    if scene is None or log.t.size == 0:
        raise InputError(f"--pace: '{args.log}' holds no {'scene' if scene is None else 'samples'} to play back; "
                         "replay it without --pace")
    note = "replay" if log.salvage.complete else "**Salvaged log:** " + log.salvage.describe(log)
    play_paced(scene, log.t, log.channels, args.pace, stop, magnify, web=args.web or None, web_port=args.port,
               note=note, serve_seconds=args.serve_seconds)
    return kit.EXIT_OK  # as below: Ctrl-C is the way to end the viewing


def main(argv: list[str] | None = None, prog: str = "mbsrail replay") -> int:
    args = build_parser(prog).parse_args(argv)
    return kit.execute("replay", lambda work: _main(args, work.stop))


def _main(args, stop: kit.StopFlag) -> int:
    from mbsrail.recording.blueprint import (  # lazy: numba's compiled model, after the input checks
        APP_ID,
        blueprint,
        default_magnify,
    )
    from mbsrail.recording.live import (  # lazy: numba's compiled model, after the input checks
        ViewerServer,
        has_display,
    )
    if args.magnify is not None and not (math.isfinite(args.magnify) and 0 < args.magnify <= 1e6):
        raise InputError(f"--magnify must be a finite number > 0 and <= 1e6 (got {args.magnify})")
    if args.pace is not None and args.rrd is not None:
        raise InputError("--pace plays the log back in the viewer, --rrd writes a file: give one of them")
    try:
        path = _check_paths(args.log, args.rrd)
    except OSError as exc:  # a path the file system refuses (too long, no permission ...)
        name = str(exc.filename or args.log)
        shown = name if len(name) <= 200 else f"{name[:200]}... ({len(name) - 200} more characters)"
        raise InputError(f"cannot use '{shown}': {exc.strerror or exc}") from None
    import rerun as rr  # lazy: rerun 1.8 s at import (tools/import_costs.py)


    try:
        log, scene, track = load(path)
    except Exception as exc:  # noqa: BLE001 - whatever the reader met, the file is not a usable log
        raise InputError(f"'{path}' is not a readable run log: {exc}") from None
    print(log.salvage.describe(log), file=sys.stderr if not log.salvage.complete else sys.stdout, flush=True)
    if log.t.size == 0 and scene is None:
        raise InputError(f"'{path}' holds nothing to replay (no samples, no scene)")
    if scene is None:
        print("warning: the log holds no scene: plots only, no 3D view", file=sys.stderr)
    magnify = default_magnify(scene) if args.magnify is None else args.magnify
    if args.pace is not None:
        return _play_paced(args, log, scene, magnify, stop)

    view = args.web or args.rrd is None
    web = args.web or not has_display()
    server = None
    rec = rr.RecordingStream(APP_ID, recording_id=str(uuid.uuid4()))
    sinks = []
    tmp = None if args.rrd is None else temporary_name(args.rrd)
    if tmp is not None:
        sinks.append(rr.FileSink(str(tmp)))
    try:
        with stop.interruptible():  # rerun's calls block: a signal ends them at once
            if view:
                server = ViewerServer(web=web, web_port=args.port)
                sinks.append(rr.GrpcSink(url=server.proxy_url))
            rec.set_sinks(*sinks, default_blueprint=blueprint(magnify))
            try:
                send(rec, path, log, scene, track, magnify)
            except (ValueError, OSError, RuntimeError) as exc:  # rerun's MCAP import refused the file
                raise InputError(f"rerun could not import '{path}': {exc}") from None
            rec.flush(timeout_sec=60.0)
        if tmp is not None:
            rec.disconnect()
            os.replace(tmp, args.rrd)
            tmp = None
            print(f"wrote {args.rrd}", flush=True)
        if server is not None:
            if server.web:
                print(f"replay: open {server.viewer_url}  (Ctrl-C to stop)", flush=True)
            else:
                print("replay: native rerun viewer (Ctrl-C or close the viewer to stop)", flush=True)
            end = None if args.serve_seconds is None else time.monotonic() + args.serve_seconds
            while (end is None or time.monotonic() < end) and server.proc.poll() is None and not stop():
                time.sleep(0.2)
    finally:
        try:
            rec.flush(timeout_sec=10.0)
            rec.disconnect()
        finally:
            if server is not None:
                server.stop()
            if tmp is not None:
                Path(tmp).unlink(missing_ok=True)
    return kit.EXIT_OK  # a viewer stopped by Ctrl-C is the way to end it: done


if __name__ == "__main__":
    from mbsrail.core.process import exit_command

    exit_command(main())
