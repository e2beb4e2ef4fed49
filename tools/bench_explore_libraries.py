"""Slider-to-panel round trip of the same one-slider app in Bokeh's server and in Panel, measured in
headless Chromium: the measurement behind the library choice of :mod:`mbsrail.explore`.

The app: a slider whose move runs a fixed compute (``--eigs`` eigenvalue problems of a 38 x 38
matrix, the size of the vehicle's A; 0 for the libraries' own overhead) and writes the result into a
text element. The browser sets the slider's model value (the path a drag takes) and waits, frame by
frame, until the page shows the new text.

Panel is not a dependency of mbsrail; install it beside the venv, not into it:

    pip install --target <scratch folder> panel==1.9.6
    PYTHONPATH=. python tools/bench_explore_libraries.py --panel-lib <scratch folder> --eigs 0

Measured 2026-12-21 on the session's 2-core machine (load average about 7, shared with other jobs),
bokeh 3.9.2, panel 1.9.6, Chromium headless, medians of each pass (two alternating passes a run):
--eigs 0 (three runs): bokeh 23-61 ms, panel 76-93 ms; --eigs 40 (one run): bokeh 59-76 ms,
panel 111-114 ms.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "tests" / "commands")]
from browser import browser, free_port, kill_group  # noqa: I001  (the tests' headless-Chromium helper)
from test_explore import Page

JS = r"""
window.__deep = function() { const out = []; const walk = (n) => { if (n.nodeType === 3) out.push(n.data);
  if (n.shadowRoot) walk(n.shadowRoot); for (const c of n.childNodes) walk(c); }; walk(document.body); return out.join(' '); };
window.__result = function() { const m = window.__deep().match(/RESULT=\S+( [0-9.]+)?/); return m ? m[0] : null; };
window.__slider = function() { for (const d of Bokeh.documents) for (const m of d._all_models.values())
  if (m.constructor.__name__.includes('Slider')) return m; return null; };
window.__trip = async function(v) { const before = window.__result(); const t0 = performance.now(); window.__slider().value = v;
  while (window.__result() === before) { await new Promise(r => requestAnimationFrame(r));
    if (performance.now() - t0 > 20000) return -1; }
  return performance.now() - t0; };
true
"""


def compute(v: float, n: int, A=np.random.default_rng(0).standard_normal((38, 38))) -> float:
    return sum(float(np.linalg.eigvals(A + v * np.eye(38)).real.max()) for _ in range(n))


def serve_bokeh(port: int, n: int) -> None:
    from bokeh.layouts import column
    from bokeh.models.widgets import Div, Slider
    from bokeh.server.server import Server

    def app(doc):
        s = Slider(start=0, end=10, value=1, step=0.01, title="s")
        d = Div(text="RESULT=start")
        s.on_change("value", lambda _a, _o, new: setattr(d, "text", f"RESULT={compute(new, n):.6f} {new}"))
        doc.add_root(column(s, d))

    srv = Server({"/": app}, port=port, address="127.0.0.1", allow_websocket_origin=[f"127.0.0.1:{port}"])
    srv.start()
    print("READY", flush=True)
    srv.io_loop.start()


def serve_panel(port: int, n: int) -> None:
    import panel as pn

    def app():
        s = pn.widgets.FloatSlider(start=0, end=10, value=1, step=0.01, name="s")
        h = pn.pane.HTML("RESULT=start")
        s.param.watch(lambda e: setattr(h, "object", f"RESULT={compute(e.new, n):.6f} {e.new}"), "value")
        return pn.Column(s, h)

    print("READY", flush=True)
    pn.serve(app, port=port, address="127.0.0.1", show=False, websocket_origin=[f"127.0.0.1:{port}"])


def measure(lib: str, args) -> list[float]:
    port = free_port()
    srv = subprocess.Popen([sys.executable, __file__, "--serve", lib, "--port", str(port), "--eigs", str(args.eigs),
                            "--panel-lib", args.panel_lib or ""], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           text=True, start_new_session=True)
    try:
        assert "READY" in srv.stdout.readline(), f"{lib} did not start"
        time.sleep(2)
        with browser() as dt:
            page = Page(dt)
            dt.call("Page.navigate", url=f"http://127.0.0.1:{port}/")
            page.wait("window.Bokeh && Bokeh.documents.length > 0 && document.readyState === 'complete'", what="BokehJS")
            page.js(JS)
            page.wait("window.__slider() && window.__result()", what="the app")
            trips = []
            for i in range(args.moves):
                trips.append(page.js(f"window.__trip({2 + 0.1 * i})"))
                time.sleep(0.2)
            return trips
    finally:
        kill_group(srv)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--eigs", type=int, default=0, help="eigenvalue problems per move (the server's compute)")
    p.add_argument("--moves", type=int, default=15)
    p.add_argument("--panel-lib", default=None, help="folder panel was pip-installed into with --target")
    p.add_argument("--serve", choices=["bokeh", "panel"], help=argparse.SUPPRESS)
    p.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.panel_lib:
        sys.path.append(args.panel_lib)  # after the venv: only Panel's own packages come from there
    if args.serve:
        (serve_bokeh if args.serve == "bokeh" else serve_panel)(args.port, args.eigs)
        return
    print(f"{time.strftime('%Y-%m-%d %H:%M')} on {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}, "
          f"--eigs {args.eigs}")
    for lib in ("bokeh", "panel", "bokeh", "panel"):
        t = measure(lib, args)
        print(f"{lib:6s} median {np.median(t):6.1f} ms  p10 {np.percentile(t, 10):6.1f}  p90 {np.percentile(t, 90):6.1f}"
              f"  (n={len(t)})", flush=True)


if __name__ == "__main__":
    main()
