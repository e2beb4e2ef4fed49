"""Grouping short runs into Dask tasks, so the per-task cost (~3 ms) stays small against the work."""
from __future__ import annotations

from mbsrail.studies.journal import StudyRun
from mbsrail.studies.schema import LoadedStudy

TARGET_TASK_S = 0.2  # batch short runs up to about this much work per task (Dask costs ~3 ms a task)


TASKS_PER_WORKER = 8  # but keep at least this many tasks per worker, for load balance


def _item(loaded: LoadedStudy, t) -> dict:
    rule = loaded.study.step
    return {
        "task_id": t.task_id, "point": t.point, "seed": t.seed, "values": t.values, "scene": t.scene,
        "input_hash": t.input_hash, "error": t.error, "blocks": loaded.study.report.blocks,
        "source": f"{loaded.path}: point {t.point}, seed {t.seed}",
        "step_rule": rule.model_dump() if rule is not None and not isinstance(rule, float) else None,
        "stability": list(loaded.study.report.stability),  # issue 10: linear critical speed per point
    }


def _estimate(item: dict, timing: dict | None) -> float:
    """Seconds one run will take on a worker (for batching and longest-first ordering)."""
    sc = item["scene"]
    if sc is None:
        return 0.0
    sim = sc["simulation"]
    step = sim["step"]
    if item.get("step_rule"):
        step = min(step, item["step_rule"]["max"])
        # the RK4 limit shrinks roughly as 1/speed below ~60 km/h (creep stiffness ~ 1/V)
        step = min(step, item["step_rule"]["safety"] * 0.0011 * sc["track"]["speed_kmh"] / 20.0)
    steps = sim["duration"] / step
    per_step = timing["s_per_step"] if timing else 2e-5
    fixed = timing["fixed_s"] if timing else 0.02
    return steps * per_step + fixed * (1 + sc["track"]["speed_kmh"] / 200.0)


def make_batches(runs: list[StudyRun], n_workers: int, batch: int | str, timing: dict | None) -> list[tuple]:
    """[(study index, [items]), ...], longest first; ``batch`` 'auto' packs runs up to
    TARGET_TASK_S per task while leaving >= TASKS_PER_WORKER tasks per worker for load balance."""
    out = []
    for si, r in enumerate(runs):
        items = [_item(r.loaded, t) for t in r.todo]
        est = [_estimate(it, timing) for it in items]
        b = batch if batch != "auto" else r.loaded.study.batch
        if b == "auto":
            mean = sum(est) / len(est) if est else 1.0
            b = max(1, int(TARGET_TASK_S // max(mean, 1e-6)))
            total_runs = sum(len(x.todo) for x in runs)
            b = max(1, min(b, total_runs // max(TASKS_PER_WORKER * n_workers, 1)))
        order = sorted(range(len(items)), key=lambda i: -est[i])
        for k in range(0, len(order), int(b)):
            chunk = [items[i] for i in order[k:k + int(b)]]
            out.append((si, chunk, sum(est[i] for i in order[k:k + int(b)])))
    out.sort(key=lambda x: -x[2])
    return [(si, chunk) for si, chunk, _ in out]


# --------------------------------------------------------------------------------------------
