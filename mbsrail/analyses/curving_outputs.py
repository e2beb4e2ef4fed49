"""Curving outputs of every run (issue 19 item 4), from the engine's channels and the model's route;
no physics here beyond what the channels and :mod:`mbsrail.physics.route` already give.

Channels added to every time-domain run (:func:`curving_channels`):

- ``wheelset<j>/s`` [m]: the wheelset's arc length along the route's centreline (X(t) of the
  speed law plus its place in the vehicle, as the right-hand side evaluates the route);
- ``wheelset<j>/kappa`` [1/m] and ``wheelset<j>/cant`` [m]: the design curvature and cant under it;
- ``carbody/a_nc`` [m/s^2]: the uncompensated lateral acceleration V^2 kappa cos(phi_t) -
  g sin(phi_t) in the track plane at the carbody centre (CURVING.md sec. 2), from the design
  geometry (not the irregularity); signed like kappa: > 0 in a left curve with cant deficiency;
- ``wheelset<j>/wheel<k>/rcf`` [-]: the RCF damage index of Burstow's WLRM function of the wear
  number ``wheelset<j>/wheel<k>/Tgamma`` (:func:`rcf_index`, thresholds ``output.curving``).

The angle of attack is ``wheelset<j>/alpha`` itself: every body's yaw is measured from the local
tangent at its own arc length (mbsrail/model/rhs.py::curve_forces), so no second channel holds it.
"""
from __future__ import annotations

import numpy as np

from mbsrail.analyses.criteria import sum_y
from mbsrail.physics.route import Route, evaluate, uncompensated
from mbsrail.physics.speed import evaluate as speed_evaluate


def design_geometry(route: Route, s: np.ndarray) -> dict[str, np.ndarray]:
    """kappa [1/m], cant [m] and phi_t [rad] at the arc lengths s (:func:`mbsrail.physics.route.evaluate`);
    zeros on straight, level track."""
    s = np.ascontiguousarray(s, dtype=float)
    if not route.curved:
        return {k: np.zeros(s.size) for k in ("kappa", "cant", "phi_t")}
    return evaluate(route, s)


def rcf_index(tgamma: np.ndarray, onset: float, peak: float, wear: float, peak_index: float) -> np.ndarray:
    """Burstow's WLRM RCF damage index of T gamma [N] (CURVING.md sec. 4): 0 up to ``onset``,
    rising linearly to ``peak_index`` at ``peak``, falling linearly to 0 at ``wear`` (wear removes
    the cracks) and 0 beyond."""
    t = np.asarray(tgamma, dtype=float)
    up = peak_index * (t - onset) / (peak - onset)
    down = peak_index * (wear - t) / (wear - peak)
    return np.where((t > onset) & (t <= peak), up, np.where((t > peak) & (t < wear), down, 0.0))


def arc_offsets(model) -> dict[str, float]:
    """Each body's arc length ahead of the leading wheelset's [m] (<= 0): where the right-hand
    side evaluates the route for it (the body's CoM x, mbsrail/model/rhs.py::curve_bodies)."""
    lay = model.layout
    x = {b: c[0] for b, c in zip(lay.bodies, model.vehicle.com)}
    lead = x[lay.wheelsets[0]]
    return {b: xb - lead for b, xb in x.items()}


def curving_channels(model, t: np.ndarray, ch: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The channels of the module docstring for the output times ``t`` and the run's channels ``ch``."""
    lay, c = model.layout, model.rcf
    X, V, _ = speed_evaluate(model.law, t) if len(t) else (np.zeros(0), np.zeros(0), None)
    off = arc_offsets(model)
    out: dict[str, np.ndarray] = {}
    for w in lay.wheelsets:
        s = X + off[w]
        geo = design_geometry(model.route, s)
        out[f"{w}/s"] = s
        out[f"{w}/kappa"] = geo["kappa"]
        out[f"{w}/cant"] = geo["cant"]
        for k in (1, 2):
            out[f"{w}/wheel{k}/rcf"] = rcf_index(ch[f"{w}/wheel{k}/Tgamma"], c.onset_N, c.peak_N, c.wear_N,
                                                 c.peak_index)
    geo = design_geometry(model.route, X + off["carbody"])
    out["carbody/a_nc"] = uncompensated(V, geo["kappa"], geo["phi_t"], model.vehicle.g)
    return out


def curving_summary(ch: dict[str, np.ndarray], mask: np.ndarray) -> dict | None:
    """Maxima after the transient (``mask``) per wheelset: |angle of attack| [rad], T gamma [N],
    RCF index [-], flange force [N] and |Sigma Y| [N] (the track-shift force Y_1 + Y_2 - Y_sigma,
    :func:`mbsrail.analyses.criteria.sum_y`); and the carbody's max |a_nc| [m/s^2].
    None where no sample lies after the transient or the run has no curving channels."""
    if not mask.any() or "carbody/a_nc" not in ch:
        return None
    ws = [c[: -len("/y_rel")] for c in ch if c.endswith("/y_rel")]  # the vehicle's wheelsets, in order

    def peak(names: list[str], absolute: bool = False) -> float:
        v = np.concatenate([ch[n][mask] for n in names])
        return float(np.max(np.abs(v) if absolute else v))

    per = {w: {"max_abs_aoa_rad": peak([f"{w}/alpha"], True),
               "max_tgamma_N": peak([f"{w}/wheel{k}/Tgamma" for k in (1, 2)]),
               "max_rcf_index": peak([f"{w}/wheel{k}/rcf" for k in (1, 2)]),
               "max_flange_force_N": peak([f"{w}/wheel{k}/flange" for k in (1, 2)]),
               "max_abs_sum_Y_N": float(np.max(np.abs(sum_y(ch, j)[mask])))} for j, w in enumerate(ws, start=1)}
    return {"wheelsets": per, "max_abs_a_nc_ms2": peak(["carbody/a_nc"], True)}
