"""Studies on the frequency engine: each run takes milliseconds, so starting a Dask cluster and
warming its workers up (seconds, and the reference engine's compiled code) would cost more than
the study. They run in this process, or for large studies in a few forked processes (the
compiled code is inherited, nothing is loaded twice), through the same worker function
(:func:`mbsrail.studies.worker.run_one`) and journal as the Dask path.

Also the contour figure of a two-key study: the critical point's (largest) r.m.s. over the grid.
"""
from __future__ import annotations

import math
import multiprocessing as mp
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from mbsrail.outputs.plots import pyplot
from mbsrail.studies import worker as W
from mbsrail.studies.execute import Execution, _item, default_workers
from mbsrail.studies.figures import key_label

PARALLEL_FROM = 200  # runs: below this a process pool costs more than it saves


def is_local(runs, scheduler: str | None) -> bool:
    """Frequency-engine studies without a named scheduler run locally."""
    return scheduler is None and all(r.loaded.study.engine == "frequency" for r in runs)


def _batch(items: list[dict]) -> list[dict]:
    return [W.run_one(it) for it in items]


def execute_local(runs, workers: int | None = None, progress: bool = True, on_study_done=None) -> Execution:
    """Every planned run of ``runs``, journalled as it completes; ``on_study_done(run)`` as soon
    as the last run of a study is in (its tables and figure can be made while the next computes)."""
    ex = Execution()
    t0 = time.perf_counter()
    work = [(si, _item(r.loaded, t)) for si, r in enumerate(runs) for t in r.todo]
    left = [len(r.todo) for r in runs]

    def journal(si: int, row: dict) -> None:
        runs[si].journal.append([row])
        left[si] -= 1
        if left[si] == 0 and on_study_done is not None:
            on_study_done(runs[si])

    n = workers or default_workers()
    n = max(1, min(n, len(work) // 50 or 1)) if len(work) >= PARALLEL_FROM else 1
    ex.n_workers = n
    bar = None
    if progress:
        from tqdm import tqdm  # lazy: tqdm 140 ms at import (tools/import_costs.py)

        bar = tqdm(total=len(work), unit="run", file=sys.stderr, mininterval=0.3, leave=False,
                   desc="study (frequency engine, local)")
    try:
        if n == 1:
            ex.n_tasks = 1
            for si, it in work:
                journal(si, W.run_one(it))
                if bar is not None:
                    bar.update(1)
        else:

            size = max(1, math.ceil(len(work) / (8 * n)))
            chunks = [work[k:k + size] for k in range(0, len(work), size)]
            ex.n_tasks = len(chunks)
            with ProcessPoolExecutor(n, mp_context=mp.get_context("fork")) as pool:
                futs = {pool.submit(_batch, [it for _, it in c]): c for c in chunks}

                for fut in as_completed(futs):
                    c = futs[fut]
                    rows = fut.result()
                    for (si, _), row in zip(c, rows):
                        journal(si, row)
                    if bar is not None:
                        bar.update(len(rows))
    except KeyboardInterrupt:
        ex.interrupted = True
    finally:
        if bar is not None:
            bar.close()
    ex.wall_s = time.perf_counter() - t0
    return ex


def contour_figure(run) -> Path | None:
    """A filled contour of the critical point's r.m.s. over a two-key grid study (log axes for
    log ranges), with every floor point's minimum marked. None for other studies."""
    loaded = run.loaded
    pts = run.outputs.get("points")
    if len(loaded.keys) != 2 or pts is None or loaded.study.combine != "grid":
        return None
    kx, ky = loaded.keys
    xs = sorted({p[kx] for p in loaded.points})
    ys = sorted({p[ky] for p in loaded.points})
    Z = np.full((len(ys), len(xs)), np.nan)
    Zp = {p: np.full_like(Z, np.nan) for p in ("centre", "front", "rear")}
    for _, r in pts.iterrows():
        i, j = ys.index(r[ky]), xs.index(r[kx])
        vals = {p: float(r[f"rms_{p}_mean"]) for p in Zp}
        for p in Zp:
            Zp[p][i, j] = vals[p]
        Z[i, j] = max(vals.values())

    plt = pyplot()

    fig, ax = plt.subplots(figsize=(8, 6.5), constrained_layout=True)
    X, Y = np.meshgrid(xs, ys)
    from matplotlib.colors import LogNorm  # lazy: matplotlib.colors 390 ms at import (tools/import_costs.py)

    zmin, zmax = float(np.nanmin(Z)), float(np.nanmax(Z))
    levels = np.geomspace(zmin, zmax * (1 + 1e-9), 25) if zmax > zmin > 0 else 24  # log: the range spans decades
    cs = ax.contourf(X, Y, Z, levels=levels, cmap="viridis", norm=LogNorm() if not isinstance(levels, int) else None)
    ax.contour(X, Y, Z, levels=cs.levels[::3], colors="k", linewidths=0.4)
    fig.colorbar(cs, ax=ax, label="critical-point r.m.s. lateral acceleration [m/s²] (log levels)", format="%.3g")
    if np.isfinite(Z).any():
        imin, jmin = np.unravel_index(np.nanargmin(Z), Z.shape)
        ax.plot(xs[jmin], ys[imin], "w*", ms=14, mec="k", label=f"minimum {Z[imin, jmin]:.4f} m/s² at {kx.split('.')[-1]} = "
                f"{xs[jmin]:.3g}, {ky.split('.')[-1]} = {ys[imin]:.3g}")
    for k, setter in ((kx, ax.set_xscale), (ky, ax.set_yscale)):
        if loaded.scales.get(k) == "log":
            setter("log")
    base = loaded.base_scene
    ax.set(xlabel=key_label(kx), ylabel=key_label(ky),
           title=f"{loaded.name}: {base.track.speed_kmh:g} km/h, {base.simulation.engine} engine "
           f"({base.simulation.linearisation}), {len(xs)} x {len(ys)} points")
    ax.legend(fontsize=8, loc="upper right")
    path = run.out_dir / f"{loaded.name}_contour.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
