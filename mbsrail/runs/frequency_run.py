"""A frequency-engine run as a :class:`mbsrail.Run`: empty time channels, the spectra, the same
summary keys as a time-domain run, and the run folder (summary.json, scene.yaml, an empty
timeseries.parquet, spectra.parquet, psd.png; no MCAP, there is no time history).

:func:`mbsrail.simulate`, the run command and the study worker call into here when
``simulation.engine`` is ``frequency``.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mbsrail.analyses.criteria import assess_spectrum
from mbsrail.analyses.modes import hunting_frequency
from mbsrail.core.channels import FLOOR_POINTS, unit_of
from mbsrail.core.results import RunResult, Status
from mbsrail.engines import get_engine
from mbsrail.engines.base import Samples
from mbsrail.engines.frequency import FrequencyResponse, UnstableError, expected_max, model_of, respond
from mbsrail.model import build_model
from mbsrail.model.linear import LinearModel, modes_of
from mbsrail.outputs.plots import psd_figure
from mbsrail.outputs.run_folder import (
    SUMMARY,
    atomic_write,
    open_run_dir,
    release_run_dir,
    sync_dir,
    temporary_name,
    write_run,
    write_summary,
)
from mbsrail.outputs.run_folder import _float_column as float_column
from mbsrail.outputs.summary import Summary
from mbsrail.runs.handle import Run
from mbsrail.scene.schema import Scene, provenance

SPECTRA = "spectra.parquet"
PSD_FIGURE = "psd.png"


@dataclass
class FrequencyRun(Run):
    """:class:`mbsrail.Run` of the frequency engine; ``response`` holds the transfer functions."""

    response: FrequencyResponse | None = None

    @property
    def spectra(self):
        """One-sided PSDs [unit^2/Hz] of every output, indexed by frequency f [Hz]."""
        if self.response is None:
            raise ValueError("this run has no response (it failed before its spectra were computed)")
        return self.response.spectra()

    def save(self, run_dir: str | Path, overwrite: bool = False) -> dict[str, Path]:
        return write_frequency_run(open_run_dir(Path(run_dir), self.scene.name, overwrite=overwrite), self)


def _max_entries(resp, T: float, cc) -> dict:
    """Expected maxima over the statistics window (Davenport, Gaussian): the time-domain keys;
    ``cc`` the model's contact constants (the static wheel load Q0, the flange clearance)."""
    f, wf = resp.f, resp.weights
    w2 = (2 * np.pi * f) ** 2

    def emax(name: str) -> float:
        s = resp.rms[name]
        rate = math.sqrt(max(float(wf @ (w2 * resp.psd[name])), 0.0))
        return expected_max(s, rate, T)

    out: dict[str, Any] = {"max_abs_lateral_acceleration": {p: emax(f"floor/{p}/a_y") for p in FLOOR_POINTS},
                           "max_abs_y_rel": {w: emax(f"{w}/y_rel") for w in resp.wheelsets}}
    Q0, half = cc.Q0, cc.half_sigma
    ymax = max(emax(f"{w}/wheel{k}/Y") for w in resp.wheelsets for k in (1, 2))
    qmax = max(emax(f"{w}/wheel{k}/Q") for w in resp.wheelsets for k in (1, 2))
    out["max_abs_guidance_force_N"] = ymax
    out["max_abs_Y_Q"] = ymax / max(Q0 - qmax, 1e-9)
    out["min_wheel_load_N"] = Q0 - qmax
    # a Gaussian extreme of y - zeta says nothing about a flange force (the flange clips the tail):
    # null here, and the contact probability instead (flange_contact_probability)
    out["max_flange_force_N"] = math.nan
    out["flange_contact_probability"] = {
        w: (math.erfc(half / (math.sqrt(2) * resp.rms[f"{w}/y_rel"])) if resp.rms[f"{w}/y_rel"] > 0 else 0.0)
        for w in resp.wheelsets}
    return out


def _hunting_f0(scene: Scene, resp, model) -> float:
    """f0 of the EN 14363 band (:func:`mbsrail.analyses.modes.hunting_frequency`): of the
    response's own state matrix and eigen-decomposition (the tangent linearisation), else (the
    statistical one keeps no single A) of the reference engine's linearisation of the scene."""
    if resp.A is None or resp.eigenvectors is None:
        return hunting_frequency(get_engine("reference").linearize(build_model(scene, alignment=False)))
    lay = model.layout
    M = np.diag(np.concatenate([model.mass, np.full(lay.n_wheelsets, model.contact.J_yw)]))
    zero = np.zeros_like(M)
    lin = LinearModel(speed_kmh=model.run.speed_kmh, engine="frequency", M=M, C=zero, K=zero, A=resp.A, layout=lay)
    return hunting_frequency(lin, modes_of(resp.eigenvalues, resp.eigenvectors, lay.n_dof))


def summary_of(scene: Scene, resp, model) -> Summary:
    derived = model.derived
    sim = scene.simulation
    T = sim.duration - sim.transient
    rms = resp.rms_floor
    d = {
        "status": Status.OK, "message": "", **provenance(scene), "engine": "frequency",
        "speed_kmh": scene.track.speed_kmh, "duration_s": sim.duration, "simulated_s": 0.0,
        "wall_time_s": resp.wall_time_s, "real_time_factor": None,
        "statistics_window_s": [float(sim.transient), float(sim.duration)],
        "rms_lateral_acceleration": rms, "critical_point": resp.critical_point,
        "comfort": resp.comfort,
        **_max_entries(resp, T, model.contact),
        "derived": {k: (float(v) if isinstance(v, (int, float, np.floating)) else v) for k, v in derived.items()},
        "engine_info": {"frequencies": resp.info.get("frequencies")},
    }
    from mbsrail.runs.driver import warnings  # the command layer (runner imports this module): not at the top

    d["warnings"] = warnings(scene, d)
    p_max = max(d["flange_contact_probability"].values())
    if p_max > 1e-3:
        d["warnings"].append(
            f"flange contact: |y_w - zeta| exceeds sigma/2 {p_max:.1%} of the time (Gaussian estimate)"
            + ("; the table linearised at contact.equivalent_amplitude has no flange contact (the time-domain "
               "engines have it)" if scene.contact.geometry == "profiles" else
               "; the tangent linearisation leaves the flange out, use simulation.linearisation: statistical"
               if resp.method == "tangent" else "; the flange is in as its equivalent spring"))
    if model.criteria.enabled:  # the EN 14363 quantities, as the time-domain runs report them
        try:
            d["instability"] = assess_spectrum(model.criteria, resp.f, resp.psd, resp.weights,
                                               lambda: _hunting_f0(scene, resp, model))
            if not d["instability"]["stable"]:
                d["warnings"].append(d["instability"]["message"])
        except Exception as exc:  # the criteria must not cost the user the run
            d["instability"] = {"evaluated": False, "message": f"instability criteria not evaluated: {exc}"}
    d["curving"] = None  # the curving outputs are time-domain channels (the frequency engine runs no curves)
    if scene.output.safety.enabled:  # mbsrail/analyses/safety.py processes time series: there are none here
        d["safety"] = {"evaluated": False, "verdict": "not evaluated",
                       "message": "safety: the EN 14363 processing (20 Hz low-pass, 2 m sliding means, percentiles) "
                                  "needs a time series; run a time-domain engine (simulation.engine: reference or "
                                  "exudyn) for the processed values"}
    lam = resp.eigenvalues
    least = lam[lam.imag > 0][np.argmax(lam[lam.imag > 0].real / np.abs(lam[lam.imag > 0]))] if (lam.imag > 0).any() else None
    d["method"] = resp.method
    d["frequency_domain"] = {
        "method": resp.method,
        "note": "stationary response of the linearised vehicle (exact r.m.s. of the linear model); maxima are "
                "Davenport's expected extremes of a Gaussian process over the statistics window",
        **{k: v for k, v in resp.info.items()},
        "rms": {k: v for k, v in resp.rms.items()},
        "least_damped_mode": None if least is None else {
            "frequency_hz": float(least.imag / (2 * np.pi)), "damping_ratio": float(-least.real / abs(least))},
    }
    if resp.method == "statistical":
        d["frequency_domain"]["equivalent_gains"] = resp.gains
        d["frequency_domain"]["iterations"] = resp.iterations
    return Summary.from_dict(d)


def _unstable_summary(scene: Scene, message: str, derived: dict) -> Summary:
    sim = scene.simulation
    return Summary.from_dict({
        "status": Status.FAILED, "message": message, **provenance(scene), "engine": "frequency",
        "speed_kmh": scene.track.speed_kmh, "duration_s": sim.duration, "simulated_s": 0.0, "wall_time_s": 0.0,
        "real_time_factor": None, "statistics_window_s": [float(sim.transient), float(sim.duration)],
        "rms_lateral_acceleration": {p: None for p in FLOOR_POINTS}, "critical_point": None,
        "derived": derived, "warnings": [], "engine_info": {}, "method": sim.linearisation})


def simulate_frequency(scene: Scene, raise_unstable: bool = False) -> FrequencyRun:
    """The frequency engine's :class:`FrequencyRun`. Unsupported input raises SceneError; a
    vehicle unstable at the scene's speed gives status ``failed`` with the unstable mode and the
    linear critical speed in the message (or raises :class:`UnstableError`, ``raise_unstable``)."""
    model = model_of(scene)
    empty = Samples.empty(model.layout)
    try:
        resp = respond(model)
    except UnstableError as exc:
        if raise_unstable:
            raise
        result = RunResult(t=empty.t, channels=empty.channels(), status=Status.FAILED, message=str(exc),
                           engine="frequency")
        return FrequencyRun(scene=scene, result=result, summary=_unstable_summary(scene, str(exc), model.derived),
                            model=model)
    result = RunResult(t=empty.t, channels=empty.channels(), status=Status.OK, message="",
                       wall_time_s=resp.wall_time_s, engine="frequency", info={})
    return FrequencyRun(scene=scene, result=result, summary=summary_of(scene, resp, model), model=model,
                        response=resp)


def write_spectra(path: Path, scene: Scene, resp) -> None:
    cols = {"f": resp.f, "weight": resp.weights}
    cols.update(resp.psd)

    def unit(k: str) -> str:
        q = k.rsplit("/", 1)[-1]
        return "N" if q == "sum_Y" else ("-" if q.startswith("nu_") else unit_of(k) or "-")

    units = {k: f"({unit(k)})^2/Hz" for k in resp.psd}
    meta = {"mbsrail": json.dumps({**provenance(scene), "method": resp.method, "units": units,
                                   "note": "one-sided PSD per Hz on the quadrature nodes; variance = sum(weight * psd)"})}
    # Table.from_arrays of buffers: pa.table(dict) imports pandas (0.14-0.8 s) to check for its types
    table = pa.Table.from_arrays([float_column(v) for v in cols.values()], names=list(cols))
    pq.write_table(table.replace_schema_metadata(meta), path, compression="zstd")


def psd_figure_data(scene: Scene, resp) -> tuple[SimpleNamespace, SimpleNamespace]:
    """Plain stand-ins for (scene, resp) with what :func:`mbsrail.outputs.plots.psd_figure` draws: the
    figure worker gets them (pickled) and needs neither the scene's schema nor the engine."""
    keys = [f"floor/{p}/a_y" for p in FLOOR_POINTS] + ["bogie1/a_y", "bogie2/a_y", "wheelset1/zeta"] + [
        f"{w}/y_rel" for w in resp.wheelsets]
    keys = [k for k in keys if k in resp.psd]  # a two-axle vehicle has no bogie frames
    sc = SimpleNamespace(name=scene.name, track=SimpleNamespace(
        speed_kmh=scene.track.speed_kmh, irregularity=SimpleNamespace(spectrum=scene.track.irregularity.spectrum)))
    r = SimpleNamespace(f=resp.f, method=resp.method, psd={k: resp.psd[k] for k in keys},
                        rms={k: resp.rms[k] for k in keys}, comfort=resp.comfort)
    return sc, r


def write_frequency_run(run_dir: Path, run: FrequencyRun, figure=None) -> dict[str, Path]:
    """The run folder, each file atomically and ``summary.json`` last; an error (disk full ...)
    propagates and leaves no summary.json (a folder without one is incomplete) and no temporary file. ``figure``: a
    :class:`~mbsrail.outputs.plots.FigureWorker` (started with the command, it has matplotlib imported by
    now) draws psd.png while the spectra are written."""
    assert run.response is not None  # simulate_frequency sets it
    resp = run.response
    finished = False  # summary.json written: the lock file goes with the lock
    draw = run.scene.output.figure and any(resp.rms[f"floor/{p}/a_y"] > 0 for p in FLOOR_POINTS)
    try:
        if draw and figure is not None:  # drawn into atomic_write's temporary name (temporary_name)
            figure.submit_job(temporary_name(run_dir / PSD_FIGURE), "mbsrail.outputs.plots:psd_figure",
                              *psd_figure_data(run.scene, resp))
        paths = {"spectra": atomic_write(run_dir / SPECTRA, lambda tmp: write_spectra(tmp, run.scene, resp))}
        if draw:
            paths["figure"] = atomic_write(run_dir / PSD_FIGURE, lambda tmp: _draw(tmp, run, figure))
        paths = write_run(run_dir, run.scene, run.result, run.summary, release=False) | paths
        write_summary(run_dir, run.summary, {k: p.name for k, p in paths.items()})  # with the spectra and figure
        sync_dir(run_dir)
        finished = True
    except BaseException:
        if figure is not None and figure.submitted:  # end the drawing before removing its file
            figure.stop()
            temporary_name(run_dir / PSD_FIGURE).unlink(missing_ok=True)
        (run_dir / SUMMARY).unlink(missing_ok=True)
        raise
    finally:
        if figure is not None and not figure.submitted:
            figure.stop()
        release_run_dir(run_dir, remove_lock=finished)
    return paths


def _draw(tmp: Path, run: FrequencyRun, figure) -> None:
    """psd.png at ``tmp``: the worker's (it draws here what it could not), or drawn in this process."""
    if figure is None:
        psd_figure(tmp, *psd_figure_data(run.scene, run.response))
        return
    figure.wait()
    if not tmp.is_file():
        raise OSError(f"the figure {tmp.name} was not drawn")
