"""The explorer's page: one Bokeh document per browser tab, built by :func:`build_document`.

Every slider's ``value`` (sent on every move of a drag, not only on release) marks the design
dirty and schedules one update on the server's event loop; moves that arrive while an update runs
coalesce into the next one, so the panels follow the latest position instead of a growing queue.
The time-domain run is a worker process (:func:`mbsrail.explore.compute.time_domain_worker`) polled
by a periodic callback, so the sliders stay live while it steps.
"""
from __future__ import annotations

import html
import multiprocessing
import time
from pathlib import Path
from typing import Any

import numpy as np
from bokeh.document import Document
from bokeh.layouts import column, row
from bokeh.models.annotations import ColorBar, Span
from bokeh.models.layouts import TabPanel, Tabs
from bokeh.models.mappers import LinearColorMapper
from bokeh.models.sources import ColumnDataSource
from bokeh.models.widgets import Button, Div, Slider
from bokeh.palettes import Viridis256
from bokeh.plotting import figure
from matplotlib.colors import to_hex  # the run figures' point colours (tab:blue ...) as #rrggbb

from mbsrail.core.channels import FLOOR_POINTS
from mbsrail.explore.compute import (
    PARAMS,
    Explorer,
    Response,
    Stability,
    design_scene,
    initial_values,
    scene_value,
    slider_range,
    time_domain_worker,
)
from mbsrail.outputs.plots import COLOURS
from mbsrail.outputs.run_folder import atomic_write_text
from mbsrail.scene.schema import SceneError, dump_scene

POLL_MS = 100
MARGIN_ZETA = 0.05  # the 5 % damping line of the root locus (as mbsrail.stability.locus.DAMPING_MARGIN)


def _fmt(v: float | None, spec: str = ".5g") -> str:
    return "–" if v is None else format(v, spec)


class ExplorerPage:
    """The widgets, figures and callbacks of one session."""

    def __init__(self, doc: Document, explorer: Explorer, export_dir: Path) -> None:
        self.doc, self.explorer, self.export_dir = doc, explorer, export_dir
        base = explorer.base
        self.values = initial_values(base)
        self.sliders: dict[str, Slider] = {}
        for p in PARAMS:
            lo, hi = slider_range(p, scene_value(base, p.key))
            s = Slider(title=f"{p.symbol} [{p.unit}]: {p.text}", start=lo, end=hi, value=self.values[p.key],
                       step=(hi - lo) / 400, format="0[.]000", name=p.symbol, width=330)
            s.on_change("value", self._on_change(p.key))
            self.sliders[p.key] = s
        self.rms_div = Div(name="rms", width=470)
        self.stab_div = Div(name="stability", width=470)
        # the server's compute times as tags of a model no view draws: a Div's every change re-renders it
        self.timing = ColumnDataSource({}, name="timing", tags=[0, 0.0, 0.0])
        self.td_button = Button(label="run the time domain (reference engine)", button_type="primary", name="run_td",
                                width=330)
        self.td_button.on_click(self._start_time_domain)
        self.export_button = Button(label="export the design as a scene YAML", name="export", width=330)
        self.export_button.on_click(self._export)
        self.export_div = Div(name="export_path", width=330, styles={"font-size": "12px"})
        self.psd_src = ColumnDataSource({"f": [], **{p: [] for p in FLOOR_POINTS}}, name="psd_data")
        self.psd_fig = figure(title="floor lateral acceleration PSD (frequency engine)", y_axis_type="log",
                              x_axis_label="frequency [Hz]", y_axis_label="PSD [(m/s²)²/Hz]", width=620, height=320,
                              tools="pan,wheel_zoom,box_zoom,reset,hover", name="psd")
        for point in FLOOR_POINTS:
            self.psd_fig.line("f", point, source=self.psd_src, color=to_hex(COLOURS[point]), line_width=1.6,
                              legend_label=point)
        self.psd_fig.legend.location = "top_right"
        # one pair of sources per tab, filled only while its tab shows: a hidden figure repaints on every
        # data change too, and the browser's time per update nearly doubled with two (measured)
        self.locus_srcs = [ColumnDataSource({"re": [], "f_hz": [], "zeta": [], "v": []}, name=f"locus_data{k}")
                           for k in range(2)]
        self.now_srcs = [ColumnDataSource({"re": [], "f_hz": [], "zeta": []}, name=f"now_data{k}") for k in range(2)]
        self._locus_data: tuple[dict, dict] | None = None
        self.line_src = ColumnDataSource({"re": [], "f_hz": []}, name="line_data")
        self.mapper = LinearColorMapper(palette=Viridis256, low=0, high=1)
        tips = [("V", "@v{0.0} km/h"), ("Re λ", "@re{0.000} 1/s"), ("f", "@f_hz{0.00} Hz"), ("ζ", "@zeta{0.000}")]
        # two views of the same eigenvalues: the complex plane (every mode, the kinematic ones at 28-48 Hz
        # included) and damping ratio against frequency (where the 5 % margin and hunting are read off)
        plane = figure(width=620, height=360, x_axis_label="Re λ [1/s]", y_axis_label="Im λ / 2π [Hz]",
                       tools="pan,wheel_zoom,box_zoom,reset,hover", tooltips=tips, name="locus")
        damp = figure(width=620, height=360, x_axis_label="damping ratio ζ [–]", y_axis_label="frequency [Hz]",
                      tools="pan,wheel_zoom,box_zoom,reset,hover", tooltips=tips, name="locus_zeta")
        for fig, x, locus_src, now_src in ((plane, "re", self.locus_srcs[0], self.now_srcs[0]),
                                           (damp, "zeta", self.locus_srcs[1], self.now_srcs[1])):
            fig.scatter(x, "f_hz", source=locus_src, size=5, color={"field": "v", "transform": self.mapper},
                        legend_label="eigenvalues over speed")
            fig.scatter(x, "f_hz", source=now_src, size=9, fill_alpha=0, line_color="black", line_width=1.5,
                        legend_label="at the design's speed")
            fig.add_layout(Span(location=0, dimension="height", line_color="black", line_width=1))
            fig.add_layout(ColorBar(color_mapper=self.mapper, title="V [km/h]", width=10), "right")
            fig.legend.location = "top_left" if x == "re" else "top_right"
            fig.legend.label_text_font_size = "9pt"
        plane.line("re", "f_hz", source=self.line_src, color="firebrick", line_dash="dashed", legend_label="ζ = 5 %")
        damp.add_layout(Span(location=MARGIN_ZETA, dimension="height", line_color="firebrick", line_dash="dashed"))
        self.locus_fig = Tabs(tabs=[TabPanel(child=plane, title="root locus: complex plane"),
                                    TabPanel(child=damp, title="root locus: damping ratio")])
        self.locus_fig.on_change("active", lambda _attr, _old, _new: self._fill_locus())
        self.td: dict[str, Any] | None = None  # the time-domain job (process, pipe, design) while it runs
        self.td_result: dict[str, Any] | None = None
        self._dirty = False
        self._scheduled = False
        self.last: Response | None = None
        self._seq = 0
        controls = column(Div(text=f"<h2 style='margin:0'>mbsrail explore</h2><div>{html.escape(base.name)}: "
                                   f"{html.escape(base.description[:160])}</div>", width=330),
                          *self.sliders.values(), self.td_button, self.export_button, self.export_div)
        doc.add_root(row(controls, column(self.rms_div, self.stab_div), column(self.psd_fig, self.locus_fig)))
        doc.add_root(self.timing)
        doc.title = f"mbsrail explore: {base.name}"
        self._update()

    # ---- the frequency-domain panels
    def _on_change(self, key: str):
        def on_change(_attr: str, _old: Any, new: Any) -> None:
            self._moved(key, new)
        return on_change

    def _moved(self, key: str, value: float) -> None:
        self.values[key] = float(value)
        self._dirty = True
        if not self._scheduled:
            self._scheduled = True
            self.doc.add_next_tick_callback(self._update)

    def _update(self) -> None:
        """The frequency engine's panels first, then (after a 1 ms timeout, so the loop sends the first
        patch before computing on) the stability panels; moves that arrived meanwhile start the next round."""
        self._scheduled, self._dirty = False, False
        try:
            r = self.explorer.response(dict(self.values))
        except SceneError as exc:
            self.rms_div.text = f"<b style='color:firebrick'>invalid design: {html.escape(str(exc))}</b>"
            return
        self.last = r
        self._show_response(r)
        # a timeout, not the next tick: the loop writes the response's patch to the socket first
        self.doc.add_timeout_callback(lambda: self._update_stability(r), 1)

    def _update_stability(self, r: Response) -> None:
        if self._dirty:  # a newer design is on its way: its round shows the stability
            return
        st = self.explorer.stability(r.scene)
        self._show_stability(r, st)
        self._seq += 1
        self.timing.tags = [self._seq, round(r.ms, 2), round(st.ms, 2)]

    def _rms_table(self, ev: Response) -> str:
        td = self.td_result
        stale = td is not None and td.get("values") != self.values
        head = ("<tr><th>point</th><th>r.m.s. a_y [m/s²]</th><th>W_d r.m.s. [m/s²]</th><th>Sperling W_z [–]</th>"
                "<th>time domain r.m.s. [m/s²]</th></tr>")
        rows = []
        for p in FLOOR_POINTS:
            tdv = "" if td is None else _fmt((td.get("rms") or {}).get(p))
            rows.append(f"<tr><td>{p}</td><td class='rms' data-point='{p}'>{_fmt(ev.rms[p])}</td><td>{_fmt(ev.wd[p])}</td>"
                        f"<td>{_fmt(ev.wz[p], '.3f')}</td><td class='td'>{tdv}</td></tr>")
        note = ""
        if td is not None:
            note = (f"<div style='font-size:12px'>time domain: {html.escape(td['text'])}"
                    + (" <b>(an earlier design: the sliders moved since)</b>" if stale else "") + "</div>")
        status = ("" if ev.ok else f"<div style='color:firebrick'><b>no stationary response:</b> "
                  f"{html.escape(ev.message)}</div>")
        return (f"<h3 style='margin:4px 0'>floor lateral acceleration at {ev.scene.track.speed_kmh:.1f} km/h</h3>"
                f"<table style='border-collapse:collapse' border='1' cellpadding='4'>{head}{''.join(rows)}</table>"
                f"{status}{note}")

    def _show_response(self, ev: Response) -> None:
        self.rms_div.text = self._rms_table(ev)
        self.psd_src.data = {"f": ev.f, **ev.psd} if ev.f.size else {"f": [], **{p: [] for p in FLOOR_POINTS}}

    def _show_stability(self, r: Response, st: Stability) -> None:
        vc = st.critical_speed_kmh
        self.stab_div.text = (
            "<h3 style='margin:8px 0 4px'>stability (linearised, frequency engine)</h3><table cellpadding='3'>"
            f"<tr><td>least damping ratio at {r.scene.track.speed_kmh:.1f} km/h</td><td class='zeta'><b>"
            f"{st.least_damping:.4f}</b> ({st.least_damped_hz:.2f} Hz)</td></tr>"
            f"<tr><td>linear critical speed</td><td class='vcrit'><b>{'–' if vc is None else f'{vc:.1f} km/h'}</b>"
            f" ({html.escape(st.critical_state)})</td></tr></table>"
            f"<div style='color:#666;font-size:11px'>server: frequency engine {r.ms:.0f} ms, stability {st.ms:.0f} ms"
            "</div>")
        lam = st.locus
        v = np.repeat(st.locus_speeds, lam.shape[1])
        flat = lam.reshape(-1)
        keep = np.isfinite(flat)
        locus = {"re": flat.real[keep], "f_hz": flat.imag[keep] / (2 * np.pi), "zeta": _zeta(flat[keep]), "v": v[keep]}
        k = int(np.argmin(np.abs(st.locus_speeds - r.scene.track.speed_kmh)))
        now = lam[k][np.isfinite(lam[k])]
        self._locus_data = (locus, {"re": now.real, "f_hz": now.imag / (2 * np.pi), "zeta": _zeta(now)})
        self._fill_locus()
        fmax = float(np.nanmax(flat.imag[keep])) / (2 * np.pi) if keep.any() else 1.0
        slope = MARGIN_ZETA / np.sqrt(1 - MARGIN_ZETA ** 2)  # Re = -zeta/sqrt(1-zeta^2) * Im on the 5 % line
        self.line_src.data = {"re": [0.0, -slope * 2 * np.pi * fmax], "f_hz": [0.0, fmax]}
        self.mapper.low, self.mapper.high = float(st.locus_speeds[0]), float(st.locus_speeds[-1])

    def _fill_locus(self) -> None:
        if self._locus_data is not None:
            k = self.locus_fig.active
            self.locus_srcs[k].data, self.now_srcs[k].data = self._locus_data

    # ---- the time domain
    def _start_time_domain(self) -> None:
        if self.td is not None:
            return

        scene = design_scene(self.explorer.base, self.values)
        ctx = multiprocessing.get_context("spawn")  # a fresh interpreter: no fork of the server's threads
        parent, child = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=time_domain_worker, args=(scene.model_dump(mode="json"), child), daemon=True)
        proc.start()
        child.close()
        self.td = {"proc": proc, "conn": parent, "values": dict(self.values), "t0": time.monotonic(),
                   "callback": self.doc.add_periodic_callback(self._poll_time_domain, POLL_MS)}
        self.td_button.disabled = True
        self.td_button.label = "time domain: starting the reference engine ..."
        _RUNNING.add(proc)

    def _poll_time_domain(self) -> None:
        job = self.td
        if job is None:
            return
        conn, done = job["conn"], None
        try:
            while conn.poll():
                kind, payload = conn.recv()
                if kind == "progress":
                    self.td_button.label = f"time domain: running ... {payload:.0%}"
                else:
                    done = (kind, payload)
        except EOFError:  # the worker died without a word
            done = done or ("error", f"the worker process ended (exit code {job['proc'].exitcode})")
        if done is None:
            return
        self.doc.remove_periodic_callback(job["callback"])
        job["proc"].join(timeout=5)
        _RUNNING.discard(job["proc"])
        self.td = None
        kind, payload = done
        if kind == "done":
            text = (f"reference engine, seed {self.explorer.base.track.irregularity.seed}, status {payload['status']}, "
                    f"{payload['wall_s']:.1f} s" + (f": {payload['message']}" if payload["message"] else ""))
            self.td_result = {"values": job["values"], "rms": payload["rms"], "text": text}
        else:
            self.td_result = {"values": job["values"], "rms": None, "text": f"failed: {payload}"}
        self.td_button.disabled = False
        self.td_button.label = "run the time domain (reference engine)"
        if self.last is not None:
            self.rms_div.text = self._rms_table(self.last)

    # ---- export
    def _export(self) -> None:
        try:
            scene = design_scene(self.explorer.base, self.values)
            self.export_dir.mkdir(parents=True, exist_ok=True)
            path = self.export_dir / f"{_slug(scene.name)}-explored.yaml"
            n = 1
            while path.exists():
                n += 1
                path = self.export_dir / f"{_slug(scene.name)}-explored-{n}.yaml"
            head = "# exported by mbsrail explore: the base scene with the design of the sliders\n"
            head += "".join(f"#   {p.key} = {scene_value(scene, p.key):g}\n" for p in PARAMS)
            atomic_write_text(path, head + dump_scene(scene))
        except (OSError, SceneError) as exc:
            self.export_div.text = f"<b style='color:firebrick'>export failed: {html.escape(str(exc))}</b>"
            return
        self.export_div.text = f"wrote <code class='path'>{html.escape(str(path))}</code>"
        self.export_div.tags = [str(path)]


def _zeta(lam: np.ndarray) -> np.ndarray:
    """Damping ratio -Re/|lambda| (as :attr:`mbsrail.model.linear.Modes.damping_ratio`)."""
    return -lam.real / np.abs(lam)


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)[:80] or "scene"


_RUNNING: set = set()  # time-domain workers of every session, stopped with the server


def stop_workers() -> None:
    for proc in list(_RUNNING):
        if proc.is_alive():
            proc.terminate()
        proc.join(timeout=5)
        _RUNNING.discard(proc)


def build_document(doc: Document, explorer: Explorer, export_dir: Path) -> None:
    """Bokeh's ``FunctionHandler`` entry: fill a new session's document."""
    doc.explorer_page = ExplorerPage(doc, explorer, export_dir)  # type: ignore[attr-defined]  # keeps the page alive


__all__ = ["build_document", "stop_workers"]
