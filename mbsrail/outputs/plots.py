"""PNG figures (matplotlib, Agg backend: no display needed).

The run command draws its figure in a background process (:class:`FigureWorker`): started with
the command, it imports matplotlib while the simulation runs, receives the figure's data when the
results are in, and renders while the table and summary.json are written; the command waits for
it before exiting. Other callers render in their own process (:func:`floor_figure`). Both give the
same PNG. matplotlib is imported only where a figure is drawn.
"""
from __future__ import annotations

import importlib
import io
import os
import pickle
import re
import select
import signal
import subprocess
import sys
import weakref
from pathlib import Path

import numpy as np

from mbsrail.core.channels import FLOOR_POINTS
from mbsrail.core.results import RunResult

COLOURS = {"centre": "tab:blue", "front": "tab:red", "rear": "tab:green"}
# (colour, line style) of wheelsets 1-4: the hue tells the axle's place in its bogie (leading
# blue, trailing orange), shade and style the bogie (front dark and solid, rear light and dashed,
# drawn thinner): wheelsets 1 and 3 (2 and 4) move nearly alike, and a light dashed line stays
# visible over a dark solid one where they coincide
WHEELSET_STYLES = (("#1f77b4", "-"), ("#ff7f0e", "-"), ("#9ecae1", (0, (4, 2))), ("#fdae6b", (0, (4, 2))))


def pyplot():
    """matplotlib.pyplot on the Agg backend, imported on first use (it costs ~0.3 s)."""
    import matplotlib  # lazy: matplotlib 310 ms at import (tools/import_costs.py)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib.pyplot 1.4 s at import (tools/import_costs.py)

    return plt


def fixed_title_subplots(plt, *args, **kwargs):
    """``plt.subplots`` with each title at its axes' top (``axes.titley`` = 1). Left to itself,
    matplotlib measures the axis' tick labels at every draw to see whether a title must move up
    above them, which never happens here (nothing is drawn above the axes): the same PNG, byte for
    byte, for less CPU time (tools/bench_figures.py compares both)."""
    with plt.rc_context({"axes.titley": 1.0}):
        return plt.subplots(*args, **kwargs)


_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")
# matplotlib's log tick label: $\mathdefault{10^{-3}}$ or $\mathdefault{2\times10^{-3}}$
_MATHTEXT_POWER = re.compile(r"^\$\\mathdefault\{(?:(\d+(?:\.\d+)?)\\times)?(\d+)\^\{(-?\d+)\}\}\$$")


def plain_power(label: str) -> str:
    """A log axis' tick label in plain text: ``$\\mathdefault{2\\times10^{-3}}$`` -> ``2×10⁻³``
    (Unicode superscripts, in DejaVu Sans); any other label as it is."""
    m = _MATHTEXT_POWER.match(label)
    if m is None:
        return label
    coefficient, base, exponent = m.groups()
    return (f"{coefficient}\u00d7" if coefficient else "") + base + exponent.translate(_SUPERSCRIPT)


def log_y_axes(*axes) -> None:
    """Log y axes that render cheaply, without a change of what they say:
    - the tick labels matplotlib chooses, as plain text (:func:`plain_power`) instead of mathtext:
      psd.png's render, which the frequency run waits for, 0.86-0.89x the CPU time, the floor
      figure's 0.84-0.85x (tools/bench_figures.py, 2026-12-22);
    - minor ticks and grid lines at 2 and 5 of each decade, not 2 to 9: the grid of a six-decade
      axis stays legible, and each tick is a text and a line to lay out and draw."""
    from matplotlib.ticker import LogFormatterSciNotation, LogLocator  # lazy: with matplotlib (pyplot())

    class PlainLogFormatter(LogFormatterSciNotation):
        def __call__(self, x, pos=None):
            return plain_power(super().__call__(x, pos))

    for ax in axes:
        ax.yaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
        ax.yaxis.set_major_formatter(PlainLogFormatter())
        ax.yaxis.set_minor_formatter(PlainLogFormatter(labelOnlyBase=False))


def parameter_unit(key: str) -> str | None:
    """The unit of a scene key (``vehicle.k_yc`` -> ``N/m``) as the scene schema's description
    states it in brackets at its end; None when the key or a bracketed unit is not found."""

    # the figure worker imports this module and must not pay for the schema: 0.2 s of the 1.0 s
    # before it can draw, which each run command waited for (the worker was ready only after the
    # command had sent its figure, 2026-12-22); the callers have the schema loaded already
    from mbsrail.scene.schema import Scene  # lazy: pydantic schema 0.2 s (python -X importtime)

    model: object = Scene
    field = None
    for part in key.split("."):
        fields = getattr(model, "model_fields", None)
        if not fields or part not in fields:
            return None
        field = fields[part]
        model = field.annotation
    m = re.search(r"\[([^\[\]]+)\]\s*$", (field.description or "") if field is not None else "")
    return m.group(1) if m else None


def welch_psd(x: np.ndarray, fs: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD by Welch's method with the defaults of ``scipy.signal.welch`` (periodic Hann
    window, 50 % overlap, segment means removed, density scaling, segments averaged), in numpy:
    the figure then needs no scipy.signal (0.3 s to import)."""
    x = np.asarray(x, dtype=float)
    step = nperseg - nperseg // 2
    n_seg = (x.size - nperseg) // step + 1
    win = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(nperseg) / nperseg)
    idx = np.arange(nperseg)[None, :] + step * np.arange(n_seg)[:, None]
    seg = x[idx]
    seg = seg - seg.mean(axis=1, keepdims=True)
    spec = np.abs(np.fft.rfft(seg * win, axis=1)) ** 2 / (fs * np.sum(win * win))
    spec[:, 1:-1 if nperseg % 2 == 0 else None] *= 2.0
    return np.fft.rfftfreq(nperseg, 1.0 / fs), spec.mean(axis=0)


def figure_data(scene, result: RunResult, summary: dict) -> dict:
    """Everything :func:`render_floor_figure` draws, as plain values (cheap to hand to a process)."""
    return {
        "t": np.asarray(result.t, dtype=float),
        "a": {p: np.asarray(result.channels[f"floor/{p}/a_y"], dtype=float) for p in FLOOR_POINTS},
        "rms": dict(summary.get("rms_lateral_acceleration") or {}),
        "transient": float(scene.simulation.transient),
        "title": f"{scene.name}: {scene.track.speed_kmh:g} km/h, {scene.simulation.engine} engine, "
                 f"seed {scene.track.irregularity.seed}" + ("" if result.ok else f"  [{result.status}]"),
    }


def floor_figure(path: Path, scene, result: RunResult, summary: dict) -> None:
    """Floor lateral accelerations at the three points and their spectra (after the transient)."""
    render_floor_figure(path, figure_data(scene, result, summary))


def render_floor_figure(path: Path, data: dict) -> None:
    plt = pyplot()

    t, transient, rms = data["t"], data["transient"], data["rms"]
    m = t >= transient
    # fixed margins, not constrained_layout: the layout pass measured every tick label again and
    # was half of the render (0.25 s of the run command's wait)
    fig, (ax_t, ax_f) = fixed_title_subplots(plt, 2, 1, figsize=(10, 7.5))
    fig.subplots_adjust(left=0.075, right=0.985, bottom=0.07, top=0.955, hspace=0.3)
    for p in FLOOR_POINTS:
        a = data["a"][p]
        r = rms.get(p)
        label = f"{p}  (RMS {r:.3f} m/s²)" if r is not None else p
        ax_t.plot(t, a, lw=0.7, color=COLOURS[p], label=label)
        if m.sum() > 64:
            fs = 1.0 / (t[1] - t[0])
            f, pxx = welch_psd(a[m], fs, min(4096, int(m.sum()) // 2))
            ax_f.semilogy(f, pxx, color=COLOURS[p], label=p)
    ax_t.axvspan(t[0], min(transient, t[-1]), color="0.9", label="transient (not in RMS)")
    ax_t.set(xlabel="time [s]", ylabel="lateral acceleration [m/s²]", title=data["title"])
    ax_t.legend(loc="upper right", fontsize=8)
    ax_t.grid(alpha=0.3)
    ax_f.set(xlabel="frequency [Hz]", ylabel="PSD [(m/s²)²/Hz]", xlim=(0, min(20.0, 0.5 / (t[1] - t[0]))),
             title="spectra after the transient (Welch)")
    if ax_f.lines:
        peak = max(float(np.max(line.get_ydata())) for line in ax_f.lines)
        ax_f.set_ylim(peak * 1e-8, peak * 3)  # eight decades below the peak: the rest is round-off
        ax_f.legend(fontsize=8)
    ax_f.grid(alpha=0.3, which="both")
    log_y_axes(ax_f)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def psd_figure(path: Path, scene, resp) -> None:
    """The frequency engine's spectra (``psd.png``): the floor accelerations at the three points
    with their r.m.s., EN 12299 W_d-weighted r.m.s. [m/s²] and Sperling's W_z (dimensionless), the
    two bogie frames, and y - zeta of the four wheelsets against the alignment. ``scene``, ``resp``:
    the scene and its :class:`mbsrail.engines.frequency.FrequencyResponse`, or plain stand-ins with
    the attributes used here (:func:`mbsrail.runs.frequency_run.psd_figure_data`, what the figure worker gets)."""
    plt = pyplot()

    # fixed margins, as the floor figure's: constrained_layout measured every tick label of the
    # three log axes again, 0.45 of 1.05 s CPU of the render (the run command waits for it)
    fig, (ax, ax3, ax2) = fixed_title_subplots(plt, 3, 1, figsize=(10, 11))
    fig.subplots_adjust(left=0.08, right=0.985, bottom=0.05, top=0.965, hspace=0.32)
    for p in FLOOR_POINTS:
        c = resp.comfort[p]
        ax.semilogy(resp.f, resp.psd[f"floor/{p}/a_y"], color=COLOURS[p],
                    label=f"{p}: r.m.s. {resp.rms[f'floor/{p}/a_y']:.4f} m/s², W_d-weighted r.m.s. "
                          f"{c['wd_rms']:.4f} m/s², Sperling W_z {c['sperling_wz']:.2f} [-]")
    top = max(float(np.max(resp.psd[f"floor/{p}/a_y"])) for p in FLOOR_POINTS)
    ax.set_ylim(top * 1e-6, top * 3)
    ax.set(xlabel="frequency [Hz]", ylabel="PSD [(m/s²)²/Hz]",
           title=f"{scene.name}: {scene.track.speed_kmh:g} km/h, frequency engine ({resp.method} linearisation), "
                 f"{scene.track.irregularity.spectrum} alignment")
    for i, ls in ((i, ls) for i, ls in ((1, "-"), (2, (0, (4, 2)))) if f"bogie{i}/a_y" in resp.psd):
        ax3.semilogy(resp.f, resp.psd[f"bogie{i}/a_y"], lw=1.6 if i == 1 else 1.1, ls=ls,
                     color="tab:blue" if i == 1 else "tab:orange",
                     label=f"bogie {i} frame (r.m.s. {resp.rms[f'bogie{i}/a_y']:.3f} m/s²)")
    ax3.set(xlabel="frequency [Hz]", ylabel="PSD [(m/s²)²/Hz]", title="bogie-frame lateral accelerations")
    for j in range(1, 1 + sum(k.endswith("/y_rel") for k in resp.psd)):
        colour, ls = WHEELSET_STYLES[j - 1]
        ax2.semilogy(resp.f, np.sqrt(resp.psd[f"wheelset{j}/y_rel"]) * 1e3, color=colour, ls=ls,
                     lw=2.2 if j <= 2 else 1.2, label=f"wheelset {j} y − ζ (r.m.s. "
                     f"{resp.rms[f'wheelset{j}/y_rel'] * 1e3:.2f} mm)")
    ax2.semilogy(resp.f, np.sqrt(resp.psd["wheelset1/zeta"]) * 1e3, color="k", lw=0.8, ls=":",
                 label=f"alignment ζ (r.m.s. {resp.rms['wheelset1/zeta'] * 1e3:.2f} mm)")
    ax2.set(xlabel="frequency [Hz]", ylabel="sqrt(PSD) [mm/√Hz]",
            title="wheelsets relative to the rail (front bogie dark and solid, rear bogie light and dashed)")
    for a in (ax, ax3, ax2):
        a.legend(fontsize=8)
        a.grid(alpha=0.3, which="both")
    log_y_axes(ax, ax3, ax2)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _stop(proc: subprocess.Popen) -> None:
    """End a worker that got no job (the command failed before its results): EOF makes it exit."""
    assert proc.stdin is not None  # started with stdin=PIPE
    if proc.poll() is None:
        try:
            proc.stdin.close()
            proc.wait(timeout=5)
        except Exception:
            proc.kill()


class FigureWorker:
    """A process that draws figures: started early (it imports matplotlib meanwhile), given each
    figure's data when it is ready, waited for at the end. A job is (path, "module:function",
    args): the worker calls function(path, *args). A figure the worker did not write (it died,
    or the function raised there) is drawn in this process by :meth:`wait`, so a job is never lost."""

    def __init__(self, preload: tuple[str, ...] = (), warm_up: bool = True) -> None:
        """``preload``: modules the jobs' functions and data need (imported while waiting);
        ``warm_up``: draw a throw-away figure while waiting (worth it when the worker waits
        longer than 0.1 s for its first job, as the run command's does)."""
        root = str(Path(__file__).resolve().parent.parent.parent)  # the checkout holding mbsrail/
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")])))
        env["MBSRAIL_FIGURE_WARM_UP"] = "1" if warm_up else "0"
        # its own session: a Ctrl-C at the terminal goes to the command, which decides
        self.proc = subprocess.Popen([sys.executable, "-m", "mbsrail.outputs.plots", *preload], stdin=subprocess.PIPE,
                                     env=env, start_new_session=True)
        self._jobs: list[tuple[Path, str, tuple]] = []
        self._finalizer = weakref.finalize(self, _stop, self.proc)

    def submit_job(self, path: Path, function: str, *args) -> None:
        job = (Path(path), function, args)
        self._jobs.append(job)
        assert self.proc.stdin is not None  # started with stdin=PIPE
        try:
            pickle.dump(job, self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self.proc.stdin.flush()
        except OSError:  # the worker died: wait() draws it here
            pass

    def submit(self, path: Path, scene, result: RunResult, summary: dict) -> None:
        """The run's floor figure (one per worker)."""
        if not self._jobs:
            self.submit_job(path, "mbsrail.outputs.plots:render_floor_figure", figure_data(scene, result, summary))

    @property
    def submitted(self) -> bool:
        return bool(self._jobs)

    def stop(self) -> None:
        """End the worker now, without drawing what it has not drawn yet: a failed or interrupted
        command, or one that draws nothing, does not wait for its imports (nor spend a core on them)."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        try:
            if self.proc.stdin is not None:
                self.proc.stdin.close()
        except OSError:  # what it had not read yet: nobody reads it now
            pass
        self._finalizer.detach()

    def wait(self, timeout: float = 120.0) -> Path | None:
        """The run's figure: :meth:`wait_all`'s first path, None if nothing was submitted."""
        paths = self.wait_all(timeout)
        return paths[0] if paths else None

    def wait_all(self, timeout: float = 120.0) -> list[Path]:
        """Block until every submitted figure is written; draw here what the worker did not.
        Returns the paths in submission order (a figure that failed here too is missing there)."""
        if not self._jobs:  # EOF: the worker exits by itself (callers that must not wait: stop())
            self._finalizer()
            return []
        try:
            if self.proc.stdin is not None:
                self.proc.stdin.close()  # EOF: the worker ends after the last job
        except OSError:
            pass
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self._finalizer.detach()
        for path, function, args in self._jobs:
            if not path.exists():
                try:
                    _resolve(function)(path, *args)
                except Exception:  # noqa: BLE001 - the caller sees the missing file
                    path.unlink(missing_ok=True)
        return [path for path, _, _ in self._jobs]


def _resolve(function: str):
    module, name = function.split(":")
    return getattr(importlib.import_module(module), name)


def _warm_up() -> None:
    """A small throw-away figure of the same elements (lines, a log axis, legends, text, PNG): the
    fonts, the mathtext parser and the renderer are loaded while the worker waits for its data,
    which takes 30-50 ms off the first real figure (0.1 s of otherwise idle time)."""

    plt = pyplot()
    fig, (ax_t, ax_f) = fixed_title_subplots(plt, 2, 1, figsize=(4, 3))
    x = np.linspace(0.0, 1.0, 50)
    ax_t.plot(x, x, lw=0.7, label="warm-up (RMS 0.1 m/s²)")
    ax_t.axvspan(0.0, 0.2, color="0.9")
    ax_t.set(xlabel="time [s]", ylabel="lateral acceleration [m/s²]", title="warm-up")
    ax_t.legend(fontsize=8)
    ax_f.semilogy(x, 1e-3 + x, label="PSD")
    ax_f.set_ylim(1e-8, 10.0)
    log_y_axes(ax_f)
    ax_f.legend(fontsize=8)
    for ax in (ax_t, ax_f):
        ax.grid(alpha=0.3, which="both")
    fig.savefig(io.BytesIO(), dpi=110, format="png")
    plt.close(fig)


def _job_waiting() -> bool:
    """Whether a job is on stdin already (then a warm-up would only delay it)."""
    try:
        return bool(select.select([sys.stdin.buffer], [], [], 0.0)[0])
    except (OSError, ValueError):  # not a selectable pipe: warm up as if none had come
        return False


def _serve() -> int:
    """Worker side: import matplotlib, then draw each job read from stdin until EOF."""

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import matplotlib  # lazy: matplotlib 310 ms at import (tools/import_costs.py)

    matplotlib.use("Agg")

    import matplotlib.pyplot  # noqa: F401  (the import is the work done ahead of the data)

    for module in sys.argv[1:]:  # what unpickling the jobs and drawing them imports, also ahead
        importlib.import_module(module)
    if os.environ.get("MBSRAIL_FIGURE_WARM_UP") == "1" and not _job_waiting():
        _warm_up()
    parent = os.getppid()
    written = []
    while True:
        try:
            path, function, args = pickle.load(sys.stdin.buffer)
        except EOFError:
            break
        try:
            _resolve(function)(path, *args)
            written.append(Path(path))
        except Exception as exc:  # noqa: BLE001 - the command draws it itself
            Path(path).unlink(missing_ok=True)
            print(f"figure worker: {path.name}: {type(exc).__name__}: {exc}", file=sys.stderr)
        if os.getppid() != parent:
            break
    if os.getppid() != parent:  # the command died meanwhile (SIGKILL): leave no debris in its folders
        for p in written:
            p.unlink(missing_ok=True)
    return 0


if __name__ == "__main__":
    from mbsrail.core.process import exit_command

    exit_command(_serve())
