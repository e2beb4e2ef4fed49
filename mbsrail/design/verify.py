"""Time-domain confirmation of chosen designs: each re-run with the time-domain engine (Polach
creep and the flange contact of the scene) over N track realisations; the mean of each ride
quantity with its Student-t confidence interval beside the design evaluation's value. A value
outside the interval is flagged (the frequency engine's linearised contact can miss the
nonlinear creep saturation and flange; ``simulation.linearisation: statistical`` is the remedy).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from mbsrail import api

RIDE = ("rms_centre", "rms_front", "rms_rear", "rms_max", "wd_rms_critical", "wd_rms_max")


class TimeDomainEvaluator:
    """Ride quantities of one realisation (``values['track.irregularity.seed']``) in the time domain."""

    quantities: tuple[str, ...] = RIDE

    def __init__(self, base_scene: dict, engine: str):
        self.base_scene = base_scene
        self.engine = engine

    def evaluate(self, values: dict[str, float]) -> dict[str, Any]:
        over: dict[str, Any] = dict(values)
        over["track.irregularity.seed"] = int(over["track.irregularity.seed"])
        over["simulation.engine"] = self.engine
        run = api.simulate(api.load_scene(self.base_scene, over))
        s = run.summary.to_dict()
        rms = s.get("rms_lateral_acceleration") or {}
        out: dict[str, Any] = {f"rms_{p}": rms.get(p) for p in ("centre", "front", "rear")}
        vals = [v for v in rms.values() if v is not None]
        out["rms_max"] = max(vals) if len(vals) == 3 else math.nan
        comfort = s.get("comfort") or {}
        crit = s.get("critical_point")
        out["wd_rms_critical"] = comfort.get(crit, {}).get("wd_rms") if crit else None
        wds = [c.get("wd_rms") for c in comfort.values() if c.get("wd_rms") is not None]
        out["wd_rms_max"] = max(wds) if wds else math.nan
        out["critical_point"] = crit
        if run.status != "ok":
            out.update(status="failed", reason=f"run {run.status}: {run.message}")
        return out


def _t(conf: float, dof: int) -> float:
    from scipy.stats import t  # lazy: scipy.stats 1.8 s at import (tools/import_costs.py)

    return float(t.ppf(0.5 + conf / 2, dof))


def verify(book, designs: list[tuple[str, dict]]) -> dict:
    """[(label, design row)] -> {"designs": one comparison per design: for each ride quantity
    the design evaluation's value, the time-domain mean and CI half-width, ``agree``;
    "improvement": best over reference, paired by realisation}."""
    lo = book.loaded
    v = lo.design.verify
    seed0 = int(lo.base_scene["track"]["irregularity"]["seed"])
    ev = TimeDomainEvaluator(lo.base_scene, v.engine)
    single = lo.engine != "frequency"
    seeds = list(range(seed0, seed0 + v.realisations))
    # one batch per seed so each realisation's key carries its seed
    rows_by: dict[str, list[dict]] = {}
    book.open_bar(len(designs) * len(seeds), f"verify {lo.name}")
    for s in seeds:
        Us = np.array([row["u"] for _, row in designs])
        rs = book.evaluate(Us, "verify", s, ev, tag=f"verify-{v.engine}-seed{s}", extra={"track.irregularity.seed": s},
                           values=[row["values"] for _, row in designs])
        for (label, _), r in zip(designs, rs):
            rows_by.setdefault(label, []).append(r)
    book.close_bar()
    ride_q = [q for q in RIDE]
    out = []
    for label, row in designs:
        rs = rows_by[label]
        ok = [r for r in rs if r.get("status") != "failed"]
        cmp: dict[str, Any] = {"label": label, "values": row["values"], "realisations": len(ok),
                               "failed": [r.get("reason") for r in rs if r.get("status") == "failed"],
                               "quantities": {}}
        disagree = []
        for q in ride_q:
            x = np.array([r.get(q, math.nan) for r in ok], dtype=float)
            x = x[np.isfinite(x)]
            design_value = row.get(q)
            if x.size < 2:
                cmp["quantities"][q] = {"design": design_value, "time_domain_mean": float(x.mean()) if x.size else None}
                continue
            t = _t(v.confidence, x.size - 1)
            m, h = float(x.mean()), t * float(x.std(ddof=1)) / math.sqrt(x.size)
            # a time-domain design evaluation is one realisation: judged against the prediction
            # interval of one realisation; the frequency engine's expectation against the mean's CI
            hp = t * float(x.std(ddof=1)) * math.sqrt(1 + 1 / x.size) if single else h
            agree = design_value is not None and math.isfinite(design_value) and abs(design_value - m) <= hp
            cmp["quantities"][q] = {"design": design_value, "time_domain_mean": m, "ci_half": h,
                                    "ci": [m - h, m + h], "agree": bool(agree)}
            if single:
                cmp["quantities"][q]["prediction_half"] = hp
            if not agree:
                disagree.append(q)
        cmp["disagree"] = disagree
        if disagree and single:
            cmp["note"] = (f"the design evaluation (one {lo.engine}-engine realisation, seed {seed0}) lies outside the "
                           f"{v.confidence:.0%} prediction interval of one realisation for {', '.join(disagree)}")
        elif disagree:
            cmp["note"] = (f"the design evaluation ({lo.engine} engine) lies outside the {v.confidence:.0%} interval of "
                           f"the time-domain mean for {', '.join(disagree)}: the linearised contact misses the creep "
                           f"saturation or the flange; consider simulation.linearisation: statistical")
        out.append(cmp)
    return {"designs": out, "improvement": _paired_improvement(rows_by, v.confidence)}


def _paired_improvement(rows_by: dict, conf: float) -> dict:
    """Improvement of 'best' over 'reference' in per cent, realisation by realisation (the same
    track seeds: paired), mean and CI half-width."""
    if "best" not in rows_by or "reference" not in rows_by:
        return {}
    out = {}
    for q in RIDE:
        b = np.array([r.get(q, math.nan) for r in rows_by["best"]], dtype=float)
        a = np.array([r.get(q, math.nan) for r in rows_by["reference"]], dtype=float)
        d = 100.0 * (a - b) / a
        d = d[np.isfinite(d)]
        if d.size >= 2:
            out[q] = {"mean": float(d.mean()), "ci_half": _t(conf, d.size - 1) * float(d.std(ddof=1)) / math.sqrt(d.size),
                      "realisations": int(d.size)}
    return out
