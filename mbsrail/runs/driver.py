"""One run, without files: scene -> model -> engine (through the one driver) -> result and summary.

:func:`mbsrail.simulate` (and through it the run command and the study workers) goes through
:func:`prepare` then :func:`run_model`, so every run is checked and summarised the same way.
"""
from __future__ import annotations

import math
import sys
from collections.abc import Callable

import numpy as np

from mbsrail.analyses.criteria import assess_run
from mbsrail.analyses.curving_outputs import curving_summary
from mbsrail.analyses.metrics import statistics
from mbsrail.analyses.modes import hunting_frequency
from mbsrail.analyses.safety import assess_run as assess_safety
from mbsrail.core.results import RunResult
from mbsrail.engines import get_engine
from mbsrail.engines.base import (
    drive,
    rk4_stability_limit,  # noqa: F401 (part of the runner's interface)
)
from mbsrail.model import Model, build_model
from mbsrail.outputs.summary import Summary
from mbsrail.scene.schema import Scene, SceneError, provenance


def stability(model: Model) -> dict:
    """The fixed-step limit and fastest eigenvalue, asked of the engine that runs the scene. It
    does not depend on the step, so a caller choosing the step can reuse it in :func:`check_step`."""
    return get_engine(model.run.engine).stability(model)


def check_step(model: Model, info: dict | None = None) -> dict:
    """Refuse a fixed RK4 step beyond the stability limit (a clear input error instead of a
    blow-up seconds later). ``info``: a :func:`stability` result for this model, if known."""
    sim = model.run
    info = dict(info) if info is not None else stability(model)
    h_max = info["rk4_step_limit_s"]
    if sim.integrator == "rk4" and sim.step > h_max:
        t_out = 1.0 / sim.output_rate
        suggest = t_out / math.ceil(t_out / (0.8 * h_max))  # divides the output interval, 20 % margin
        raise SceneError(
            f"simulation.step = {sim.step:g} s is beyond the RK4 stability limit of this scene "
            f"({h_max * 1e3:.2f} ms at {sim.speed_kmh:g} km/h; fastest eigenvalue "
            f"|lambda| = {info['max_abs_eigenvalue_1_s']:.0f} 1/s). Use e.g. simulation.step = {suggest:.6g}."
        )
    return info


def warnings(scene: Scene, summary: dict, processed: bool = False) -> list[str]:
    """Plain-language flags on a run that finished: flange contact, derailment quotient. With
    ``processed`` the quotient is judged by the EN 14363 processing (mbsrail/analyses/safety.py), which
    adds its own warnings, not by its largest single sample."""
    out = []
    yq = summary.get("max_abs_Y_Q")
    if not processed and yq is not None and yq > scene.output.y_q_limit:
        out.append(f"max |Y/Q| = {yq:.2f} exceeds output.y_q_limit = {scene.output.y_q_limit:g}: flange climbing risk")
    fl = summary.get("max_flange_force_N")
    if fl is not None and math.isfinite(fl) and fl > 0:
        out.append(f"flange contact after the transient: a wheelset used up the clearance sigma/2 "
                   f"(max flange force {fl / 1e3:.2f} kN)")
    cache = summary.get("derived", {}).get("geometry_table_cache_error")
    if cache:
        out.append(f"the contact-geometry table was built but could not be cached ({cache}): each run builds it "
                   "again; set MBSRAIL_CACHE to a writable folder")
    return out


def summarise(scene: Scene, model: Model, result: RunResult, extra: dict | None = None) -> Summary:
    sim = scene.simulation
    simulated = round(float(result.t[-1]), 9) if result.t.size else 0.0
    summary = {
        "status": result.status,
        "message": result.message,
        **provenance(scene),
        "engine": result.engine,
        "speed_kmh": scene.track.speed_kmh,
        "duration_s": sim.duration,
        "simulated_s": simulated,
        "wall_time_s": result.wall_time_s,
        "real_time_factor": simulated / result.wall_time_s if result.wall_time_s > 0 else None,
        **statistics(result, sim.transient),
        "derived": {k: (float(v) if isinstance(v, (int, float, np.floating)) else v) for k, v in model.derived.items()},
    }
    summary["curving"] = curving_summary(result.channels, result.t >= sim.transient - 1e-12)  # issue 19 item 4
    summary["warnings"] = warnings(scene, summary, processed=scene.output.safety.enabled)
    n_nc = sum(int(np.count_nonzero(v)) for k, v in result.channels.items() if k.endswith("/not_converged"))
    if n_nc:  # eq. 3.21 cut at max_iter: the normal forces there are not within the tolerance
        summary["warnings"].append(f"the normal-force iteration did not converge within contact.normal_force_max_iter "
                                   f"at {n_nc} wheelset output samples (wheelset<j>/not_converged)")
    if model.criteria.enabled:  # the running-stability criteria (EN 14363 / UIC 518), issue 10
        summary["instability"] = assess_run(model, result, summary["warnings"], lambda: hunting_frequency_of(model))
    if scene.output.safety.enabled:  # EN 14363 running safety, processed: mbsrail/analyses/safety.py
        summary["safety"] = assess_safety(scene, model, result, summary["warnings"])
    if extra:
        summary["checks"] = extra
    summary["engine_info"] = result.info
    return Summary.from_dict(summary)


def hunting_frequency_of(model: Model) -> float:
    """f0 of the EN 14363 band: :func:`mbsrail.analyses.modes.hunting_frequency` of the reference
    engine's linearisation of ``model`` (cheap, and the engines agree on it; about the design
    alignment, so the model's alignment grid does not enter)."""
    return hunting_frequency(get_engine("reference").linearize(model))


def prepare(scene: Scene, model: Model | None = None, stability_info: dict | None = None) -> tuple[Model, dict]:
    """Build the model, ask the engine whether it can run it, and check the step. Raises
    :class:`SceneError` for invalid input (before anything runs or is written)."""
    model = model or build_model(scene)
    engine = get_engine(scene.simulation.engine)
    engine.check_supported(model)
    checks = check_step(model, stability_info)
    return model, checks


class _SinkFeed:
    """Hands every output sample to the sinks exactly once, in order: chunk by chunk while the
    engine runs, then whatever the last (failed) chunk left. A sink that raises is dropped with
    a warning; the run goes on."""

    def __init__(self, sinks: list) -> None:
        self.sinks = list(sinks)
        self.t_sent = -math.inf

    def __call__(self, t: np.ndarray, channels: dict) -> None:
        new = t > self.t_sent + 1e-12
        if not new.any():
            return
        if not new.all():
            t, channels = t[new], {k: v[new] for k, v in channels.items()}
        for s in list(self.sinks):
            try:
                s.write(t, channels)
            except Exception as exc:  # a broken sink (disk full ...) must not stop the run
                print(f"warning: {type(s).__name__} stopped: {exc}", file=sys.stderr)
                self.sinks.remove(s)
        self.t_sent = float(t[-1])

    def close(self, summary: dict) -> None:
        for s in self.sinks:
            try:
                s.close(summary)
            except Exception as exc:  # each sink closes, whatever the others do
                print(f"warning: {type(s).__name__} failed to close: {exc}", file=sys.stderr)


def run_model(
    scene: Scene,
    model: Model,
    checks: dict,
    progress: Callable[[float], None] | None = None,
    sinks: list | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> tuple[RunResult, Summary]:
    """Simulate a model prepared from ``scene`` with its engine through the one driver; the result
    and its summary (whose provenance is the scene's). The sinks are closed with the summary, also
    after a failure or an interruption."""

    engine = get_engine(model.run.engine)
    feed = _SinkFeed(sinks or [])
    try:
        result = drive(engine, model, progress=progress, on_chunk=feed if feed.sinks else None,
                       should_stop=should_stop)
    except Exception as exc:  # an engine error nobody foresaw: close the sinks, then report it
        feed.close({"status": "failed", "message": str(exc)})
        raise
    summary = summarise(scene, model, result, checks)
    if feed.sinks and result.t.size:
        feed(result.t, result.channels)
    feed.close(summary.to_dict())
    return result, summary
