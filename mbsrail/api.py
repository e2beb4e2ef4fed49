"""The public Python API: ``load_scene``, ``simulate``, ``linearize`` (exported by :mod:`mbsrail`).

Every command (``run``, the study workers, ``crosscheck``, the analyses) goes through these, so a
notebook gets exactly what the command line gets::

    import mbsrail
    scene = mbsrail.load_scene("scenes/ref.yaml", overrides={"track.speed_kmh": 160})
    run = mbsrail.simulate(scene, engine="reference")
    run["wheelset1/y"], run.summary.rms_lateral_acceleration["front"], run.status
    lin = mbsrail.linearize(scene, speed_kmh=250)
    case = mbsrail.steady_curving(scene, radius=1200, cant=0.12, speed_kmh=160)
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mbsrail.analyses.curving_cases import check_case, check_direction, solve_case
from mbsrail.analyses.safety import flange_angle_deg, nadal_limit
from mbsrail.engines import get_engine
from mbsrail.errors import InputError
from mbsrail.model import build_model
from mbsrail.model.linear import LinearModel
from mbsrail.runs.driver import prepare, run_model, stability
from mbsrail.runs.frequency_run import simulate_frequency
from mbsrail.runs.handle import Run
from mbsrail.scene.schema import Scene, SceneError, apply_overrides, scene_dict, scene_from_dict
from mbsrail.scene.schema import load_scene as _load_file

if TYPE_CHECKING:
    from mbsrail.analyses.curving_cases import CurvingCase


def load_scene(path_or_dict: str | Path | Mapping[str, Any] | Scene,
               overrides: Mapping[str, Any] | list[str] | None = None) -> Scene:
    """A validated :class:`~mbsrail.scene.schema.Scene` from a YAML file, a plain dict or a scene, with
    dotted-key ``overrides`` (``{"track.speed_kmh": 160}`` or ``["track.speed_kmh=160"]``).
    Raises :class:`~mbsrail.scene.schema.SceneError` with the same messages as the command line."""
    if isinstance(path_or_dict, Scene):
        if not overrides:
            return path_or_dict
        return scene_from_dict(apply_overrides(scene_dict(path_or_dict), _as_overrides(overrides)),
                               source=path_or_dict.name)
    if overrides is not None and not isinstance(overrides, (Mapping, list, tuple)):
        raise SceneError(f"overrides: a dict {{'track.speed_kmh': 160}} or a list ['track.speed_kmh=160'], "
                         f"got {type(overrides).__name__} {overrides!r:.60}")
    if isinstance(path_or_dict, Mapping):
        data = dict(path_or_dict)
        if overrides:
            data = apply_overrides(data, _as_overrides(overrides))
        return scene_from_dict(data, source="scene (dict)")
    if not isinstance(path_or_dict, (str, Path)):
        raise SceneError(f"scene: a Scene, a path to a scene YAML file or a dict, got "
                         f"{type(path_or_dict).__name__} {path_or_dict!r:.60}")
    return _load_file(path_or_dict, _as_overrides(overrides) if overrides else None)


def _as_overrides(overrides: Mapping[str, Any] | list[str]) -> dict[str, Any] | list[str]:
    return list(overrides) if isinstance(overrides, (list, tuple)) else dict(overrides)


def _with_engine(scene: Scene, engine: str | None, speed_kmh: float | None = None) -> Scene:
    changes: dict[str, Any] = {}
    if engine is not None and engine != scene.simulation.engine:
        changes["simulation.engine"] = engine
    if speed_kmh is not None and speed_kmh != scene.track.speed_kmh:
        changes["track.speed_kmh"] = speed_kmh
    return load_scene(scene, changes) if changes else scene


def step_limit(scene: Scene) -> dict:
    """The scene engine's fixed-step stability limit (``rk4_step_limit_s``) and fastest
    eigenvalue (``max_abs_eigenvalue_1_s``) about centred running; pass it on to :func:`simulate`
    as ``step_info`` to avoid computing it twice."""

    return stability(build_model(scene))


def simulate(scene: Scene | str | Path | Mapping[str, Any], *, engine: str | None = None,
             sinks: Iterable[Any] = (), progress: Callable[[float], None] | None = None,
             should_stop: Callable[[], bool] | None = None, step_info: dict | None = None) -> Run:
    """Run a scene on its engine (or ``engine``). ``sinks`` get every output sample once
    (``write(t, channels)``) and the summary at the end (``close(summary_dict)``); a sink that
    fails is dropped with a warning and the run goes on. Invalid input raises
    :class:`~mbsrail.scene.schema.SceneError` before anything runs; a failed or interrupted run
    returns normally with its ``status`` and everything computed up to then. Arguments of the
    wrong kind (a progress that is not callable, a sink without ``write``) are refused up front."""

    sinks = _check_run_args(sinks, progress, should_stop)
    scene = _with_engine(load_scene(scene) if not isinstance(scene, Scene) else scene, engine)
    if scene.simulation.engine == "frequency":  # no time stepping: mbsrail/runs/frequency_run.py

        return simulate_frequency(scene)
    model, checks = prepare(scene, stability_info=step_info)
    result, summary = run_model(scene, model, checks, progress=progress, sinks=sinks, should_stop=should_stop)
    return Run(scene=scene, result=result, summary=summary, model=model)


def _check_run_args(sinks, progress, should_stop) -> list:
    """The sinks as a list, after checking every argument's kind (a SceneError naming it)."""
    for name, fn in (("progress", progress), ("should_stop", should_stop)):
        if fn is not None and not callable(fn):
            raise SceneError(f"{name}: a function (or None), got {type(fn).__name__} {fn!r:.60}")
    if isinstance(sinks, (str, bytes)) or not isinstance(sinks, Iterable):
        raise SceneError(f"sinks: a list of sinks (objects with write(t, channels) and close(summary)), "
                         f"got {type(sinks).__name__}")
    out = list(sinks)
    for k, s in enumerate(out):
        missing = [m for m in ("write", "close") if not callable(getattr(s, m, None))]
        if missing:
            raise SceneError(f"sinks[{k}]: a {type(s).__name__} has no {' and no '.join(missing)} method; a sink "
                             f"needs write(t, channels) and close(summary)")
    return out


def linearize(scene: Scene | str | Path | Mapping[str, Any], *, engine: str | None = None,
              speed_kmh: float | None = None) -> LinearModel:
    """The vehicle linearised about centred running on the design alignment at the scene's speed
    (or ``speed_kmh``) by its engine (or ``engine``): M, C, K (21 coordinates), the 38-state A,
    the alignment input matrices where the engine provides them, and ``eigen()``."""

    if speed_kmh is not None and (isinstance(speed_kmh, bool) or not isinstance(speed_kmh, (int, float))):
        raise SceneError(f"speed_kmh: a speed in km/h (a number), got {type(speed_kmh).__name__} {speed_kmh!r:.60}")
    scene = _with_engine(load_scene(scene) if not isinstance(scene, Scene) else scene, engine, speed_kmh)
    if not math.isfinite(scene.track.speed_kmh) or scene.track.speed_kmh <= 0:
        raise SceneError(f"speed_kmh: must be a positive speed, got {scene.track.speed_kmh}")
    return get_engine(scene.simulation.engine).linearize(build_model(scene, alignment=False))


def steady_curving(scene: Scene | str | Path | Mapping[str, Any], *, radius: float, cant: float = 0.0,
                   speed_kmh: float | None = None, direction: str = "left") -> CurvingCase:
    """The quasi-static steady state of the scene's vehicle in the body of a constant curve of
    ``radius`` [m] and ``cant`` [m, the outer rail's height above the inner] turning ``direction``
    ('left' or 'right'), at ``speed_kmh`` (default the scene's), every velocity zero (Newton on the
    one right-hand side, by continuation from a larger radius when needed; the scene's own route
    and irregularity are not used). Returns a
    :class:`~mbsrail.analyses.curving_cases.CurvingCase`: ``a_nc`` [m/s2], ``cant_deficiency``
    [m], ``wheelsets`` (per wheelset, SI: ``y``, ``aoa``, ``Y_left`` ... ``sum_y``), ``rows()``
    (the rows of ``mbsrail curving``'s curving.csv, in its units), ``ok`` and ``failure`` (why
    there is no valid steady state: no convergence, a wheel lifting, flange climbing beyond
    Nadal; the last state is kept). Arguments out of range raise
    :class:`~mbsrail.scene.schema.SceneError` naming them."""

    scene = load_scene(scene) if not isinstance(scene, Scene) else scene
    speed = scene.track.speed_kmh if speed_kmh is None else speed_kmh
    try:
        check_case(radius, cant, speed)
        check_direction(direction)
    except InputError as exc:
        raise SceneError(str(exc)) from None
    model = build_model(scene, alignment=False)
    nadal = nadal_limit(math.radians(flange_angle_deg(scene, model)[0]), float(scene.contact.mu))
    return solve_case(model, float(radius), float(cant), float(speed), direction, nadal)
