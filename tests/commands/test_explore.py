"""``mbsrail explore``: the computation against independent routes, the command's bad input, and
the page in a real headless Chromium (issue 20, item 3).

The browser test starts the command as a process (it binds 127.0.0.1 on a free port and stops by
itself, ``--serve-seconds``), drags a slider with the mouse through the DevTools protocol, and
checks that the r.m.s. the page shows is what :func:`mbsrail.simulate` gives for that design; it
runs the time domain from the button and exports the design, which ``mbsrail run`` must accept.
Needs ``chromium`` (``.ci/run`` installs it): with CI=true a missing browser fails the test,
elsewhere it skips (tests/browser.py).
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from browser import DevTools, browser, kill_group, printed_url, require_chromium

import mbsrail
from mbsrail.explore.cli import main as explore_main
from mbsrail.explore.compute import PARAMS, Explorer, design_scene, initial_values

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")
# the time-domain button and the exported scene's run: a short reference-engine run
SHORT = ["--set", "simulation.engine=reference", "--set", "simulation.duration=6", "--set", "simulation.transient=1",
         "--set", "output.figure=false"]


# ------------------------------------------------------------------------------------------
# the numbers, without the browser


def test_evaluation_matches_independent_routes():
    """The explorer's stability numbers come from the fitted speed family A(V); check them against
    a direct linearisation at the design's speed (no fit) and the full mode-tracking critical speed."""
    from mbsrail.stability.locus import SpeedFamily, critical_speed

    base = mbsrail.load_scene(REF, {"simulation.engine": "frequency"})
    values = initial_values(base) | {"vehicle.c_yc": 22.0, "vehicle.k_yb": 4.0, "track.speed_kmh": 180.0}
    e = Explorer(base).evaluate(values)
    ev, st = e.response, e.stability
    scene = design_scene(base, values)
    assert scene.vehicle.c_yc == 22e3 and scene.vehicle.k_yb == 4e6 and scene.track.speed_kmh == 180.0
    run = mbsrail.simulate(scene, engine="frequency")
    assert ev.ok and run.ok
    for p in ("centre", "front", "rear"):
        assert ev.rms[p] == run.summary.rms_lateral_acceleration[p]
        # the frequency r.m.s. is the integral of the PSD the page plots (trapezoid on the plotted grid:
        # not the engine's Gauss quadrature, so agreement to the plot's accuracy)
        assert np.trapezoid(ev.psd[p], ev.f) == pytest.approx(ev.rms[p] ** 2, rel=0.02)
    lam = mbsrail.linearize(scene, engine="frequency").eigen().eigenvalues
    osc = lam[np.abs(lam.imag) > 1e-3 * np.abs(lam)]
    zeta = -osc.real / np.abs(osc)
    assert st.least_damping == pytest.approx(float(np.min(zeta)), abs=1e-6)
    assert st.least_damped_hz == pytest.approx(float(osc[np.argmin(zeta)].imag) / (2 * np.pi), rel=1e-6)
    k = int(np.argmin(np.abs(st.locus_speeds - 180.0)))
    assert st.locus_speeds[k] == pytest.approx(180.0)
    shown = st.locus[k][np.isfinite(st.locus[k])]
    for z in shown:  # every root-locus point at the design's speed is an eigenvalue of the direct A
        assert np.min(np.abs(lam - z)) < 1e-6 * max(1.0, abs(z))
    full = critical_speed(SpeedFamily(scene), 20.0, 500.0, 5.0)
    assert st.critical_speed_kmh == pytest.approx(full["critical_speed_kmh"], abs=0.2)
    # above the critical speed: no stationary response, reported, not raised
    fast = Explorer(base).evaluate(values | {"track.speed_kmh": min(st.critical_speed_kmh + 30, 400.0)})
    assert not fast.response.ok and "unstable" in fast.response.message and fast.stability.least_damping < 0


def test_out_of_range_design_names_the_key():
    base = mbsrail.load_scene(REF)
    with pytest.raises(mbsrail.SceneError, match="k_yc"):
        design_scene(base, {"vehicle.k_yc": -5.0})


# ------------------------------------------------------------------------------------------
# bad input: exit 2, one clear line, no traceback


@pytest.mark.parametrize("args, needle", [
    (["no/such/scene.yaml"], "no/such/scene.yaml"),
    ([REF, "--port", "abc"], "--port"),
    ([REF, "--port", "70000"], "0..65535"),
    ([REF, "--port", "-1"], "0..65535"),
    ([REF, "--set", "vehicle.k_yc=-1"], "k_yc"),
    ([REF, "--set", "vehicle.no_such_key=1"], "no_such_key"),
    ([REF, "--serve-seconds", "nan"], "--serve-seconds"),
])
def test_bad_input_exits_2(args, needle, capsys):
    assert explore_main(args) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err, err


def test_port_in_use_exits_2(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert explore_main([REF, "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert f"127.0.0.1:{port}" in err and "Traceback" not in err, err


def test_out_not_a_folder_exits_2(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert explore_main([REF, "--out", str(f)]) == 2
    assert "--out" in capsys.readouterr().err


def _start(args: list[str], tmp_path: Path) -> tuple[subprocess.Popen, str, list[str]]:
    proc = subprocess.Popen([sys.executable, "-m", "mbsrail.commands.cli", "explore", *args], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    url, lines = printed_url(proc.stdout, r"open (http://127\.0\.0\.1:\d+/)", 240)
    if url is None:
        kill_group(proc)
    assert url, "explore printed no URL:\n" + "".join(lines)
    return proc, url, lines


def test_serves_on_localhost_and_stops_by_itself(tmp_path):
    proc, url, _ = _start([REF, "--serve-seconds", "8"], tmp_path)
    try:
        with urllib.request.urlopen(url, timeout=30) as r:
            page = r.read().decode()
        assert r.status == 200 and "mbsrail explore" in page and "bokeh" in page.lower()
        out, _ = proc.communicate(timeout=60)
    finally:
        kill_group(proc)
    assert proc.returncode == 0 and "explore: stopped" in out, out


def test_sigterm_stops_with_exit_0(tmp_path):
    import signal

    proc, url, _ = _start([REF], tmp_path)
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        out, _ = proc.communicate(timeout=60)
    finally:
        kill_group(proc)
    assert proc.returncode == 0 and "explore: stopped" in out, out


# ------------------------------------------------------------------------------------------
# the page in headless Chromium

# JavaScript helpers: Bokeh renders every widget in a shadow root, so queries walk into them
JS_HELPERS = r"""
window.__deepAll = function(sel, root) {
  const out = [];
  const walk = (n) => {
    if (n.querySelectorAll) out.push(...n.querySelectorAll(sel));
    const kids = n.querySelectorAll ? n.querySelectorAll('*') : [];
    for (const k of kids) if (k.shadowRoot) walk(k.shadowRoot);
  };
  walk(root || document);
  return out;
};
window.__rms = function() {
  const o = {};
  for (const td of window.__deepAll('td.rms')) o[td.dataset.point] = td.textContent.trim();
  return o;
};
window.__td = function() { return window.__deepAll('td.td').map(td => td.textContent.trim()); };
window.__model = function(name) { return Bokeh.documents[0].get_model_by_name(name); };
window.__handle = function(title) {
  // the slider whose title holds `title`: its noUiSlider handle's centre in the viewport
  for (const el of window.__deepAll('*')) {
    if (!el.shadowRoot) continue;
    const t = el.shadowRoot.textContent || '';
    const h = el.shadowRoot.querySelector('.noUi-handle');
    if (h && t.includes(title)) {  // textContent holds the shadow root's CSS too
      const r = h.getBoundingClientRect();
      const bar = el.shadowRoot.querySelector('.noUi-base').getBoundingClientRect();
      return {x: r.x + r.width / 2, y: r.y + r.height / 2, bar: bar.width};
    }
  }
  return null;
};
window.__roundTrip = async function(name, value) {
  // set the slider's value as a drag does (the model's value property, sent to the server as a
  // patch); time until the r.m.s. cells show a new value, and until the last panel's patch (the
  // stability round's sequence number) is in, each checked once per frame (the browser paints then)
  const root = window.__deepAll('td.rms')[0].getRootNode();  // the r.m.s. Div's shadow root: one query a frame
  const text = () => Array.from(root.querySelectorAll('td.rms')).map(c => c.textContent).join();
  const before = text();
  const timing = window.__model('timing');
  const seq = timing.tags[0];
  const t0 = performance.now();
  let rms = null, all = null;
  window.__model(name).value = value;
  while (rms === null || all === null) {
    await new Promise(r => requestAnimationFrame(r));
    const now = performance.now() - t0;
    if (rms === null && text() !== before) rms = now;
    if (all === null && timing.tags[0] !== seq) all = now;
    if (now > 20000) return [-1, -1];
  }
  return [rms, Math.max(rms, all)];
};
true
"""


class Page:
    def __init__(self, dt: DevTools) -> None:
        self.dt = dt

    def js(self, expr: str):
        return self.dt.evaluate(expr)

    def wait(self, expr: str, timeout: float = 120, what: str = ""):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                v = self.js(expr)
            except RuntimeError:
                v = None
            if v:
                return v
            time.sleep(0.1)
        raise AssertionError(f"timed out waiting for {what or expr}")

    def mouse(self, kind: str, x: float, y: float) -> None:
        self.dt.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left",
                     buttons=0 if kind == "mouseReleased" else 1, clickCount=1)

    def settled(self, quiet_s: float = 1.5, timeout: float = 60) -> dict:
        """The r.m.s. cells once they have not changed for ``quiet_s``."""
        last, since, end = None, time.monotonic(), time.monotonic() + timeout
        while time.monotonic() < end:
            now = self.js("window.__rms()")
            if now != last:
                last, since = now, time.monotonic()
            elif time.monotonic() - since >= quiet_s:
                return now
            time.sleep(0.1)
        raise AssertionError("the r.m.s. kept changing")


def _close(a: str, b: float) -> bool:
    """The page shows 5 significant digits: ``a`` is ``b`` to that precision."""
    return abs(float(a) - b) <= 0.51 * 10 ** (math.floor(math.log10(abs(b))) - 4)


@pytest.mark.slow
def test_explorer_in_headless_chromium(tmp_path):
    require_chromium()
    export_dir = tmp_path / "exports"
    server, url, _ = _start([REF, *SHORT, "--out", str(export_dir), "--serve-seconds", "600"], tmp_path)
    stack = contextlib.ExitStack()
    try:
        dt = stack.enter_context(browser())
        page = Page(dt)
        t_nav = time.monotonic()
        dt.call("Page.navigate", url=url)
        page.wait("window.Bokeh && Bokeh.documents.length > 0 && document.readyState === 'complete'", what="BokehJS")
        page.js(JS_HELPERS)
        first = page.wait("Object.keys(window.__rms()).length === 3 && window.__rms()", what="the r.m.s. table")
        load_s = time.monotonic() - t_nav
        base = mbsrail.load_scene(REF, SHORT[1::2])
        values = initial_values(base)
        ref_run = mbsrail.simulate(base, engine="frequency")
        for p, text in first.items():  # the page opens on the scene's own design
            assert _close(text, ref_run.summary.rms_lateral_acceleration[p]), (p, text)

        # drag k_yc's handle with the mouse, an eighth of the bar to the left
        h = page.wait("window.__handle('k_yc [')", what="the k_yc slider")
        page.mouse("mousePressed", h["x"], h["y"])
        for i in range(1, 11):
            page.mouse("mouseMoved", h["x"] - h["bar"] / 8 * i / 10, h["y"])
            time.sleep(0.05)
        page.mouse("mouseReleased", h["x"] - h["bar"] / 8, h["y"])
        shown = page.settled()
        k_yc = page.js("window.__model('k_yc').value")
        assert k_yc < values["vehicle.k_yc"] * 0.9, f"the drag did not move the slider: k_yc = {k_yc}"
        design = values | {"vehicle.k_yc": k_yc}
        expect = mbsrail.simulate(design_scene(base, design), engine="frequency").summary.rms_lateral_acceleration
        for p in expect:
            assert _close(shown[p], expect[p]), (p, shown[p], expect[p])
            assert not _close(first[p], expect[p]), f"{p}: the r.m.s. did not change"

        # round trip slider -> server -> panels, and the server's own compute time
        trips, server_ms = [], []
        c_yc = values["vehicle.c_yc"]
        for i in range(12):
            ms = page.js(f"window.__roundTrip('c_yc', {c_yc * (0.8 + 0.04 * i)})")
            assert min(ms) > 0, "the panels did not follow the slider"
            trips.append(ms)
            time.sleep(0.3)
            server_ms.append(page.js("window.__model('timing').tags.slice(1)"))
        trips_a, server_a = np.array(trips), np.array(server_ms)
        print(f"explore: page load {load_s:.1f} s; slider -> browser round trip (median, max over 12 moves): r.m.s. "
              f"{np.median(trips_a[:, 0]):.0f}, {trips_a[:, 0].max():.0f} ms, all panels {np.median(trips_a[:, 1]):.0f}, "
              f"{trips_a[:, 1].max():.0f} ms; server compute: frequency engine {np.median(server_a[:, 0]):.0f} ms, "
              f"stability {np.median(server_a[:, 1]):.0f} ms; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        page.settled()
        c_now = page.js("window.__model('c_yc').value")
        design = design | {"vehicle.c_yc": c_now}

        # the time domain for the current design: the button disables while it runs
        page.js("window.__deepAll('button').find(b => b.textContent.includes('run the time domain')).click()")
        assert page.wait("window.__model('run_td').disabled === true", timeout=10, what="the button disabled")
        page.wait("window.__model('run_td').disabled === false && window.__td().every(t => t.length > 0)",
                  timeout=300, what="the time-domain r.m.s.")
        td_shown = dict(zip(("centre", "front", "rear"), page.js("window.__td()")))
        td = mbsrail.simulate(design_scene(base, design), engine="reference").summary.rms_lateral_acceleration
        for p in td:
            assert _close(td_shown[p], td[p]), (p, td_shown[p], td[p])
        time.sleep(1.0)  # the table and plots repainted
        png = dt.screenshot()
        (tmp_path / "explore.png").write_bytes(png)
        if os.environ.get("MBSRAIL_KEEP_SCREENSHOT"):  # a copy to look at
            shutil.copy(tmp_path / "explore.png", os.environ["MBSRAIL_KEEP_SCREENSHOT"])

        # export: a scene that `mbsrail run` accepts, holding the design
        page.js("window.__deepAll('button').find(b => b.textContent.includes('export')).click()")
        path = Path(page.wait("window.__model('export_path').tags[0]", timeout=30, what="the export"))
    finally:
        stack.close()
        kill_group(server)
    assert path.parent == export_dir and path.is_file()
    exported = mbsrail.load_scene(path)
    for p in PARAMS:
        section, name = p.key.split(".")
        assert getattr(getattr(exported, section), name) == pytest.approx(design[p.key] * p.scale, rel=1e-12), p.key
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "mbsrail.commands.cli", "run", str(path), "--out", str(out), "--quiet"],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    for p in td:  # the exported scene's run is the time domain the page showed (same scene, same seed)
        assert summary["rms_lateral_acceleration"][p] == pytest.approx(td[p], rel=1e-12)
