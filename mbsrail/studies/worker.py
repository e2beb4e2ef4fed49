"""What runs on a Dask worker: a batch of (point, realisation) runs -> one table row each.

Kept free of Dask imports so it can be tested and profiled in-process. A run's failure never
raises out of :func:`run_batch`: invalid input (``SceneError``, e.g. a step beyond the RK4 limit)
gives status ``invalid``, any other exception status ``failed``, both with the message; a
simulation that diverges or derails keeps its own status. Only a lost worker or a broken task
(e.g. unpicklable) reaches Dask, which retries it.
"""
from __future__ import annotations

import math
import os
import socket
import time
import traceback
from typing import Any

import numpy as np

from mbsrail.api import load_scene, simulate, step_limit
from mbsrail.core.channels import FLOOR_POINTS
from mbsrail.errors import InputError
from mbsrail.scene.schema import scene_from_dict, scene_hash
from mbsrail.stability.locus import point_stability

_WARM: dict | None = None


def warmup() -> dict:
    """Import the engine and load its compiled (numba, cached on disk) code in this process; run
    once per worker before any task so that no task pays for it. Returns timings used to size
    batches: ``s_per_step`` (RK4 step incl. output) and ``fixed_s`` (model build + checks)."""
    global _WARM
    if _WARM is not None:
        return _WARM
    t0 = time.perf_counter()

    scene = load_scene({}, {"simulation.duration": 1.0, "simulation.transient": 0.5})
    simulate(scene)  # first call: loads / compiles the numba code
    t1 = time.perf_counter()
    ta = time.perf_counter()
    run = simulate(scene)
    total, sim_wall = time.perf_counter() - ta, run.summary.wall_time_s
    n_steps = round(scene.simulation.duration / scene.simulation.step)
    _WARM = {
        "load_s": t1 - t0,
        "s_per_step": sim_wall / n_steps,
        "fixed_s": max(total - sim_wall, 0.0),
        "pid": os.getpid(),
    }
    return _WARM


def auto_step(scene, rule: dict, info: dict) -> float:
    """Largest h = T_out / n (n = 1, 2, ...) with h <= rule['max'] and h <= safety x RK4 limit
    (``info``: :func:`mbsrail.api.step_limit` of the scene)."""
    limit = info["rk4_step_limit_s"]
    t_out = 1.0 / scene.simulation.output_rate
    h_max = min(float(rule["max"]), float(rule["safety"]) * limit)
    n = max(1, math.ceil(t_out / h_max - 1e-9))
    return t_out / n


def block_se(a: np.ndarray, blocks: int) -> float:
    """Standard error of the RMS of ``a`` from ``blocks`` contiguous blocks (batch means of the
    mean square, delta method). NaN if too short."""
    if a.size < 4 * blocks:
        return float("nan")
    ms = np.array([np.mean(np.square(b)) for b in np.array_split(a, blocks)])
    rms = math.sqrt(float(np.mean(np.square(a))))
    if rms == 0:
        return 0.0
    return float(np.std(ms, ddof=1) / math.sqrt(blocks) / (2.0 * rms))


def empty_row(item: dict) -> dict[str, Any]:
    row: dict[str, Any] = {"task_id": item["task_id"], "point": item["point"], "seed": item["seed"]}
    row.update(item["values"])
    row.update({
        "status": "", "message": "", "critical_point": None,
        **{f"rms_{p}": math.nan for p in FLOOR_POINTS},
        **{f"rms_{p}_se_run": math.nan for p in FLOOR_POINTS},
        **{f"max_abs_a_{p}": math.nan for p in FLOOR_POINTS},
        "max_abs_Y_Q": math.nan, "max_flange_force_N": math.nan,
        "step_s": math.nan, "simulated_s": math.nan, "run_time_s": math.nan, "task_time_s": math.nan,
        "input_hash": item["input_hash"], "scene_hash": "", "engine": "", "worker": "",
    })
    for k in item.get("stability") or ():  # issue 10: linear stability of the point
        row[{"critical_speed": "critical_speed_kmh", "min_damping": "min_damping"}[k]] = math.nan
    return row


def _f(x) -> float:
    return math.nan if x is None else float(x)


def run_one(item: dict) -> dict[str, Any]:
    t0 = time.perf_counter()
    row = empty_row(item)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    try:
        if item.get("error"):
            raise _Invalid(item["error"])

        try:
            scene = scene_from_dict(item["scene"], source=item.get("source", "study point"))
            rule = item.get("step_rule")
            info = None
            if rule and scene.simulation.integrator == "rk4" and scene.simulation.engine == "reference":
                info = step_limit(scene)  # once: the step rule and the step check share it
                h = auto_step(scene, rule, info)
                if h != scene.simulation.step:
                    scene = load_scene(scene, {"simulation.step": h})
            run = simulate(scene, step_info=info)
            result, summary = run.result, run.summary
        except InputError as exc:  # a scene or profile file error
            raise _Invalid(str(exc)) from None
        rms = summary.rms_lateral_acceleration or {}
        peak = summary.max_abs_lateral_acceleration or {}
        transient = scene.simulation.transient
        m = result.t >= transient - 1e-12
        blocks = int(item.get("blocks", 4))
        for p in FLOOR_POINTS:
            row[f"rms_{p}"] = _f(rms.get(p))
            row[f"max_abs_a_{p}"] = _f(peak.get(p))
            a = result.channels.get(f"floor/{p}/a_y")
            row[f"rms_{p}_se_run"] = block_se(a[m], blocks) if a is not None else math.nan
        row.update(
            status=str(summary.status), message=summary.message or "",
            critical_point=summary.critical_point,
            max_abs_Y_Q=_f(summary.max_abs_Y_Q), max_flange_force_N=_f(summary.max_flange_force_N),
            step_s=scene.simulation.step, simulated_s=_f(summary.simulated_s),
            run_time_s=_f(summary.wall_time_s), scene_hash=scene_hash(scene), engine=summary.engine,
        )
        if item.get("stability"):  # issue 10: linear critical speed and least damping of the point

            row.update(point_stability(scene, item["stability"]))
    except _Invalid as exc:
        row.update(status="invalid", message=str(exc))
    except Exception as exc:  # noqa: BLE001 - recorded in the table, the study goes on
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" (at {os.path.basename(tb[-1].filename)}:{tb[-1].lineno})" if tb else ""
        row.update(status="failed", message=f"{type(exc).__name__}: {exc}{where}")
    row["task_time_s"] = time.perf_counter() - t0
    return row


class _Invalid(Exception):
    pass


def run_batch(items: list[dict]) -> list[dict[str, Any]]:
    """One Dask task: several short runs in a row (amortises the per-task overhead)."""
    if _WARM is None:
        try:
            warmup()
        except Exception:  # noqa: BLE001 - the runs themselves will report the problem
            pass
    return [run_one(it) for it in items]
