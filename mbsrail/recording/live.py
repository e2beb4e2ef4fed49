"""Live view: a rerun viewer process on 127.0.0.1 and the sink that streams a run to it.

:class:`ViewerServer` starts the rerun binary that ships in the rerun-sdk wheel in its own
process group: ``--serve-web`` (gRPC proxy + embedded web viewer, both bound to 127.0.0.1 with
``--bind``; ``rr.serve_web_viewer`` would bind 0.0.0.0) or, where a display exists and the web
viewer is not asked for, the native viewer. :meth:`ViewerServer.stop` ends the whole process
group; it is also registered with :mod:`atexit`.

:class:`LiveSink` hands each chunk of output samples, decimated to ``output.log_rate``, to a child
process that logs it with one ``send_columns`` per entity, so the simulation does not wait for
the SDK or the viewer. Given a ``pace`` it hands each chunk over in pieces, each when the wall
clock has caught up with its simulated time (:mod:`.pace`), and with ``keep_serving`` the viewer
stays up after the run until :meth:`LiveSink.serve_until` returns (the command line: Ctrl-C).
"""
from __future__ import annotations

import atexit
import multiprocessing as mp
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from urllib.parse import quote

import numpy as np

from mbsrail.model import build_alignment
from mbsrail.recording.blueprint import APP_ID, blueprint, default_magnify, log_motion, log_plots, log_static
from mbsrail.recording.decimate import keep_mask
from mbsrail.recording.pace import Pacer
from mbsrail.recording.shapes import vehicle_layout
from mbsrail.scene.schema import scene_dict, scene_from_dict

HOST = "127.0.0.1"


def free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def rerun_binary() -> str:
    import rerun_cli  # lazy: only where the viewer binary is located

    path = Path(rerun_cli.__file__).parent / "rerun"
    return str(path) if path.is_file() else "rerun"


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or sys.platform in ("darwin", "win32")


def _wait_listening(port: int, proc: subprocess.Popen, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise RuntimeError(f"the rerun viewer exited at start (code {proc.returncode})")
        with socket.socket() as s:
            if s.connect_ex((HOST, port)) == 0:
                return
        time.sleep(0.1)
    raise RuntimeError(f"the rerun viewer did not listen on {HOST}:{port} within {timeout:g} s")


class ViewerServer:
    """A rerun viewer/server process bound to 127.0.0.1."""

    def __init__(self, web: bool | None = None, grpc_port: int | None = None, web_port: int | None = None,
                 files: list[str] | None = None, log_path: Path | None = None) -> None:
        self.web = (not has_display()) if web is None else web
        self.grpc_port = grpc_port or free_port()
        self.web_port = (web_port or free_port()) if self.web else None
        cmd = [rerun_binary(), "--bind", HOST, "--port", str(self.grpc_port)]
        if self.web:
            cmd += ["--serve-web", "--web-viewer-port", str(self.web_port), "--server-memory-limit", "1GB"]
        else:
            cmd += ["--expect-data-soon"]
        cmd += list(files or [])
        self._log = open(log_path, "ab") if log_path else subprocess.DEVNULL
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=self._log, stderr=self._log,
                                     start_new_session=True)
        atexit.register(self.stop)
        try:
            port = self.web_port if self.web else self.grpc_port
            assert port is not None  # web_port is set when web is
            _wait_listening(port, self.proc, 20.0)
            if self.web:
                _wait_listening(self.grpc_port, self.proc, 20.0)
        except Exception:
            self.stop()
            raise

    def serve_until(self, should_stop: Callable[[], bool], seconds: float | None = None) -> None:
        """Keep serving until ``should_stop()``, ``seconds`` have passed or the viewer exits."""
        end = None if seconds is None else time.monotonic() + seconds
        while (end is None or time.monotonic() < end) and self.proc.poll() is None and not should_stop():
            time.sleep(0.2)

    @property
    def proxy_url(self) -> str:
        return f"rerun+http://{HOST}:{self.grpc_port}/proxy"

    @property
    def viewer_url(self) -> str | None:
        if not self.web:
            return None
        return f"http://{HOST}:{self.web_port}/?url={quote(self.proxy_url, safe='')}"

    def stop(self) -> None:
        proc = getattr(self, "proc", None)
        if proc is None or proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5)
        except ProcessLookupError:
            pass
        finally:
            # the group may hold a child that outlived the leader
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            if hasattr(self._log, "close"):
                self._log.close()
            atexit.unregister(self.stop)


class LiveSink:
    """Streams a run to a rerun viewer while it simulates (``python -m mbsrail.run SCENE --live``).

    The rerun logging (a few hundred microseconds per logged sample in the SDK) runs in a child
    process fed through a queue, so the simulation only pays for putting each chunk on the queue:
    its speed is unaffected. If the viewer side falls far behind, chunks are dropped (and
    counted) rather than slowing the run. The child is started with multiprocessing's 'spawn', so
    a script that creates a LiveSink needs the usual ``if __name__ == "__main__":`` guard.

    ``pace`` (simulated seconds per wall second, None: as fast as it computes) holds each chunk
    back until a person can watch it; ``should_stop`` ends the waiting at once (Ctrl-C). With
    ``keep_serving`` the viewer outlives :meth:`close` (unless the run was interrupted) until
    :meth:`serve_until`. ``note`` is shown in the viewer's note panel."""

    def __init__(self, scene, magnify: float | None = None, web: bool | None = None,
                 announce=print, pace: float | None = None, should_stop: Callable[[], bool] | None = None,
                 keep_serving: bool = False, note: str = "live run", web_port: int | None = None) -> None:
        self.scene = scene
        self.magnify = default_magnify(scene) if magnify is None else magnify
        self.dropped = 0
        self.pacer = None if pace is None else Pacer(pace, should_stop)
        self.keep_serving = keep_serving
        self.announce = announce
        self.server = ViewerServer(web=web, web_port=web_port)
        try:
            ctx = mp.get_context("spawn")  # no inherited numba/Exudyn state in the child
            self.queue = ctx.Queue(maxsize=256)
            self.proc = ctx.Process(target=_live_logger, name="mbsrail-live", daemon=True,
                                    args=(scene_dict(scene), self.server.proxy_url, self.magnify, self.queue, note))
            self.proc.start()
        except Exception:
            self.server.stop()
            raise
        if self.server.web:
            announce(f"live view: open {self.server.viewer_url}", file=sys.stderr, flush=True)
        else:
            announce("live view: native rerun viewer", file=sys.stderr, flush=True)

    def write(self, t: np.ndarray, channels: dict) -> None:
        m = keep_mask(self.scene, t)
        if not m.any():
            return
        names = tuple(channels)
        # one matrix per chunk: pickling 88 small arrays would cost the run more than the matrix
        tm = np.asarray(t)[m]
        mat = np.stack([np.asarray(channels[k])[m] for k in names], axis=1)
        for piece in (self.pacer.pieces(tm) if self.pacer is not None else [slice(None)]):
            try:
                self.queue.put_nowait((tm[piece], names, mat[piece]))
            except queue.Full:
                self.dropped += 1

    def close(self, summary: dict) -> None:
        try:
            try:
                self.queue.put(None, timeout=5.0)
            except Exception:
                pass
            self.proc.join(timeout=60.0)  # the child flushes what it has to the viewer
            if self.proc.is_alive():
                self.proc.terminate()
                self.proc.join(timeout=5.0)
            if self.proc.exitcode != 0:  # nobody reads the pipe any more: do not wait for it at exit
                self.queue.cancel_join_thread()
            self.queue.close()
            if self.proc.exitcode not in (0, None):
                print(f"warning: the live logger ended with code {self.proc.exitcode}", file=sys.stderr)
            if self.dropped and self.proc.exitcode == 0:
                print(f"live view: {self.dropped} chunks were dropped (the viewer fell behind)", file=sys.stderr)
        finally:
            if not self.keep_serving or summary.get("status") == "interrupted":
                self.server.stop()

    def serve_until(self, should_stop: Callable[[], bool], seconds: float | None = None,
                    done: str = "live view: the run is over") -> None:
        """After the run (``keep_serving``): say so, serve until ``should_stop()`` (or ``seconds``
        or the viewer exits), then stop the viewer."""
        try:
            if self.server.proc.poll() is None and not should_stop():
                where = f"open {self.server.viewer_url}" if self.server.web else "native rerun viewer"
                self.announce(f"{done}; still serving, {where}  (Ctrl-C to stop)", file=sys.stderr, flush=True)
                self.server.serve_until(should_stop, seconds)
        finally:
            self.server.stop()


def play_paced(scene, t: np.ndarray, channels: dict, pace: float, should_stop: Callable[[], bool],
               magnify: float | None = None, web: bool | None = None, web_port: int | None = None,
               note: str = "replay", serve_seconds: float | None = None) -> None:
    """``mbsrail replay --pace``: stream a logged run to a viewer as the live view does, paced,
    then keep serving until ``should_stop()`` (Ctrl-C), ``serve_seconds`` or the viewer exits."""
    sink = LiveSink(scene, magnify, web, pace=pace, should_stop=should_stop, keep_serving=True, note=note,
                    web_port=web_port)
    status = "interrupted"
    try:
        # one-second chunks of simulated time, as a run hands them over
        bounds = np.searchsorted(t, np.arange(t[0], t[-1], 1.0)[1:]) if t.size else np.zeros(0, dtype=np.intp)
        for part in np.split(np.arange(t.size), bounds):
            if should_stop():
                break
            if part.size:
                sink.write(t[part], {k: v[part] for k, v in channels.items()})
        else:
            status = "ok"
    finally:
        sink.close({"status": status})
    sink.serve_until(should_stop, serve_seconds, done="replay: played to the end")


def _live_logger(scene_data: dict, url: str, magnify: float, q, note: str = "live run") -> None:
    """The child process of :class:`LiveSink`: log queued chunks to the viewer until ``None``."""

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the run, which closes us
    import rerun as rr  # lazy: rerun 1.8 s at import (tools/import_costs.py)


    scene = scene_from_dict(scene_data)
    track, _ = build_alignment(scene)  # the rails follow the alignment
    rec = rr.RecordingStream(APP_ID, recording_id=str(uuid.uuid4()))
    rec.set_sinks(rr.GrpcSink(url=url), default_blueprint=blueprint(magnify))
    log_static(rec, scene, magnify, note=note)
    parent = os.getppid()

    def watchdog() -> None:  # a parent killed mid-put leaves us blocked in the pipe: leave too
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(0)


    threading.Thread(target=watchdog, daemon=True).start()
    while True:
        try:
            item = q.get(timeout=1.0)
        except queue.Empty:
            if os.getppid() != parent:  # the run died without closing us
                break
            continue
        if item is None:
            break
        t, names, mat = item
        ch = dict(zip(names, mat.T))
        log_plots(rec, t, ch, vehicle_layout(scene))
        log_motion(rec, scene, t, ch, magnify, track=track)
    rec.flush(timeout_sec=30.0)
    rec.disconnect()
