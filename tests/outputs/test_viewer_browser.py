"""The web viewer serving a replay renders in a real headless Chromium (issue 4).

``mbsrail replay LOG --web`` is started as a process; Chromium (headless, software WebGL) opens
the printed URL; a screenshot taken through the DevTools protocol after the viewer has had real
time to load is checked pixel by pixel: the 3D view (left) must show the vehicle's colours, the
plot column (right) the series colours of the layout.

Needs ``chromium`` (``.ci/run`` installs it): in CI (CI=true) a missing browser fails the test,
elsewhere it skips.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from browser import HEIGHT, WIDTH, browser, free_port, hue_mask, kill_group, png_pixels, printed_url, require_chromium

ROOT = Path(__file__).resolve().parents[2]


def screenshot_until(url: str, ready, timeout_s: float, out: Path) -> np.ndarray:
    """Open ``url`` in headless Chromium and take a screenshot every 3 s until ``ready(pixels)``
    or ``timeout_s`` of real time; the last one is written to ``out`` and returned. The wasm
    viewer loads and renders in real time, slower on a loaded machine: waiting for the picture,
    not for a fixed time, keeps the test from depending on the machine's load."""
    with browser(WIDTH, HEIGHT) as dt:
        dt.call("Page.navigate", url=url)
        end = time.monotonic() + timeout_s
        while True:
            time.sleep(3.0)
            img = png_pixels(png := dt.screenshot())
            if ready(img) or time.monotonic() > end:
                break
    out.write_bytes(png)
    return img


def colour_pixels(img: np.ndarray, colour, tol: int = 40) -> int:
    """Pixels within ``tol`` (per channel) of ``colour``."""
    return int(np.all(np.abs(img - np.asarray(colour, dtype=np.int16)) <= tol, axis=-1).sum())


def saturated_hue_pixels(img: np.ndarray, colour, min_sat: int = 60) -> int:
    return int(hue_mask(img, colour, min_sat).sum())


@pytest.mark.slow
def test_web_viewer_renders_replay(tmp_path):
    require_chromium()
    from mbsrail.run import main as run_main

    run_dir = tmp_path / "hunt"
    assert run_main(["scenes/hunting.yaml", "--set", "simulation.duration=4", "--set", "simulation.transient=1",
                     "--set", "output.figure=false", "--out", str(run_dir), "--quiet"]) == 0
    web_port = free_port()
    replay = subprocess.Popen(
        [sys.executable, "-m", "mbsrail.commands.replay", str(run_dir / "run.mcap"), "--web", "--port", str(web_port),
         "--serve-seconds", "300"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        url, lines = printed_url(replay.stdout, r"open (http://127\.0\.0\.1:\d+/\S+)", 90)
        assert url, "replay printed no viewer URL:\n" + "".join(lines)
        assert f"127.0.0.1:{web_port}" in url
        img = screenshot_until(url, lambda im: _rendered(_counts(im)),
                               timeout_s=float(os.environ.get("MBSRAIL_BROWSER_WAIT", "180")),
                               out=tmp_path / "viewer.png")
    finally:
        kill_group(replay)
    if os.environ.get("MBSRAIL_KEEP_SCREENSHOT"):  # a copy to look at: MBSRAIL_KEEP_SCREENSHOT=path.png
        shutil.copy(tmp_path / "viewer.png", os.environ["MBSRAIL_KEEP_SCREENSHOT"])

    counts_3d, counts_plot = _counts(img)
    report = f"3D view pixels {counts_3d}; plot pixels {counts_plot}; screenshot {tmp_path / 'viewer.png'}"
    print(report)
    assert img.std() > 10, "blank screenshot: " + report
    assert counts_3d["carbody"] > 2000, "no carbody in the 3D view: " + report
    assert counts_3d["wheelset"] > 100, "no wheelsets in the 3D view: " + report
    assert sum(v > 150 for v in counts_plot.values()) >= 4, "plots look empty: " + report


def _counts(img: np.ndarray) -> tuple[dict[str, int], dict[str, int]]:
    """(3D view pixels per body colour, plot pixels per series colour) of a viewer screenshot."""
    from mbsrail.recording.blueprint import BODY_COLORS, FLOOR_COLORS, WHEELSET_COLORS

    h, w, _ = img.shape
    left = img[int(0.08 * h):int(0.80 * h), :int(0.58 * w)]
    right = img[int(0.05 * h):int(0.95 * h), int(0.62 * w):]
    # the 3D view: the carbody, bogie frames and wheelsets in their (shaded) colours
    counts_3d = {k: saturated_hue_pixels(left, c) for k, c in BODY_COLORS.items()}
    # the plots: line pixels of the floor-acceleration and wheelset series colours
    counts_plot = {f"floor{i}": colour_pixels(right, c) for i, c in enumerate(FLOOR_COLORS)}
    counts_plot.update({f"ws{j + 1}": colour_pixels(right, c) for j, c in enumerate(WHEELSET_COLORS)})
    return counts_3d, counts_plot


def _rendered(counts: tuple[dict[str, int], dict[str, int]]) -> bool:
    """The thresholds the test asserts: the vehicle in the 3D view and at least four series plotted."""
    counts_3d, counts_plot = counts
    return (counts_3d["carbody"] > 2000 and counts_3d["wheelset"] > 100
            and sum(v > 150 for v in counts_plot.values()) >= 4)
