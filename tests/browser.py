"""Headless Chromium for the browser tests: launch, the DevTools protocol, screenshots and
JavaScript evaluation. Needs ``chromium`` (``.ci/run`` installs it): in CI (CI=true) a missing
browser fails the test (:func:`require_chromium`), elsewhere it skips."""
from __future__ import annotations

import base64
import contextlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import time
import urllib.request
from collections.abc import Iterator

import numpy as np
import pytest

WIDTH, HEIGHT = 1600, 1000


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def require_chromium() -> str:
    path = chromium()
    if path is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("chromium is not installed (.ci/run installs it with apt-get install chromium)")
        pytest.skip("chromium not installed")
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def kill_group(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=10)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        pass


class DevTools:
    """A minimal Chrome DevTools protocol client over one page's websocket."""

    def __init__(self, ws_url: str) -> None:
        import websocket

        self.ws = websocket.create_connection(ws_url, timeout=60, suppress_origin=True)
        self.next_id = 0

    def call(self, method: str, **params) -> dict:
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})

    def evaluate(self, expression: str):
        """The JSON value of a JavaScript expression in the page (promises awaited)."""
        r = self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in r:
            raise RuntimeError(f"{expression}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def screenshot(self) -> bytes:
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])

    def close(self) -> None:
        self.ws.close()


@contextlib.contextmanager
def browser(width: int = WIDTH, height: int = HEIGHT) -> Iterator[DevTools]:
    """A headless Chromium on a free local port, its first page's DevTools client yielded."""
    port = free_port()
    profile = tempfile.mkdtemp(prefix="mbsrail-chromium-")
    cmd = [require_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--enable-unsafe-swiftshader", "--use-angle=swiftshader", f"--window-size={width},{height}",
           f"--user-data-dir={profile}", "--remote-debugging-address=127.0.0.1", f"--remote-debugging-port={port}",
           "about:blank"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        end = time.monotonic() + 30
        targets: list = []
        while time.monotonic() < end:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=2) as r:
                    targets = [t for t in json.load(r) if t.get("type") == "page"]
                if targets:
                    break
            except OSError:
                pass
            time.sleep(0.3)
        assert targets, "Chromium's DevTools endpoint did not come up"
        dt = DevTools(targets[0]["webSocketDebuggerUrl"])
        try:
            dt.call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1, mobile=False)
            dt.call("Page.enable")
            yield dt
        finally:
            dt.close()
    finally:
        kill_group(proc)
        shutil.rmtree(profile, ignore_errors=True)


def open_page(dt: DevTools, url: str, timeout_s: float = 30.0) -> None:
    """Navigate and wait until the document has loaded (images decoded)."""
    dt.call("Page.navigate", url=url)
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if dt.evaluate("document.readyState") == "complete":
            return
        time.sleep(0.1)
    raise AssertionError(f"{url} did not finish loading in {timeout_s} s")


def png_pixels(png: bytes) -> np.ndarray:
    """A screenshot as an (h, w, 3) int16 RGB array."""
    import io

    from matplotlib import image

    rgb = image.imread(io.BytesIO(png), format="png")[..., :3]
    return (rgb * 255).round().astype(np.int16)


def hue_mask(img: np.ndarray, colour, min_sat: int = 60) -> np.ndarray:
    """Pixels whose dominant-channel pattern matches a (shaded) colour: the 3D view lights
    surfaces, so compare the normalised colour, not the exact value."""
    c = np.asarray(colour, dtype=np.float64)
    c = c / np.linalg.norm(c)
    v = img.astype(np.float64)
    norm = np.linalg.norm(v, axis=-1)
    sat = v.max(axis=-1) - v.min(axis=-1)
    cos = (v @ c) / np.maximum(norm, 1e-9)
    return (cos > 0.985) & (sat >= min_sat) & (norm > 60)


def printed_url(stream, pattern: str, timeout_s: float) -> tuple[str | None, list[str]]:
    """The URL a server process prints: group 1 of the first line of ``stream`` matching
    ``pattern``, read for up to ``timeout_s`` (or until the stream ends); and the lines read."""
    lines: list[str] = []
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        line = stream.readline()
        if not line:
            break
        lines.append(line)
        m = re.search(pattern, line)
        if m:
            return m.group(1), lines
    return None, lines
