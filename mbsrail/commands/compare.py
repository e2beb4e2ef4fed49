"""``mbsrail compare SCENE [--realisations N]``: the frequency engine (tangent and statistical
linearisation) against the time-domain mean over N track realisations, side by side.

The time-domain runs are the scene on its time-domain engine (``--engine``, default the
reference engine) with seeds seed, seed+1, ...; their mean r.m.s. per floor point has a 95 %
interval mean +- t_{0.975, N-1} s / sqrt(N). The gaps are (frequency - time mean) / time mean.
Exit codes as the run command: 0, 2 invalid input (or too much work asked for), 3 unstable (no
stationary response) or a realisation failed, 130 interrupted.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

import numpy as np
from rich.table import Table

from mbsrail.commands import kit
from mbsrail.core.channels import FLOOR_POINTS
from mbsrail.errors import RunFailed
from mbsrail.outputs.run_folder import json_safe
from mbsrail.scene.schema import load_scene

MAX_SIMULATED_S = 2.0e5  # realisations x duration: simulated seconds of time domain (about an hour)


def _time_scene_overrides(scene, duration: float | None) -> dict[str, Any]:
    """Overrides so that the synthesised alignment does not repeat within the run."""
    from mbsrail.model import (  # lazy: numba's compiled model, after the input checks
        track_length,
    )

    ov: dict[str, Any] = {}
    if duration is not None:
        ov["simulation.duration"] = duration
    irr = scene.track.irregularity
    sim = scene.simulation.model_copy(update={"duration": duration or scene.simulation.duration})
    L = track_length(scene.model_copy(update={"simulation": sim}))
    period = 2 * math.pi * irr.harmonics / (2 * math.pi / irr.wavelength_min - 2 * math.pi / irr.wavelength_max)
    if period < L:
        ov["track.irregularity.harmonics"] = int(math.ceil(1.05 * irr.harmonics * L / period))
    return ov


def auto_step(scene) -> float:
    """The studies' step rule: the largest output-interval divisor <= 2.5 ms and <= 0.8 x the RK4
    stability limit of the scene (the r.m.s. agrees with 1 ms to < 0.06 %, scenes/studies/speed.yaml)."""
    from mbsrail.api import step_limit  # lazy: numba's compiled model, after the input checks
    from mbsrail.studies.worker import (  # lazy: numba's compiled model, after the input checks
        auto_step as rule_step,
    )

    return rule_step(scene, {"max": 0.0025, "safety": 0.8}, step_limit(scene))


def time_domain(scene, realisations: int, engine: str = "reference", duration: float | None = None,
                progress=None, step: float | str | None = "auto", should_stop=None) -> dict[str, Any]:
    """Mean, standard deviation and 95 % interval of the floor r.m.s. over ``realisations`` seeds
    (``step`` 'auto': the studies' rule for the reference engine's RK4; None: the scene's).
    ``progress(k)`` after the k-th realisation; ``should_stop()`` polled within each."""
    from scipy import stats  # lazy: scipy 170 ms at import (tools/import_costs.py)

    from mbsrail import api  # lazy: numba's compiled model, after the input checks


    base = api.load_scene(scene, {"simulation.engine": engine, **_time_scene_overrides(scene, duration)})
    if step == "auto" and engine == "reference" and base.simulation.integrator == "rk4":
        base = api.load_scene(base, {"simulation.step": auto_step(base)})
    elif isinstance(step, float):
        base = api.load_scene(base, {"simulation.step": step})
    seed0 = base.track.irregularity.seed
    rows = []
    t0 = time.perf_counter()
    for k in range(realisations):
        run = api.simulate(api.load_scene(base, {"track.irregularity.seed": seed0 + k}),
                               should_stop=should_stop)
        if run.status == "interrupted":
            raise kit.Interrupted(f"after {k} of {realisations} time-domain realisations")
        if not run.ok:
            raise RunFailed(f"time-domain realisation seed {seed0 + k}: {run.status}: {run.message}")
        rows.append([run.summary.rms_lateral_acceleration[p] for p in FLOOR_POINTS])
        if progress is not None:
            progress(k + 1)
    a = np.array(rows)
    n = a.shape[0]
    mean = a.mean(axis=0)
    sd = a.std(axis=0, ddof=1) if n > 1 else np.full(3, math.nan)
    half = stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n) if n > 1 else np.full(3, math.nan)
    return {"realisations": n, "engine": engine, "duration_s": base.simulation.duration, "step_s": base.simulation.step,
            "transient_s": base.simulation.transient, "harmonics": base.track.irregularity.harmonics,
            "mean": dict(zip(FLOOR_POINTS, mean.tolist())), "sd": dict(zip(FLOOR_POINTS, sd.tolist())),
            "ci95": {p: [float(mean[i] - half[i]), float(mean[i] + half[i])] for i, p in enumerate(FLOOR_POINTS)},
            "per_realisation": a.tolist(), "wall_time_s": time.perf_counter() - t0}


def frequency(scene, method: str) -> dict[str, Any]:
    from mbsrail import api  # lazy: numba's compiled model, after the input checks
    from mbsrail.engines.frequency import (  # lazy: numba's compiled model, after the input checks
        model_of,
        respond,
    )
    sc = api.load_scene(scene, {"simulation.engine": "frequency", "simulation.linearisation": method})
    r = respond(model_of(sc))
    return {"rms": r.rms_floor, "wall_time_s": r.wall_time_s, "iterations": r.gains.get("iterations"),
            "gains": r.gains.get("per_wheelset")}


def compare(scene, realisations: int = 10, engine: str = "reference", duration: float | None = None,
            progress=None, should_stop=None) -> dict[str, Any]:
    """Both linearisations and the time-domain statistics of one scene, with the relative gaps."""
    frequency(scene, "tangent")  # loads the compiled code, so the timings below are the engine's
    out: dict[str, Any] = {"tangent": frequency(scene, "tangent"), "statistical": frequency(scene, "statistical")}
    td = time_domain(scene, realisations, engine, duration, progress, should_stop=should_stop)
    out["time"] = td
    for m in ("tangent", "statistical"):
        out[m]["gap"] = {p: out[m]["rms"][p] / td["mean"][p] - 1.0 for p in FLOOR_POINTS}
        out[m]["inside_ci95"] = {p: td["ci95"][p][0] <= out[m]["rms"][p] <= td["ci95"][p][1] for p in FLOOR_POINTS}
    return out


def print_comparison(res: dict, title: str) -> None:
    td = res["time"]
    tab = Table(title=title)
    for c in ("floor point", "tangent", "gap", "statistical", "gap", f"time mean (N={td['realisations']})", "95 % interval"):
        tab.add_column(c, justify="right")
    for p in FLOOR_POINTS:
        lo, hi = td["ci95"][p]
        tab.add_row(p, f"{res['tangent']['rms'][p]:.4f}", f"{res['tangent']['gap'][p]:+.1%}",
                    f"{res['statistical']['rms'][p]:.4f}", f"{res['statistical']['gap'][p]:+.1%}",
                    f"{td['mean'][p]:.4f}", f"{lo:.4f} .. {hi:.4f}")
    con = kit.console(width=max(kit.console().width, 110))  # seven columns: do not wrap them
    con.print(tab)
    con.print("r.m.s. lateral floor acceleration \\[m/s²]. "
              f"Frequency engine: tangent {res['tangent']['wall_time_s'] * 1e3:.1f} ms, "
              f"statistical {res['statistical']['wall_time_s'] * 1e3:.1f} ms ({res['statistical']['iterations']} iterations); "
              f"time domain ({td['engine']}, {td['duration_s']:g} s incl. {td['transient_s']:g} s transient per realisation) "
              f"{td['wall_time_s']:.1f} s")


def build_parser(prog: str = "mbsrail compare") -> argparse.ArgumentParser:
    p = kit.parser(prog, (__doc__ or "").splitlines()[0], "scenes/ref.yaml --realisations 5 --duration 20",
                   scene="scene YAML file", out=None)
    p.add_argument("--realisations", type=int, default=10, help="time-domain realisations (seeds)")
    p.add_argument("--engine", default="reference", choices=["reference", "exudyn"], help="time-domain engine")
    p.add_argument("--duration", type=float, default=None,
                   help="time-domain duration per realisation [s] (default: the scene's)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    return p


def main(argv: list[str] | None = None, prog: str = "mbsrail compare") -> int:
    args = build_parser(prog).parse_args(argv)
    return kit.execute("compare", lambda work: _main(args, work))


def _main(args, work: kit.Work) -> int:
    from mbsrail.engines.frequency import (  # lazy: numba's compiled model, after the input checks
        UnstableError,
    )
    if not 2 <= args.realisations <= 10000:
        raise kit.InputError(f"--realisations: need 2 to 10000 (at least 2 for an interval), got {args.realisations}")
    if args.duration is not None and not (math.isfinite(args.duration) and 0 < args.duration <= 86400):
        raise kit.InputError(f"--duration: a time-domain duration per realisation in seconds, > 0 and <= 86400, "
                             f"got {args.duration:g}")
    scene = load_scene(args.scene, args.overrides)
    duration = args.duration if args.duration is not None else scene.simulation.duration
    kit.refuse_work("--realisations", args.realisations * duration, MAX_SIMULATED_S,
                    "simulated seconds of time domain", f"--realisations {args.realisations} x --duration "
                    f"{duration:g} s; fewer realisations or a shorter --duration")
    bar = kit.progress(args.realisations, "time-domain realisations", "runs", quiet=args.json)
    try:
        res = compare(scene, args.realisations, args.engine, args.duration,
                      progress=lambda k: bar.update(k - bar.n), should_stop=work.stop)
    except UnstableError as exc:
        raise RunFailed(str(exc)) from None
    finally:
        bar.close()
    if args.json:


        print(json.dumps(json_safe(res), indent=2))
    else:
        print_comparison(res, f"{scene.name} at {scene.track.speed_kmh:g} km/h: frequency domain vs time domain")
    return kit.EXIT_OK


if __name__ == "__main__":
    from mbsrail.core.process import exit_command

    exit_command(main())
