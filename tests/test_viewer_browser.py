"""The web viewer serving a replay renders in a real headless Chromium (issue 4).

``mbsrail replay LOG --web`` is started as a process; Chromium (headless, software WebGL) opens
the printed URL; a screenshot taken through the DevTools protocol after the viewer has had real
time to load is checked pixel by pixel: the 3D view (left) must show the vehicle's colours, the
plot column (right) the series colours of the layout.

Needs ``chromium`` (``.ci/run`` installs it): in CI (CI=true) a missing browser fails the test,
elsewhere it skips.
"""
from __future__ import annotations

import base64
import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
WIDTH, HEIGHT = 1600, 1000


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _kill_group(proc: subprocess.Popen) -> None:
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

    def close(self) -> None:
        self.ws.close()


def screenshot(url: str, wait_s: float, out: Path) -> np.ndarray:
    """Open ``url`` in headless Chromium, wait ``wait_s`` s of real time, return RGB pixels."""
    from matplotlib import image

    port = _free_port()
    profile = tempfile.mkdtemp(prefix="mbsrail-chromium-")
    cmd = [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--enable-unsafe-swiftshader", "--use-angle=swiftshader", f"--window-size={WIDTH},{HEIGHT}",
           f"--user-data-dir={profile}", "--remote-debugging-address=127.0.0.1", f"--remote-debugging-port={port}",
           "about:blank"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        end = time.monotonic() + 30
        targets = []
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
            dt.call("Emulation.setDeviceMetricsOverride", width=WIDTH, height=HEIGHT, deviceScaleFactor=1, mobile=False)
            dt.call("Page.enable")
            dt.call("Page.navigate", url=url)
            time.sleep(wait_s)  # real time: the wasm viewer loads and renders in real time
            png = base64.b64decode(dt.call("Page.captureScreenshot", format="png")["data"])
        finally:
            dt.close()
        out.write_bytes(png)
        rgb = image.imread(io.BytesIO(png), format="png")[..., :3]
        return (rgb * 255).round().astype(np.int16)
    finally:
        _kill_group(proc)
        shutil.rmtree(profile, ignore_errors=True)


def colour_pixels(img: np.ndarray, colour, tol: int = 40) -> int:
    """Pixels within ``tol`` (per channel) of ``colour``."""
    return int(np.all(np.abs(img - np.asarray(colour, dtype=np.int16)) <= tol, axis=-1).sum())


def saturated_hue_pixels(img: np.ndarray, colour, min_sat: int = 60) -> int:
    """Pixels whose dominant-channel pattern matches a (shaded) colour: the 3D view lights
    surfaces, so compare the normalised colour, not the exact value."""
    c = np.asarray(colour, dtype=np.float64)
    c = c / np.linalg.norm(c)
    v = img.astype(np.float64)
    norm = np.linalg.norm(v, axis=-1)
    sat = v.max(axis=-1) - v.min(axis=-1)
    cos = (v @ c) / np.maximum(norm, 1e-9)
    return int(((cos > 0.985) & (sat >= min_sat) & (norm > 60)).sum())


@pytest.mark.slow
def test_web_viewer_renders_replay(tmp_path):
    if _chromium() is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("chromium is not installed (.ci/run installs it with apt-get install chromium)")
        pytest.skip("chromium not installed")
    from mbsrail.recording.layout import BODY_COLORS, FLOOR_COLORS, WHEELSET_COLORS
    from mbsrail.run import main as run_main

    run_dir = tmp_path / "hunt"
    assert run_main(["scenes/hunting.yaml", "--set", "simulation.duration=4", "--set", "simulation.transient=1",
                     "--set", "output.figure=false", "--out", str(run_dir), "--quiet"]) == 0
    web_port = _free_port()
    replay = subprocess.Popen(
        [sys.executable, "-m", "mbsrail.commands.replay", str(run_dir / "run.mcap"), "--web", "--port", str(web_port),
         "--serve-seconds", "240"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        url, lines, end = None, [], time.monotonic() + 90
        while time.monotonic() < end and url is None:
            line = replay.stdout.readline()
            if not line:
                break
            lines.append(line)
            m = re.search(r"open (http://127\.0\.0\.1:\d+/\S+)", line)
            url = m.group(1) if m else None
        assert url, "replay printed no viewer URL:\n" + "".join(lines)
        assert f"127.0.0.1:{web_port}" in url
        img = screenshot(url, wait_s=float(os.environ.get("MBSRAIL_BROWSER_WAIT", "35")),
                         out=tmp_path / "viewer.png")
    finally:
        _kill_group(replay)
    if os.environ.get("MBSRAIL_KEEP_SCREENSHOT"):  # a copy to look at: MBSRAIL_KEEP_SCREENSHOT=path.png
        shutil.copy(tmp_path / "viewer.png", os.environ["MBSRAIL_KEEP_SCREENSHOT"])

    h, w, _ = img.shape
    left = img[int(0.08 * h):int(0.80 * h), :int(0.58 * w)]
    right = img[int(0.05 * h):int(0.95 * h), int(0.62 * w):]
    # the 3D view: the carbody, bogie frames and wheelsets in their (shaded) colours
    counts_3d = {k: saturated_hue_pixels(left, c) for k, c in BODY_COLORS.items()}
    # the plots: line pixels of the floor-acceleration and wheelset series colours
    counts_plot = {f"floor{i}": colour_pixels(right, c) for i, c in enumerate(FLOOR_COLORS)}
    counts_plot.update({f"ws{j + 1}": colour_pixels(right, c) for j, c in enumerate(WHEELSET_COLORS)})
    report = f"3D view pixels {counts_3d}; plot pixels {counts_plot}; screenshot {tmp_path / 'viewer.png'}"
    print(report)
    assert img.std() > 10, "blank screenshot: " + report
    assert counts_3d["carbody"] > 2000, "no carbody in the 3D view: " + report
    assert counts_3d["wheelset"] > 100, "no wheelsets in the 3D view: " + report
    assert sum(v > 150 for v in counts_plot.values()) >= 4, "plots look empty: " + report
