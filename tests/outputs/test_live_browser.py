"""The paced live view in a real headless Chromium (issue 20 item 5): a person can watch the
vehicle move. ``mbsrail run scenes/hunting.yaml --pace 0.25`` (slow motion, the lateral motion
magnified as the viewer does) is started as a process; Chromium opens the URL it prints; the 3D
view is screenshotted until it shows the vehicle, then until a later screenshot shows the
vehicle's bodies at other places (their pixels moved) while the run is still going. Then Ctrl-C
stops the run: exit 130, the run folder complete with status 'interrupted'.

Polls for conditions, never for a fixed time; the software-rendered viewer on a loaded machine
may lag the stream by tens of seconds, which only delays the moment the conditions are met.
Needs ``chromium`` (``.ci/run`` installs it): in CI (CI=true) a missing browser fails the test,
elsewhere it skips.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from browser import browser, hue_mask, kill_group, png_pixels, require_chromium

ROOT = Path(__file__).resolve().parents[2]
MOVED_PIXELS = 400  # body pixels that must change between the two moments (a still view changes none)


def body_masks(img: np.ndarray) -> dict[str, np.ndarray]:
    """Per body colour, its pixels in the 3D view (the left column above the note panel)."""
    from mbsrail.recording.blueprint import BODY_COLORS

    h, w, _ = img.shape
    view = img[int(0.08 * h):int(0.80 * h), :int(0.58 * w)]
    return {k: hue_mask(view, c) for k, c in BODY_COLORS.items()}


def shows_vehicle(m: dict[str, np.ndarray]) -> bool:
    return m["carbody"].sum() > 2000 and m["wheelset"].sum() > 100 and m["bogie"].sum() > 100


def moved(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> int:
    """Pixels of the bogies and wheelsets that are in one screenshot and not in the other."""
    return int(sum((a[k] ^ b[k]).sum() for k in ("bogie", "wheelset")))


@pytest.mark.slow
def test_live_view_shows_the_vehicle_moving(tmp_path):
    require_chromium()
    d = tmp_path / "hunt"
    proc = subprocess.Popen(
        [sys.executable, "-m", "mbsrail.run", "scenes/hunting.yaml", "--pace", "0.25",
         "--set", "simulation.duration=60", "--set", "simulation.transient=1", "--set", "output.figure=false",
         "--quiet", "--out", str(d)],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    timeout = float(os.environ.get("MBSRAIL_BROWSER_WAIT", "150"))
    report = ""
    try:
        line = proc.stderr.readline()  # the first line the run prints: the viewer's URL
        m = re.search(r"live view: open (http://127\.0\.0\.1:\d+/\S+)", line)
        assert m, f"no viewer URL: {line!r}"
        with browser(1200, 750) as dt:  # a smaller canvas renders faster in software
            dt.call("Page.navigate", url=m.group(1))
            end = time.monotonic() + timeout
            first = None
            shots = 0
            while time.monotonic() < end:
                time.sleep(0.5)  # a pause between polls; the screenshot itself takes a few seconds here
                png = dt.screenshot()
                shots += 1
                masks = body_masks(png_pixels(png))
                if not shows_vehicle(masks):
                    continue
                if first is None:
                    first = masks
                    (tmp_path / "first.png").write_bytes(png)
                    continue
                report = f"{moved(first, masks)} body pixels moved after {shots} screenshots"
                if moved(first, masks) > MOVED_PIXELS:
                    (tmp_path / "later.png").write_bytes(png)
                    break
            assert first is not None, f"the 3D view never showed the vehicle in {timeout:g} s"
            assert moved(first, masks) > MOVED_PIXELS, f"the vehicle did not move on screen: {report}"
        assert proc.poll() is None, "the run ended before the two moments: it was not live"
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 130
    finally:
        kill_group(proc)
    print(report)
    summary = json.loads((d / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    present = {p.name for p in d.iterdir() if not p.name.startswith(".mbsrail")}
    assert present == set(summary["files"].values()), (present, summary["files"])
