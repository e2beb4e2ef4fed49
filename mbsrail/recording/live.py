"""Live view: a rerun viewer process on 127.0.0.1 and the sink that streams a run to it.

:class:`ViewerServer` starts the rerun binary that ships in the rerun-sdk wheel in its own
process group: ``--serve-web`` (gRPC proxy + embedded web viewer, both bound to 127.0.0.1 with
``--bind``; ``rr.serve_web_viewer`` would bind 0.0.0.0) or, where a display exists and the web
viewer is not asked for, the native viewer. :meth:`ViewerServer.stop` ends the whole process
group; it is also registered with :mod:`atexit`.

:class:`LiveSink` hands each chunk of output samples, decimated to ``output.log_rate``, to a child
process that logs it with one ``send_columns`` per entity, so the simulation does not wait for
the SDK or the viewer.
"""
from __future__ import annotations

import atexit
import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path
from urllib.parse import quote

import numpy as np

HOST = "127.0.0.1"


def free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def rerun_binary() -> str:
    import rerun_cli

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
    a script that creates a LiveSink needs the usual ``if __name__ == "__main__":`` guard."""

    def __init__(self, scene, magnify: float | None = None, web: bool | None = None,
                 announce=print) -> None:
        import multiprocessing as mp

        from ..scene import scene_dict
        from .layout import DEFAULT_MAGNIFY

        self.scene = scene
        self.magnify = DEFAULT_MAGNIFY if magnify is None else magnify
        self.dropped = 0
        self.server = ViewerServer(web=web)
        try:
            ctx = mp.get_context("spawn")  # no inherited numba/Exudyn state in the child
            self.queue = ctx.Queue(maxsize=256)
            self.proc = ctx.Process(target=_live_logger, name="mbsrail-live", daemon=True,
                                    args=(scene_dict(scene), self.server.proxy_url, self.magnify, self.queue))
            self.proc.start()
        except Exception:
            self.server.stop()
            raise
        if self.server.web:
            announce(f"live view: open {self.server.viewer_url}", file=sys.stderr, flush=True)
        else:
            announce("live view: native rerun viewer", file=sys.stderr, flush=True)

    def write(self, t: np.ndarray, channels: dict) -> None:
        import queue

        from .decimate import keep_mask

        m = keep_mask(self.scene, t)
        if not m.any():
            return
        names = tuple(channels)
        # one matrix per chunk: pickling 88 small arrays would cost the run more than the matrix
        item = (np.asarray(t)[m], names, np.stack([np.asarray(channels[k])[m] for k in names], axis=1))
        try:
            self.queue.put_nowait(item)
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
            self.server.stop()


def _live_logger(scene_data: dict, url: str, magnify: float, q) -> None:
    """The child process of :class:`LiveSink`: log queued chunks to the viewer until ``None``."""
    import queue

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the run, which closes us
    import rerun as rr

    from ..model import build_alignment
    from ..scene import scene_from_dict
    from .geometry import vehicle_layout
    from .layout import APP_ID, blueprint, log_motion, log_plots, log_static

    scene = scene_from_dict(scene_data)
    track, _ = build_alignment(scene)  # the rails follow the alignment
    rec = rr.RecordingStream(APP_ID, recording_id=str(uuid.uuid4()))
    rec.set_sinks(rr.GrpcSink(url=url), default_blueprint=blueprint(magnify))
    log_static(rec, scene, magnify, note="live run")
    parent = os.getppid()

    def watchdog() -> None:  # a parent killed mid-put leaves us blocked in the pipe: leave too
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(0)

    import threading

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
