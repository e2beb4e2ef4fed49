"""Non-linear critical speed: a slow speed ramp-down from a limit cycle, and the bifurcation
diagram (limit-cycle amplitude against speed by downward continuation and an upward sweep).

Both run on ideal track (``track.irregularity.spectrum: none``) through :func:`mbsrail.simulate`,
the ramp with ``track.speed_law``. The limit-cycle amplitude is that of y - zeta of each
wheelset (channels ``wheelset<j>/y_rel``): half the peak-to-peak over the last cycles of a
steady state (bifurcation), or its envelope (maximum over one hunting period) along the ramp.
The ramp-down critical speed is where that envelope falls below half of its value at the start
of the ramp. The seed's vehicle hunts in a flange-limited cycle of 6-7 mm that keeps its
amplitude down to its fold and then collapses; the half-amplitude crossing marks the collapse
with the least lag (measured: 258.2 / 259.0 km/h at 0.5 / 0.25 km/h/s, while a 0.5 mm threshold
lags by a further 2-3 km/h because the decay is slow near the linear critical speed).
"""
from __future__ import annotations

import math

import numpy as np

from mbsrail import api
from mbsrail.analyses.criteria import band_pass
from mbsrail.core.coordinates import LAYOUTS
from mbsrail.errors import InputError
from mbsrail.physics.speed import SpeedFunction
from mbsrail.runs.cluster import start_client, stop_client
from mbsrail.runs.driver import rk4_stability_limit
from mbsrail.scene.schema import Track, scene_dict


def _speed_range() -> tuple[float, float]:
    """The range of ``track.speed_kmh`` as the scene's schema states it."""
    meta = Track.model_fields["speed_kmh"].metadata
    lo = next(float(m.ge) for m in meta if getattr(m, "ge", None) is not None)
    hi = next(float(m.le) for m in meta if getattr(m, "le", None) is not None)
    return lo, hi


MIN_SPEED_KMH, MAX_SPEED_KMH = _speed_range()

KICK_M = 0.003  # initial lateral displacement of every wheelset [m]
HOLD_S = 6.0  # time at the start speed before the ramp, for the limit cycle to establish
SETTLE_S = 8.0  # simulated time per speed of the downward continuation (starts on the cycle)
UP_SETTLE_S = 30.0  # per speed of the upward sweep: growth from 0.5 mm is slow near the Hopf point
MEASURE_S = 2.0  # last seconds of it where the amplitude is measured
SMALL_M = 0.0005  # the upward sweep's disturbance [m]
DEAD_M = 1e-4  # below this amplitude a steady state counts as "no limit cycle" [m]


def validate_ramp(v_from: float, v_to: float, rate: float,
                  names: tuple[str, str, str] = ("--ramp-from", "--ramp-to", "--ramp-rate")) -> None:
    """``names``: the options the three values came from, as the messages name them."""
    for name, v in zip(names, (v_from, v_to, rate)):
        if not math.isfinite(v) or v <= 0:
            raise InputError(f"{name}: must be positive, got {v:g}")
    for name, v in zip(names[:2], (v_from, v_to)):
        if not MIN_SPEED_KMH <= v <= MAX_SPEED_KMH:
            raise InputError(f"{name}: {v:g} km/h is outside the speeds a scene accepts "
                             f"({MIN_SPEED_KMH:g} to {MAX_SPEED_KMH:g} km/h, as track.speed_kmh)")
    if v_to >= v_from:
        raise InputError(f"{names[1]} {v_to:g}: must be below {names[0]} {v_from:g} km/h")


def ideal_track(scene, **changes):
    base = {"track.irregularity.spectrum": "none", "simulation.transient": 0.0, "output.mcap": False,
            "output.figure": False, "output.stability.enabled": False, "simulation.engine": scene.simulation.engine}
    base.update(changes)
    return api.load_scene(scene, base)


def _step_for(scene, speeds_kmh) -> float:
    """The scene's step, or a smaller one dividing the output interval if the RK4 limit at any of
    ``speeds_kmh`` is below 1.25 times it."""

    h = scene.simulation.step
    lim = math.inf
    for v in speeds_kmh:
        eig = np.linalg.eigvals(api.linearize(scene, engine="reference", speed_kmh=v).A)
        lim = min(lim, rk4_stability_limit(eig[eig.real <= 0]))  # hunting is physics, not the integrator
    t_out = 1.0 / scene.simulation.output_rate
    if h <= 0.8 * lim:
        return h
    return t_out / math.ceil(t_out / (0.8 * lim))


def envelope(y: np.ndarray, n: int) -> np.ndarray:
    """Running maximum of |y| over n samples (centred)."""
    from scipy.ndimage import maximum_filter1d  # lazy: scipy.ndimage 800 ms at import (tools/import_costs.py)

    return maximum_filter1d(np.abs(y), size=max(1, n), mode="nearest")


def ramp_down(scene, v_from: float = 350.0, v_to: float = 150.0, rate_kmh_s: float = 0.5,
              kick_m: float = KICK_M, progress=None, should_stop=None, keep_history: bool = False) -> dict:
    """Hold ``v_from`` for HOLD_S after a kick of every wheelset, then decelerate at
    ``rate_kmh_s`` to ``v_to``; the speed at which the limit cycle dies. ``progress(t)`` and
    ``should_stop()`` as :func:`mbsrail.simulate` (an interrupted ramp gives status 'interrupted').
    ``keep_history``: the result's ``history`` holds the time, speed, envelope and every
    wheelset's y - zeta (what :func:`mbsrail.stability.figures.ramp_figure` draws)."""

    validate_ramp(v_from, v_to, rate_kmh_s)
    t_ramp = (v_from - v_to) / rate_kmh_s
    duration = HOLD_S + t_ramp
    law = [[0.0, v_from], [HOLD_S, v_from], [duration, v_to]]
    sc = ideal_track(scene, **{"track.speed_law": law, "track.speed_kmh": v_to, "simulation.duration": duration,
                               "simulation.initial": {f"{w}/y": kick_m for w in _wheelsets(scene)}})
    sc = api.load_scene(sc, {"simulation.step": _step_for(sc, (v_to, v_from))})
    run = api.simulate(sc, progress=progress, should_stop=should_stop)
    t = run.t
    if t.size < 2 or t[-1] < HOLD_S:  # interrupted (or failed) before the ramp began: nothing to analyse
        return {"from_kmh": v_from, "to_kmh": v_to, "rate_kmh_per_s": rate_kmh_s, "status": str(run.status),
                "step_s": sc.simulation.step, "simulated_s": float(t[-1]) if t.size else 0.0,
                "state": f"the run ended before the ramp began: {run.message}", "critical_speed_kmh": None}
    v = SpeedFunction(law).speed(t) * 3.6
    y = np.max(np.abs(np.stack([run[f"{w}/y_rel"] for w in _wheelsets(sc)])), axis=0)
    fs = 1.0 / (t[1] - t[0])
    env = envelope(y, int(round(fs / 2.0)))  # half a second covers one hunting period (> 2 Hz)
    out: dict = {"from_kmh": v_from, "to_kmh": v_to, "rate_kmh_per_s": rate_kmh_s, "status": str(run.status),
                 "step_s": sc.simulation.step, "simulated_s": float(t[-1]) if t.size else 0.0}
    if keep_history:
        out["history"] = {"t_s": t, "speed_kmh": v, "envelope_m": env,
                          "y_rel_m": {w: run[f"{w}/y_rel"] for w in _wheelsets(sc)}}
    at_start = t >= HOLD_S - 1.0
    a0 = float(env[np.searchsorted(t, HOLD_S)]) if t.size else 0.0
    out["limit_cycle_amplitude_at_start_mm"] = a0 * 1e3
    if not run.ok:
        out.update(state=f"the run ended early: {run.message}", critical_speed_kmh=None)
        return out
    if a0 < 10 * DEAD_M:
        out.update(state=f"no limit cycle at {v_from:g} km/h (amplitude {a0 * 1e3:.3f} mm): start higher",
                   critical_speed_kmh=None)
        return out
    below = np.flatnonzero(at_start & (env < 0.5 * a0))
    if not below.size:
        out.update(state=f"the limit cycle survives down to {v_to:g} km/h", critical_speed_kmh=None)
        return out
    k = int(below[0])
    out.update(state="limit cycle dies", critical_speed_kmh=float(v[k]))
    # dominant frequency of the limit cycle at the start (zero crossings of wheelset 1)
    seg = (t > 1.0) & (t < HOLD_S)
    out["hunting_frequency_hz"] = _frequency(run["wheelset1/y_rel"][seg], fs)
    return out


def _wheelsets(scene) -> tuple[str, ...]:
    """The wheelsets of the scene's vehicle type."""
    return LAYOUTS[scene.vehicle.type].wheelsets


def _frequency(y: np.ndarray, fs: float) -> float | None:
    y = y - y.mean()
    s = np.signbit(y)
    ups = np.flatnonzero(s[:-1] & ~s[1:])
    if ups.size < 3:
        return None
    return float((ups.size - 1) / ((ups[-1] - ups[0]) / fs))


# ---------------------------------------------------------------------------------------------
# bifurcation diagram


def steady_state(scene_data: dict, v_kmh: float, initial: dict, duration: float = SETTLE_S) -> dict:
    """One speed: simulate from ``initial`` and measure the limit cycle over the last MEASURE_S;
    returns the amplitudes, the largest flange force, the frequency and the end state."""

    sc = api.load_scene(scene_data, {"track.speed_kmh": float(v_kmh), "simulation.duration": duration,
                                         "simulation.initial": initial})
    run = api.simulate(sc)
    t = run.t
    m = t >= t[-1] - MEASURE_S
    lay = LAYOUTS[sc.vehicle.type]
    amp = {w: float(0.5 * np.ptp(run[f"{w}/y_rel"][m])) for w in lay.wheelsets}
    # the window before the last: by then only the least damped mode is left of a small disturbance,
    # and ln(growth)/MEASURE_S is its real part
    # and ln(growth)/MEASURE_S is its real part. Band-passed to the bogie modes' 2-10 Hz: the slow
    # carbody sway the disturbance also excites would otherwise dominate a small response.
    early = (t >= t[-1] - 2 * MEASURE_S) & (t < t[-1] - MEASURE_S)

    fs0 = 1.0 / (t[1] - t[0])
    bp = [band_pass(run[f"{w}/y_rel"], fs0, 6.0, 4.0) for w in lay.wheelsets]
    amp_early = max(float(np.ptp(b[early])) for b in bp) if early.any() else 0.0
    amp_late = max(float(np.ptp(b[m])) for b in bp)
    fl = float(max(np.max(run[f"{w}/wheel{k}/flange"][m]) for w in lay.wheelsets for k in (1, 2)))
    end = {name: float(run[name][-1]) for name in lay.dof_names}
    # velocities are not channels: the end displacement state alone restarts the next speed (the
    # cycle re-establishes within the settling time; the phase is what it loses)
    fs = 1.0 / (t[1] - t[0])
    return {"speed_kmh": float(v_kmh), "amplitude_m": amp, "max_flange_force_N": fl,
            "growth": amp_late / amp_early if amp_early > 0 else None,
            "frequency_hz": _frequency(run["wheelset1/y_rel"][m], fs), "status": str(run.status), "end_state": end}


def sweep(scene_data: dict, speeds: list[float], initial: dict, continue_from_end: bool) -> list[dict]:
    """Speeds in the given order; each starts from the previous one's end state when
    ``continue_from_end`` (continuation), else from ``initial``."""
    rows, init = [], dict(initial)
    for v in speeds:
        r = steady_state(scene_data, v, init)
        rows.append(r)
        if continue_from_end and r["status"] == "ok":
            init = r["end_state"]
    return rows


def bifurcation(scene, v_linear: float | None, n_speeds: int = 30, scheduler: str | None = None,
                workers: int | None = None, v_low: float = 150.0, v_high: float = 350.0, progress=None) -> dict:
    """Downward continuation from a limit cycle at ``v_high`` and an upward sweep from a small
    disturbance, ``n_speeds`` speeds each between ``v_low`` and ``v_high``. The continuation is
    sequential by nature; the upward sweep's speeds are independent (each from the same small
    disturbance), so they run in parallel on Dask, next to the continuation. ``progress(k)`` after
    the k-th of the ``n_speeds + 1`` tasks (the continuation is one) has finished."""

    if n_speeds < 2:
        raise InputError(f"--speeds {n_speeds}: need at least 2 speeds per branch")
    validate_ramp(v_high, v_low, 1.0, ("--bif-to", "--bif-from", "rate"))
    sc = ideal_track(scene, **{"simulation.step": _step_for(ideal_track(scene), (v_low, v_high))})
    data = scene_dict(sc)
    speeds = list(np.linspace(v_high, v_low, n_speeds))
    kick = {f"{w}/y": KICK_M for w in _wheelsets(scene)}
    small = {f"{w}/y": SMALL_M for w in _wheelsets(scene)}

    client, cluster = start_client(scheduler, workers)
    try:
        fut_down = client.submit(sweep, data, speeds, kick, True, pure=False)
        fut_up = [client.submit(steady_state, data, v, small, UP_SETTLE_S, pure=False) for v in speeds[::-1]]
        if progress is not None:
            from distributed import as_completed  # lazy: distributed 1.1 s at import (tools/import_costs.py)

            for k, _ in enumerate(as_completed([fut_down, *fut_up]), 1):
                progress(k)
        down = fut_down.result()
        up = [f.result() for f in fut_up]
    finally:
        stop_client(client, cluster)
    return {"downward": down, "upward": up, "result": analyse(down, up, v_linear, scene.track.speed_kmh)}


def analyse(down: list[dict], up: list[dict], v_linear: float | None, v_service: float) -> dict:
    """Fold = lowest speed of the downward branch that still carries a limit cycle (amplitude
    above half the branch's largest); Hopf point = lowest speed of the upward sweep where the
    small disturbance grows (amplitude over the last MEASURE_S above that of the first)."""
    def amp(r):
        return max(r["amplitude_m"].values())

    big = max((amp(r) for r in down), default=0.0)
    alive_down = [r["speed_kmh"] for r in down if amp(r) > max(10 * DEAD_M, 0.5 * big) and r["status"] == "ok"]
    # Hopf point: where the growth rate ln(growth)/MEASURE_S of the small disturbance crosses
    # zero, interpolated linearly between the bracketing speeds of the upward sweep
    hopf = None
    up_sorted = sorted((r for r in up if r.get("growth")), key=lambda r: r["speed_kmh"])
    for a, b in zip(up_sorted, up_sorted[1:]):
        ga, gb = math.log(a["growth"]), math.log(b["growth"])
        if ga < 0 <= gb:
            hopf = a["speed_kmh"] + (b["speed_kmh"] - a["speed_kmh"]) * (-ga) / (gb - ga)
            break
    out: dict = {"linear_critical_speed_kmh": v_linear,
                 "fold_speed_kmh": round(min(alive_down), 2) if alive_down else None,
                 "hopf_speed_kmh": None if hopf is None else round(hopf, 2),
                 "speed_resolution_kmh": abs(down[0]["speed_kmh"] - down[1]["speed_kmh"]) if len(down) > 1 else None}
    hunting = [r for r in down if amp(r) > 10 * DEAD_M and r.get("frequency_hz")]
    out["hunting_frequency_hz"] = round(hunting[-1]["frequency_hz"], 3) if hunting else None
    speeds = [r["speed_kmh"] for r in down]
    if down and min(speeds) - 1e-9 <= v_service <= max(speeds) + 1e-9:
        at = min(down, key=lambda r: abs(r["speed_kmh"] - v_service))
        out["amplitude_at_service_speed_mm"] = round(amp(at) * 1e3, 4)
    elif down and v_service < min(speeds) and out["fold_speed_kmh"] is not None:
        out["amplitude_at_service_speed_mm"] = 0.0  # below the fold: no limit cycle on ideal track
    else:
        out["amplitude_at_service_speed_mm"] = None
    out["service_speed_kmh"] = v_service
    out["hysteresis"] = (out["fold_speed_kmh"] is not None and out["hopf_speed_kmh"] is not None
                         and out["fold_speed_kmh"] < out["hopf_speed_kmh"])
    return out
