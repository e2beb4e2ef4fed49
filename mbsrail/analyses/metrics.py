"""Ride-quality statistics of a run: r.m.s. floor accelerations after the transient, the critical
point, comfort indices and the safety maxima (what ``summary.json`` reports)."""
from __future__ import annotations

import numpy as np

from mbsrail.analyses.comfort import comfort_indices
from mbsrail.core.channels import FLOOR_POINTS
from mbsrail.core.results import RunResult


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def statistics(result: RunResult, transient: float) -> dict:
    """RMS lateral floor accelerations after the transient, the critical point, and maxima."""
    m = result.t >= transient - 1e-12
    ch = result.channels
    out: dict = {"statistics_window_s": [float(transient), float(result.t[-1]) if result.t.size else None]}
    if not m.any():
        out["rms_lateral_acceleration"] = {p: None for p in FLOOR_POINTS}
        out["critical_point"] = None
        return out
    r = {p: rms(ch[f"floor/{p}/a_y"][m]) for p in FLOOR_POINTS}
    out["rms_lateral_acceleration"] = r
    out["critical_point"] = max(r, key=lambda p: r[p])
    if result.t.size > 1:

        fs = 1.0 / (result.t[1] - result.t[0])
        out["comfort"] = {p: comfort_indices(ch[f"floor/{p}/a_y"][m], fs) for p in FLOOR_POINTS}
    out["max_abs_lateral_acceleration"] = {p: float(np.max(np.abs(ch[f"floor/{p}/a_y"][m]))) for p in FLOOR_POINTS}
    ws = [c[: -len("/y_rel")] for c in ch if c.endswith("/y_rel")]  # the vehicle's wheelsets, in order
    out["max_abs_y_rel"] = {w: float(np.max(np.abs(ch[f"{w}/y_rel"][m]))) for w in ws}
    yq = np.concatenate([ch[f"{w}/wheel{k}/Y_Q"][m] for w in ws for k in (1, 2)])
    out["max_abs_Y_Q"] = float(np.nanmax(np.abs(yq))) if np.isfinite(yq).any() else None
    out["max_flange_force_N"] = float(max(np.max(ch[f"{w}/wheel{k}/flange"][m]) for w in ws for k in (1, 2)))
    out["max_abs_guidance_force_N"] = float(max(np.max(np.abs(ch[f"{w}/wheel{k}/Y"][m])) for w in ws for k in (1, 2)))
    out["min_wheel_load_N"] = float(min(np.min(ch[f"{w}/wheel{k}/Q"][m]) for w in ws for k in (1, 2)))
    return out
